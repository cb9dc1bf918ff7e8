"""The robot's and the grid's numbers (explore_env.world.specs): one check, as strict as each caller was before it
existed: a Python argument must be a number; only a map file's fields and the map and scene arguments read text."""

import math

import numpy as np
import pytest

from explore_env.env import HetGraphExploreEnv
from explore_env.world.scenes import make_scene
from explore_env.world.specs import GRID, ROBOT, GridSpec, RobotSpec, check_decision_hz, hz_label, positive


@pytest.mark.parametrize("bad", ["0.2", True, np.bool_(True), None, 0, -0.1, math.nan, math.inf, "abc"])
def test_a_number_argument_must_be_a_positive_finite_number(bad):
    with pytest.raises(ValueError, match="res_m must be a positive number"):
        GridSpec(bad)
    with pytest.raises(ValueError, match="sensor_range_m must be a positive number"):
        HetGraphExploreEnv(sensor_range_m=bad)


def test_numpy_numbers_are_numbers_and_text_is_read_only_where_asked():
    assert positive(np.float32(0.5), "x") == 0.5 and positive(np.int64(3), "x") == 3.0
    assert positive("0.05", "resolution", "map.yaml", text=True) == 0.05
    with pytest.raises(ValueError, match="map.yaml: resolution must be a positive number, got 'x'"):
        positive("x", "resolution", "map.yaml", text=True)
    assert make_scene("pillars", 0, "20", "20", "0.4").occupied.shape == (50, 50)


def test_decision_hz_is_none_or_a_positive_number():
    assert check_decision_hz(None) is None and check_decision_hz(2) == 2.0
    for bad in ("2", True, 0, -1.0, math.nan):
        with pytest.raises(ValueError, match="decision_hz must be None"):
            check_decision_hz(bad)
    assert RobotSpec(decision_hz=None).decision_hz is None


def test_the_defaults_are_the_papers_robot_and_grid():
    assert (ROBOT.robot_radius_m, ROBOT.sensor_range_m, ROBOT.v_max_mps, ROBOT.a_max_mps2, ROBOT.sense_every_m,
            ROBOT.decision_hz, GRID.res_m) == (0.25, 40.0, 2.0, 2.5, 0.5, 2.0, 0.2)
    with pytest.raises(Exception):
        ROBOT.sensor_range_m = 8.0  # frozen: one home, not a global to patch


def test_messages_name_the_value_and_only_the_place_given():
    with pytest.raises(ValueError, match=r"^res_m must be a positive number, got -1$"):
        positive(-1, "res_m")
    with pytest.raises(ValueError, match=r"^map\.yaml: resolution must be a positive number, got 0$"):
        positive(0, "resolution", "map.yaml")


def test_the_specs_hold_the_checked_floats_they_were_given():
    g, r = GridSpec(res_m=1), RobotSpec(decision_hz=2, robot_radius_m=np.float32(0.5))
    assert type(g.res_m) is float and g.res_m == 1.0
    assert type(r.decision_hz) is float and r.decision_hz == 2.0
    assert type(r.robot_radius_m) is float and r.robot_radius_m == 0.5
    assert RobotSpec(decision_hz=None).decision_hz is None


def test_frequencies_are_labelled_as_tables_name_them():
    assert hz_label(None) == "full traversal"
    assert hz_label(2.0) == "2 Hz" and hz_label(0.5) == "0.5 Hz" and hz_label(10) == "10 Hz"
