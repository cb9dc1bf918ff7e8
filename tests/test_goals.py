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


# --------------------------------------------------------------------------- boundaries (from the mutation run)

class FakeExplorer:
    """The three things the blacklist reads: a canvas belief, its resolution, and the map -> canvas transform
    (here a shift by ``corner``)."""

    def __init__(self, belief, res=0.2, corner=(0.0, 0.0)):
        self.belief, self.res_m, self.corner = belief, res, np.asarray(corner, float)

    def to_canvas(self, xy):
        return np.asarray(xy, float) - self.corner


def classes_by_hand(ex, x, y, r):
    """The belief at every point of the lattice of spacing res around (x, y) within r; outside the canvas unknown."""
    k = math.ceil(r / ex.res_m)
    out = []
    for j in range(-k, k + 1):
        for i in range(-k, k + 1):
            if math.hypot(i * ex.res_m, j * ex.res_m) <= r:
                cx, cy = x + i * ex.res_m - ex.corner[0], y + j * ex.res_m - ex.corner[1]
                row, col = math.floor(cy / ex.res_m), math.floor(cx / ex.res_m)
                inside = 0 <= row < ex.belief.shape[0] and 0 <= col < ex.belief.shape[1]
                out.append(int(ex.belief[row, col]) if inside else UNKNOWN)
    return out


@pytest.mark.parametrize("x, y", [(0.1, 0.1), (1.15, 0.05), (0.05, 1.15), (1.1, 1.1), (0.6, 0.6)])
def test_the_blacklist_remembers_the_map_at_every_lattice_point_of_its_check_disc(x, y):
    belief = (np.arange(36).reshape(6, 6) % 3 - 1).astype(np.int8)  # -1, 0, 1 in a pattern: every cell matters
    ex = FakeExplorer(belief, corner=(0.0, 0.0))
    bl = Blacklist(radius_m=0.5, check_factor=2.0)  # a check disc of 1 m: 5 cells around, past every edge here
    e = bl.add(x, y, "why", ex)
    assert e.classes.tolist() == classes_by_hand(ex, x, y, 1.0)
    assert Blacklist(radius_m=0.5, check_factor=3.0).add(x, y, "", ex).classes.tolist() == \
        classes_by_hand(ex, x, y, 1.5)


def test_the_blacklist_forgets_at_exactly_its_fraction_and_keeps_below_it():
    belief = np.zeros((40, 40), np.int8)
    ex = FakeExplorer(belief)
    bl = Blacklist(radius_m=0.2, forget_fraction=0.25, check_factor=1.0)  # r = 0.2 m: 5 lattice points
    e = bl.add(4.1, 4.1, "aborted", ex)
    n = len(e.classes)
    assert n == len(classes_by_hand(ex, 4.1, 4.1, 0.2))
    changed = belief.copy()
    changed[20, 20] = 1  # the centre's cell: 1 of n
    assert n == 5 and bl.refresh(FakeExplorer(changed)) == [] and len(bl) == 1  # 1 of 5 changed: under a quarter
    b4 = Blacklist(radius_m=0.2, forget_fraction=1 / n, check_factor=1.0)
    b4.add(4.1, 4.1, "aborted", ex)
    assert [g.why for g in b4.refresh(FakeExplorer(changed))] == ["aborted"]  # exactly the fraction: forgotten
    b5 = Blacklist(radius_m=0.2, forget_fraction=min(1.0, 1.5 / n), check_factor=1.0)
    b5.add(4.1, 4.1, "aborted", ex)
    assert b5.refresh(FakeExplorer(changed)) == [] and len(b5) == 1


def test_a_goal_given_up_before_any_map_is_kept_and_containment_is_a_closed_disc():
    bl = Blacklist(radius_m=1.0)
    bl.add(3.0, -2.0, "aborted", None)  # no map yet: nothing to compare later, never forgotten by one
    assert bl.refresh(None) == [] and len(bl) == 1
    assert bl.contains(3.0, -1.0) and bl.contains(2.0, -2.0)  # on the circle: inside
    assert not bl.contains(3.0, -0.99) and not bl.contains(-2.0, 3.0) and not bl.contains(10.0, -2.0)
    assert bl.discs() == [(3.0, -2.0, 1.0)]
    bl.clear()
    assert len(bl) == 0 and bl.discs() == []


def test_defaults_are_the_nodes_parameters_and_the_settings_named_in_errors_are_the_ones_given():
    k, b = GoalKeeper(), Blacklist()
    assert (k.tolerance_m, k.progress_timeout_s, k.min_progress_m, k.resend_period_s) == \
        (PARAMS["goal_tolerance"], PARAMS["progress_timeout"], 0.2, PARAMS["resend_period"])
    assert (b.radius_m, b.forget_fraction, b.check_factor) == (PARAMS["blacklist_radius"], PARAMS["blacklist_forget"],
                                                               2.0)
    for kw, name in [("tolerance_m", "goal tolerance"), ("progress_timeout_s", "progress timeout"),
                     ("min_progress_m", "minimum progress"), ("resend_period_s", "resend period")]:
        with pytest.raises(ValueError, match=f"^the {name} must be"):
            GoalKeeper(**{kw: -1.0})
    with pytest.raises(ValueError, match="forget fraction"):
        Blacklist(forget_fraction=0.0)
    assert Blacklist(forget_fraction=1.0).forget_fraction == 1.0


def test_goal_decisions_at_their_boundaries_and_with_unequal_coordinates():
    k = GoalKeeper(tolerance_m=1.0, resend_period_s=0.0)
    assert k.sent(0.0, (0.0, 10.0), (0.0, 0.0)) == 1 and k.sent(0.0, (5.0, 10.0), (0.0, 0.0)) == 2  # ids 1, 2, ...
    k.sent(0.0, (0.0, 10.0), (0.0, 0.0))
    assert k.decide(1.0, (1.0, 10.0)) is None  # exactly the tolerance: the same goal
    assert k.decide(1.0, (0.5, 10.0)) is None and k.decide(1.0, (2.0, 10.0)) == "new goal"
    assert k.decide(1.0, (0.0, 12.0)) == "new goal"
    assert k.decide(1e6, (0.0, 10.0)) is None  # a resend period of 0: never
    r = GoalKeeper(resend_period_s=0.5)
    r.sent(10.0, (0.0, 0.0), (1.0, 1.0))
    assert r.decide(10.4, (0.0, 0.0)) is None and r.decide(10.5, (0.0, 0.0)) == "resend"
    r2 = GoalKeeper(resend_period_s=5.0)
    r2.sent(10.0, (0.0, 0.0), (1.0, 1.0))
    assert r2.decide(12.0, (0.0, 0.0)) is None


def test_progress_is_measured_from_the_distance_at_sending_with_unequal_coordinates_and_exact_boundaries():
    k = GoalKeeper(progress_timeout_s=10.0, min_progress_m=0.25)
    k.sent(0.0, (4.0, 6.0), (1.0, 2.0))  # 5 m away (3-4-5)
    assert not k.stalled(3.0, (4.0 - 3.18, 6.0 - 4.24))  # 5.3 m away: farther, no progress
    assert k.stalled_for(3.0) == 3.0
    assert not k.stalled(5.0, (4.0 - 2.82, 6.0 - 3.76))  # 4.7 m: 0.3 m closer, progress at 5 s
    assert k.stalled_for(6.0) == pytest.approx(1.0)
    e = GoalKeeper(progress_timeout_s=10.0, min_progress_m=0.25)
    e.sent(2.0, (0.0, 0.0), (5.0, 0.0))
    assert not e.stalled(4.0, (4.75, 0.0)) and e.stalled_for(4.0) == 2.0  # exactly min_progress closer: not yet
    assert not e.stalled(12.0, (4.75, 0.0)) and e.stalled(12.5, (4.75, 0.0))  # exactly the timeout: not yet
    f = GoalKeeper(progress_timeout_s=0.5)
    f.sent(0.0, (0.0, 10.0), (0.0, 0.0))
    assert f.stalled(0.6, (0.0, 0.0))
    g = GoalKeeper(progress_timeout_s=10.0, min_progress_m=0.2)
    g.sent(0.0, (0.0, 10.0), (0.0, 0.0))
    assert not g.stalled(5.0, (3.0, 1.0))  # closer in y, farther in x: 9.49 m, progress
    assert g.stalled_for(5.0) == 0.0 and GoalKeeper().stalled_for(7.0) == 0.0
    never = GoalKeeper(progress_timeout_s=0.0)
    never.sent(0.0, (0.0, 10.0), (0.0, 0.0))
    assert not never.stalled(1e9, (0.0, 0.0))  # a timeout of 0: never, even for a goal driven to forever


def test_map_update_bounds_and_values_at_their_edges():
    grid = np.zeros((4, 4), np.int8)
    with pytest.raises(ValueError, match="does not fit"):
        apply_map_update(grid, 0, 0, -1, 1, [])
    with pytest.raises(ValueError, match="does not fit"):
        apply_map_update(grid, 0, 0, 1, -1, [])
    assert apply_map_update(grid, 0, 0, 2, 1, [-1, 100]).tolist()[0] == [-1, 100, 0, 0]  # the extremes are valid
    for bad in ([-2, 0], [0, 101]):
        with pytest.raises(ValueError, match="-1 .unknown. or 0-100"):
            apply_map_update(grid, 0, 0, 2, 1, bad)


def test_parameters_read_text_booleans_as_roslaunch_and_rosparam_give_them_and_keep_their_types():
    for text, value in [("true", True), ("True", True), ("1", True), ("yes", True), ("false", False),
                        ("0", False), ("no", False), (True, True), (False, False)]:
        p = read_params(lambda n, d, t=text: t if n == "return_to_init" else d)
        assert p["return_to_init"] is value, text
    p = read_params(lambda n, d: {"pose_source": "odom", "decision_hz": 0.5, "threads": "3"}.get(n, d))
    assert p["pose_source"] == "odom" and p["decision_hz"] == 0.5 and p["threads"] == 3 and type(p["threads"]) is int
    with pytest.raises(ValueError, match=r"^~progress_timeout must be a non-negative float, got 'soon'$"):
        read_params(lambda n, d: "soon" if n == "progress_timeout" else d)
