"""The ROS node's rules without ROS (explore_env.robot.goals, the online explorer's blacklist, the node's
parameters and launch file): each checked against a reference that does not share the code under test."""

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from explore_env.decision import mask_blacklisted
from explore_env.robot.goals import Blacklist, GoalKeeper, apply_map_update
from explore_env.robot.online import OnlineExplorer
from explore_env.robot.ros_node import PARAMS, read_params
from explore_env.world.maps import FREE, UNKNOWN
from explore_env.world.scenes import make_scene
from tests.sim_robot import SimRobot

ROOT = Path(__file__).resolve().parent.parent


def grid_of(belief):
    return np.where(belief == UNKNOWN, -1, np.where(belief == FREE, 0, 100)).astype(np.int8)


@pytest.fixture(scope="module")
def robot():
    gm = make_scene("pillars", 2, width_m=20, height_m=20, res_m=0.2)
    return SimRobot(gm, sensor_range_m=8.0, seed=2)


# --------------------------------------------------------------------------- the mask

@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 4))
def test_mask_blacklisted_clears_exactly_the_nodes_inside_some_disc(seed, k):
    rng = np.random.default_rng(seed)

    class G:  # the two fields the mask reads
        pos = rng.uniform(0, 10, (30, 2)).astype(np.float32)
        robot = 0

    mask = (rng.random(30) < 0.7).astype(np.int8)
    mask[0] = 0
    discs = [(rng.uniform(0, 10), rng.uniform(0, 10), rng.uniform(0.5, 3)) for _ in range(k)]
    before = mask.copy()
    n = mask_blacklisted(G, mask, discs)
    inside = [any(math.dist(G.pos[i], d[:2]) <= d[2] for d in discs) for i in range(30)]
    expect = np.array([b and not h for b, h in zip(before, inside)], np.int8)
    if not expect.any():
        expect[0] = 1  # nothing valid left: staying put
    assert n == sum(b and h for b, h in zip(before, inside))
    assert np.array_equal(mask, expect)


@pytest.mark.parametrize("planner", ["policy", "fael", "tare"])
def test_no_planner_picks_a_goal_inside_the_blacklist_and_all_blacklisted_is_blocked_not_done(robot, planner):
    ex = OnlineExplorer(planner, sensor_range_m=8.0)
    grid, res, origin = robot.map_message()
    first = ex.update(grid, res, origin, robot.pose())
    assert first.state == "goal"
    discs = [(first.x, first.y, 1.0)]
    for _ in range(3):  # blacklist each choice in turn: the next never lies in a disc
        g = ex.update(grid, res, origin, robot.pose(), blacklist=discs)
        if g.state != "goal":
            break
        assert all(math.hypot(g.x - x, g.y - y) > r for x, y, r in discs)
        assert g.blacklisted >= 1
        discs.append((g.x, g.y, 1.0))
    everything = [(x, y, 0.5) for x, y in ex.candidates_world()] + discs
    g = ex.update(grid, res, origin, robot.pose(), blacklist=everything)
    assert g.state == "blocked" and not g.done and g.x is None
    assert g.reason == f"all {g.blacklisted} reachable viewpoints are blacklisted" and g.blacklisted >= 1


def test_a_bad_blacklist_is_refused_by_name_and_leaves_the_explorer_as_it_was(robot):
    ex = OnlineExplorer("fael", sensor_range_m=8.0)
    grid, res, origin = robot.map_message()
    ex.update(grid, res, origin, robot.pose())
    decisions = ex.decisions
    for bad, match in [([(1.0, 2.0)], "triples"), ([(1.0, 2.0, -1.0)], "positive radius"),
                       ([(math.nan, 2.0, 1.0)], "finite"), ("abc", "triples")]:
        with pytest.raises(ValueError, match=match):
            ex.update(grid, res, origin, robot.pose(), blacklist=bad)
    assert ex.decisions == decisions


# --------------------------------------------------------------------------- the blacklist's memory

def test_a_blacklisted_goal_outlives_a_regrown_canvas_and_is_forgotten_when_the_map_around_it_changes(robot):
    ex = OnlineExplorer("fael", sensor_range_m=8.0, canvas_margin_m=2.0)
    grid, res, origin = robot.map_message()  # the whole 20 m map, origin (0, 0)
    ex.update(grid, res, origin, robot.pose())
    px, py, _ = robot.pose()
    known = [(r, c) for r, c in np.argwhere(grid == 0)
             if 3.0 < math.hypot((c + 0.5) * res - px, (r + 0.5) * res - py) < 5.0]
    r, c = known[len(known) // 2]  # a free cell 3-5 m from the robot (its own cell stays free when the disc flips)
    x, y = (c + 0.5) * res, (r + 0.5) * res
    bl = Blacklist(radius_m=1.0, forget_fraction=0.25)
    bl.add(x, y, "aborted", ex)
    # the same map inside a bigger one with its origin moved 3 m down-left: the canvas regrows, nothing changed
    big = np.full((grid.shape[0] + 30, grid.shape[1] + 30), -1, np.int8)
    big[15:15 + grid.shape[0], 15:15 + grid.shape[1]] = grid
    ex.update(big, res, (origin[0] - 15 * res, origin[1] - 15 * res, 0.0), robot.pose())
    assert ex.canvas_regrowths == 1
    assert bl.refresh(ex) == [] and bl.contains(x, y)
    # a few cells around it change (under a quarter of the 2 m disc): kept
    small = big.copy()
    small[15 + r, 15 + c:15 + c + 3] = np.where(small[15 + r, 15 + c:15 + c + 3] == 0, 100, 0)
    ex.update(small, res, (origin[0] - 15 * res, origin[1] - 15 * res, 0.0), robot.pose())
    assert bl.refresh(ex) == []
    # the whole disc around it flips (a door opened, a region became known): forgotten
    flipped = big.copy()
    k = int(2.0 / res) + 1
    block = flipped[15 + r - k:15 + r + k + 1, 15 + c - k:15 + c + k + 1]
    block[...] = np.where(block == 0, 100, 0)
    ex.update(flipped, res, (origin[0] - 15 * res, origin[1] - 15 * res, 0.0), robot.pose())
    gone = bl.refresh(ex)
    assert [e.why for e in gone] == ["aborted"] and not bl.contains(x, y) and len(bl) == 0


def test_blacklist_settings_are_checked_by_name():
    with pytest.raises(ValueError, match="blacklist radius"):
        Blacklist(radius_m=0.0)
    with pytest.raises(ValueError, match="forget fraction"):
        Blacklist(forget_fraction=1.5)


# --------------------------------------------------------------------------- when goals go out

def test_goals_go_out_first_when_they_move_beyond_the_tolerance_and_on_the_resend_period():
    k = GoalKeeper(tolerance_m=1.0, progress_timeout_s=10.0, resend_period_s=5.0)
    assert k.decide(0.0, (3.0, 4.0)) == "first goal"
    gid = k.sent(0.0, (3.0, 4.0), (0.0, 0.0))
    assert k.decide(1.0, (3.6, 4.8)) is None  # 1.0 m away: the same goal (a tolerance is inclusive)
    assert k.decide(1.0, (3.0, 5.01)) == "new goal"
    assert k.decide(5.0, (3.0, 4.0)) == "resend"
    assert k.sent(5.0, (3.0, 4.0), (1.0, 1.0), same=True) == gid  # a resend is the same goal
    assert GoalKeeper(resend_period_s=0.0).decide(0.0, (0, 0)) == "first goal"


def test_a_goal_the_robot_comes_no_closer_to_stalls_after_the_timeout_and_progress_restarts_the_clock():
    k = GoalKeeper(progress_timeout_s=10.0, min_progress_m=0.2)
    k.sent(0.0, (10.0, 0.0), (0.0, 0.0))
    assert not k.stalled(5.0, (0.1, 0.0))  # 0.1 m closer: not progress
    assert not k.stalled(9.9, (0.0, 0.0))
    assert k.stalled(10.1, (0.0, 0.0)) and k.stalled_for(10.1) == pytest.approx(10.1)
    k.sent(20.0, (10.0, 0.0), (0.0, 0.0))
    assert not k.stalled(29.0, (1.0, 0.0))  # 1 m closer at 29 s: the clock restarts there
    assert not k.stalled(38.0, (1.0, 0.0)) and k.stalled(39.5, (1.0, 0.0))
    assert not GoalKeeper(progress_timeout_s=0.0).stalled(1e9, (0, 0))  # 0: never


def test_a_late_result_for_a_replaced_goal_is_not_the_tracked_goals():
    k = GoalKeeper()
    old = k.sent(0.0, (1.0, 1.0), (0.0, 0.0))
    new = k.sent(1.0, (5.0, 5.0), (0.0, 0.0))
    assert new != old
    assert not k.finish(old) and k.active == (5.0, 5.0)
    assert k.finish(new) and k.active is None and not k.finish(new)


def test_goal_keeper_settings_are_checked_by_name():
    with pytest.raises(ValueError, match="progress timeout"):
        GoalKeeper(progress_timeout_s=-1.0)
    with pytest.raises(ValueError, match="goal tolerance"):
        GoalKeeper(tolerance_m=math.nan)


# --------------------------------------------------------------------------- map updates

@settings(max_examples=40, deadline=None)
@given(st.integers(0, 7), st.integers(0, 5), st.integers(0, 8), st.integers(0, 6))
def test_a_map_update_replaces_exactly_its_block_or_is_refused(x, y, w, h):
    grid = np.arange(8 * 6, dtype=np.int64).reshape(6, 8) % 90
    data = [(i * 7) % 101 - 1 for i in range(w * h)]
    if x + w > 8 or y + h > 6:
        with pytest.raises(ValueError, match="does not fit the 8 x 6 map"):
            apply_map_update(grid, x, y, w, h, data)
        return
    out = apply_map_update(grid, x, y, w, h, data)
    for r in range(6):  # cell by cell: inside the block the update's value in row-major order, else untouched
        for c in range(8):
            inside = x <= c < x + w and y <= r < y + h
            assert out[r, c] == (data[(r - y) * w + (c - x)] if inside else grid[r, c])
    assert grid[0, 0] == 0  # the original is not modified


def test_bad_map_updates_are_refused_by_name():
    grid = np.zeros((4, 4), np.int8)
    with pytest.raises(ValueError, match="carries 3 values"):
        apply_map_update(grid, 0, 0, 2, 2, [0, 0, 0])
    with pytest.raises(ValueError, match="-1 .unknown. or 0-100"):
        apply_map_update(grid, 0, 0, 1, 1, [120])
    with pytest.raises(ValueError, match="does not fit"):
        apply_map_update(grid, -1, 0, 1, 1, [0])


# --------------------------------------------------------------------------- the node's parameters

def test_parameters_default_to_the_table_and_bad_ones_are_refused_by_name():
    p = read_params(lambda name, default: default)
    assert {k: v for k, v in p.items() if k != "map_updates_topic"} == \
        {k: v for k, v in PARAMS.items() if k != "map_updates_topic"}
    assert p["map_updates_topic"] == "/map_updates"
    assert read_params(lambda n, d: {"return_to_init": "true", "progress_timeout": "5"}.get(n, d))["progress_timeout"] \
        == 5.0
    for name, bad, match in [("goal_mode", "drive", "~goal_mode must be one of auto, action, topic"),
                             ("pose_source", "gps", "~pose_source"), ("progress_timeout", -1, "~progress_timeout"),
                             ("decision_hz", 0.0, "~decision_hz must be positive"),
                             ("blacklist_radius", "x", "~blacklist_radius")]:
        with pytest.raises(ValueError, match=match):
            read_params(lambda n, d: bad if n == name else d)


def test_the_launch_file_passes_every_parameter_with_its_default():
    root = ET.parse(ROOT / "launch" / "explore.launch").getroot()
    args = {a.get("name"): a.get("default") for a in root.findall("arg")}
    params = {p.get("name"): p.get("value") for p in root.find("node").findall("param")}
    assert set(params) == set(PARAMS) and all(params[k] == f"$(arg {k})" for k in PARAMS)
    for k, v in PARAMS.items():
        assert args[k] == (str(v).lower() if isinstance(v, bool) else str(v)), k
