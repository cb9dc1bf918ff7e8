"""The online explorer's input checks at their exact boundaries, each side of each: the constructor's settings, the
map's shape and values, the pose on the grid's edges, the resolution and yaw checks, the scan points and the
blacklist; every refusal by its message, every acceptance by a goal. The numbers come from the documented contract
(the ROS map's -1 / 0-100 cells, map_saver's thresholds, a yaw being the same rotation modulo 2 pi), not from the
code under test; the defaults are pinned to the env's and the ROS node's documented ones."""

import inspect
import math
from pathlib import Path

import numpy as np
import pytest

from explore_env.env import HetGraphExploreEnv
from explore_env.robot.online import Goal, OnlineExplorer

RES = 0.2


def open_grid(h=30, w=40):
    """No walls at the edges: free everywhere but an unknown band to explore (so a pose on any edge cell stands)."""
    g = np.zeros((h, w), np.int8)
    g[:, 30:] = -1
    return g


def explorer(**kw):
    return OnlineExplorer("nearest_frontier", sensor_range_m=5.0, **kw)


def goes(goal):
    assert isinstance(goal, Goal) and goal.done is False and goal.blocked is False and goal.x is not None
    assert 0 < goal.decision_s < 60  # a time taken, in seconds (not a clock reading)
    return goal


# ------------------------------------------------------------------ the constructor's settings

@pytest.mark.parametrize("margin, ok", [(0, True), (0.0, True), (0.5, True), (-1e-9, False), (math.inf, False),
                                        ("2", False)])
def test_canvas_margin_is_any_finite_non_negative_number(margin, ok):
    if ok:
        assert explorer(canvas_margin_m=margin).canvas_margin_m == float(margin)
    else:
        with pytest.raises(ValueError, match=r"canvas_margin_m must be a non-negative number, got "):
            explorer(canvas_margin_m=margin)


@pytest.mark.parametrize("free, occ, ok", [(0, 1, True), (0, 100, True), (25, 65, True), (99, 100, True),
                                           (-1, 65, False), (65, 65, False), (66, 65, False), (25, 101, False)])
def test_thresholds_need_0_le_free_lt_occupied_le_100(free, occ, ok):
    if ok:
        ex = explorer(free_thresh=free, occupied_thresh=occ)
        assert (ex.free_thresh, ex.occupied_thresh) == (free, occ)
    else:
        with pytest.raises(ValueError, match=rf"need 0 <= free_thresh < occupied_thresh <= 100, got {free} and {occ}"):
            explorer(free_thresh=free, occupied_thresh=occ)


@pytest.mark.parametrize("n, ok", [(2, True), (3, True), (1, False), (0, False)])
def test_max_nodes_is_at_least_two(n, ok):
    if ok:
        assert explorer(max_nodes=n).max_nodes == n
    else:
        with pytest.raises(ValueError, match=rf"max_nodes must be at least 2, got {n}"):
            explorer(max_nodes=n)


def test_an_unknown_planner_is_refused_with_the_list_of_planners():
    with pytest.raises(ValueError, match=r"^planner must be 'policy' or one of .+, got 'astar'$") as e:
        OnlineExplorer("astar")
    listed = str(e.value).split("one of ", 1)[1].split(", got")[0].split(", ")
    assert {"nearest_frontier", "fael", "tare"} <= set(listed)


def test_the_robot_settings_are_kept_as_given():
    ex = OnlineExplorer("fael", sensor_range_m=7.5, robot_radius_m=0.3, decision_hz=1.0, sense_every_m=0.7)
    assert (ex.sensor_range_m, ex.robot_radius_m, ex.decision_hz, ex.sense_every_m) == (7.5, 0.3, 1.0, 0.7)
    assert ex.planner_name == "fael" and ex.graph_params.robot_radius_m == 0.3
    assert (ex.graph_kind, ex.mask_kind, ex.hint) == ("hetero", "viewpoint", False)  # what the planners read


def test_the_defaults_are_the_documented_ones():
    """The env's node cap (a smaller one would handicap the network), the ROS node's one thread and the planners'
    loop breaker (docs/robot.md), and a 20 m canvas margin (the module docstring)."""
    p = inspect.signature(OnlineExplorer).parameters
    assert p["max_nodes"].default == inspect.signature(HetGraphExploreEnv).parameters["max_nodes"].default
    assert p["threads"].default == 1 and p["loop_breaker"].default is True and p["canvas_margin_m"].default == 20.0
    assert p["planner"].default == "policy" and p["checkpoint"].default is None
    ex = explorer()  # and what a call without them gets
    assert ex.max_nodes == 2048 and ex.canvas_margin_m == 20.0


def test_a_policy_explorer_runs_torch_on_the_threads_it_is_told_one_by_default():
    import torch

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        OnlineExplorer("policy")
        assert torch.get_num_threads() == 1
        torch.set_num_threads(2)
        OnlineExplorer("policy", threads=1)
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


# ------------------------------------------------------------------ the map

def test_a_flat_array_needs_both_width_and_height():
    g = open_grid()
    for kw in ({"width": 40}, {"height": 30}, {}):
        with pytest.raises(ValueError, match=r"^a flat occupancy array \(a message's data\) needs width and height$"):
            explorer().update(g.ravel(), RES, (0.0, 0.0), (1.0, 1.0), **kw)


@pytest.mark.parametrize("h, w", [(1, 40), (30, 1)])
def test_a_one_cell_wide_map_is_a_map(h, w):
    """Width or height 1 is a valid message; the grid is 1 x n (here with the robot on a free cell)."""
    g = np.zeros((h, w), np.int8)
    g.ravel()[-5:] = -1
    goal = explorer().update(g.ravel(), RES, (0.0, 0.0), (0.1, 0.1), width=w, height=h)
    assert isinstance(goal, Goal)


@pytest.mark.parametrize("w, h, n", [(0, 1200, 1200), (1200, 0, 1200), (41, 30, 1200), (40, 31, 1200), (0, 5, 0),
                                     (5, 0, 0)])
def test_a_message_whose_size_does_not_match_its_data_is_refused_with_both(w, h, n):
    data = open_grid().ravel()[:n]
    with pytest.raises(ValueError, match=rf"width {w} x height {h} = {w * h} cells, data has {n}$"):
        explorer().update(data, RES, (0.0, 0.0), (1.0, 1.0), width=w, height=h)


@pytest.mark.parametrize("w, h", [(41, 30), (40, 31), (30, 40)])
def test_a_2d_grid_with_other_width_or_height_is_refused_with_the_grids_size(w, h):
    with pytest.raises(ValueError, match=rf"width {w} and height {h} do not match the 40 x 30 grid"):
        explorer().update(open_grid(), RES, (0.0, 0.0), (1.0, 1.0), width=w, height=h)


def test_a_2d_grid_with_its_own_width_and_height_is_accepted():
    goes(explorer().update(open_grid(), RES, (0.0, 0.0), (1.0, 1.0), width=40, height=30))


def test_other_shapes_and_cells_are_refused_by_name():
    with pytest.raises(ValueError, match=r"occupancy must be \(height, width\) or flat with width and height, got shape"):
        explorer().update(np.zeros((2, 3, 4), np.int8), RES, (0.0, 0.0), (0.1, 0.1))
    with pytest.raises(ValueError, match=r"occupancy must be an array of int8 cells: "):
        explorer().update([[0, 1], [2]], RES, (0.0, 0.0), (0.1, 0.1))
    with pytest.raises(ValueError, match=r"^the map is empty \(0 cells\)$"):
        explorer().update(np.zeros((0, 5), np.int8), RES, (0.0, 0.0), (0.1, 0.1))


@pytest.mark.parametrize("value, ok", [(-1, True), (0, True), (100, True), (-2, False), (101, False)])
def test_cells_are_minus_one_or_0_to_100(value, ok):
    g = open_grid()
    g[5, 5] = value
    if ok:
        goes(explorer().update(g, RES, (0.0, 0.0), (1.0, 1.0)))
    else:
        with pytest.raises(ValueError, match=rf"occupancy cells must be -1 \(unknown\) or 0-100, got values in "
                                             rf"\[{min(value, -1)}, {max(value, 0)}\]"):
            explorer().update(g, RES, (0.0, 0.0), (1.0, 1.0))


def test_wide_integer_cells_are_read_as_they_are():
    """A grid handed as int64 (or uint8 in 0-100) holds the same map as the int8 one."""
    g = open_grid()
    a, b, c = explorer(), explorer(), explorer()
    ga = a.update(g, RES, (0.0, 0.0), (1.0, 1.0))
    gb = b.update(g.astype(np.int64), RES, (0.0, 0.0), (1.0, 1.0))
    u = np.where(g < 0, 50, g).astype(np.uint8)  # 50: between the thresholds, unknown
    gc = c.update(u, RES, (0.0, 0.0), (1.0, 1.0))
    assert (ga.x, ga.y) == (gb.x, gb.y) == (gc.x, gc.y)
    assert np.array_equal(a.belief, b.belief) and np.array_equal(a.belief, c.belief)


def test_a_map_with_one_free_cell_is_explored_and_one_with_none_is_refused():
    g = np.full((30, 40), -1, np.int8)
    g[5, 5] = 0
    goal = explorer().update(g, RES, (0.0, 0.0), (5 * RES + 0.1, 5 * RES + 0.1))
    assert isinstance(goal, Goal)
    g[5, 5] = 100
    with pytest.raises(ValueError, match=r"the map has no free cell \(all 1200 cells unknown or occupied"):
        explorer().update(g, RES, (0.0, 0.0), (1.1, 1.1))


# ------------------------------------------------------------------ the pose on the grid's edges

@pytest.mark.parametrize("xy, ok", [
    ((0.0, 1.0), True), ((1.0, 0.0), True), ((0.0, 0.0), True),                 # on the low edges: inside
    ((40 * RES - 1e-6, 1.0), True), ((1.0, 30 * RES - 1e-6), True),            # just inside the high edges
    ((40 * RES, 1.0), False), ((1.0, 30 * RES), False),                        # on the high edges: outside
    ((-1e-6, 1.0), False), ((1.0, -1e-6), False),
])
def test_the_pose_is_on_the_map_from_its_low_edge_up_to_but_not_at_its_high_edge(xy, ok):
    g = np.zeros((30, 40), np.int8)
    g[10:20, 15:25] = -1
    if ok:
        assert isinstance(explorer().update(g, RES, (0.0, 0.0), xy), Goal)
    else:
        with pytest.raises(ValueError, match=r"is outside the map \(40 x 30 cells of 0.2 m from origin"):
            explorer().update(g, RES, (0.0, 0.0), xy)


@pytest.mark.parametrize("edge", ["row 0", "column 0", "last row", "last column"])
def test_a_pose_on_a_wall_beside_the_grids_edge_snaps_onto_the_free_edge_cell(edge):
    """The free cells searched around the pose reach the grid's first and last rows and columns: the only free cell
    within the radius (0.25 m) is on the edge, 0.2 m from the pose, the cells between walls."""
    g = np.zeros((30, 40), np.int8)
    g[10:20, 15:25] = -1
    if edge == "row 0":
        g[1:4, 10:20] = 100
        pose, want = (3.1, 0.3), (3.1, 0.1)
    elif edge == "column 0":
        g[10:20, 1:4] = 100
        pose, want = (0.3, 3.1), (0.1, 3.1)
    elif edge == "last row":
        g[26:29, 10:20] = 100
        pose, want = (3.1, 5.7), (3.1, 5.9)
    else:
        g[2:8, 36:39] = 100
        pose, want = (7.7, 1.1), (7.9, 1.1)
    ex = explorer()
    goal = ex.update(g, RES, (0.0, 0.0), pose)
    assert goal.pose_snapped and np.allclose(ex.pos, want)


def test_a_free_cell_exactly_one_radius_away_is_within_reach():
    """The nearest free cell's centre at exactly robot_radius_m from the pose: snapped (the radius is inclusive)."""
    g = np.zeros((30, 40), np.int8)
    g[10:20, 15:25] = -1
    g[:, :10] = 100  # a wall up to x = 2.0; the first free column's centre is x = 2.1
    ex = OnlineExplorer("nearest_frontier", sensor_range_m=5.0, robot_radius_m=0.25)
    goal = ex.update(g, RES, (0.0, 0.0), (2.1 - 0.25, 3.1))
    assert goal.pose_snapped and np.allclose(ex.pos, (2.1, 3.1))
    with pytest.raises(ValueError, match="stands on an occupied cell"):
        explorer().update(g, RES, (0.0, 0.0), (2.1 - 0.25 - 1e-6, 3.1))


def test_a_pose_in_unknown_space_is_named_unknown():
    g = np.full((30, 40), -1, np.int8)
    g[:, :5] = 0
    with pytest.raises(ValueError, match="the robot stands on an unknown cell with no free cell within its radius"):
        explorer().update(g, RES, (0.0, 0.0), (4.0, 3.0))


def test_a_pose_on_a_free_cell_is_not_snapped_and_the_belief_is_int8_cells():
    ex = explorer()
    goal = ex.update(open_grid(), RES, (0.0, 0.0), (1.05, 1.05))
    assert goal.pose_snapped is False and np.allclose(ex.pos, (1.05, 1.05))
    assert ex.belief.dtype == np.int8 and ex.belief.shape == (30, 40)  # the env's belief convention


def test_a_map_all_known_is_done_with_its_reason_and_time():
    g = np.zeros((30, 40), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 100
    goal = explorer().update(g, RES, (0.0, 0.0), (3.0, 3.0))
    assert goal.done is True and goal.x is None and goal.blocked is False
    assert goal.reason == "no reachable frontier is left: exploration is complete" and 0 < goal.decision_s < 60


# ------------------------------------------------------------------ the map frame across calls

@pytest.mark.parametrize("dyaw, ok", [(2 * math.pi, True), (-2 * math.pi, True), (4 * math.pi, True),
                                      (1e-7, True), (math.pi, False), (2e-6, False), (2 * math.pi + 2e-6, False)])
def test_the_origins_yaw_may_change_only_by_whole_turns(dyaw, ok):
    ex = explorer()
    ex.update(open_grid(), RES, (0.0, 0.0, 0.3), (1.0, 1.0))
    # the same world: the grid at the same place and rotation (only the yaw's number differs by whole turns)
    call = lambda: ex.update(open_grid(), RES, (0.0, 0.0, 0.3 + dyaw), (1.0, 1.0))  # noqa: E731
    if ok:
        goes(call())
    else:
        with pytest.raises(ValueError, match=r"the map origin's yaw changed from 0.3 to .* rad mid-run; call reset\(\)"):
            call()


@pytest.mark.parametrize("res, ok", [(RES * (1 + 1e-12), True), (RES * (1 + 1e-6), False)])
def test_the_resolution_may_not_change_beyond_rounding(res, ok):
    ex = explorer()
    ex.update(open_grid(), RES, (0.0, 0.0), (1.0, 1.0))
    if ok:
        goes(ex.update(open_grid(), res, (0.0, 0.0), (1.0, 1.0)))
    else:
        with pytest.raises(ValueError, match=r"call reset\(\) to start over at the new resolution$"):
            ex.update(open_grid(), res, (0.0, 0.0), (1.0, 1.0))


# ------------------------------------------------------------------ scan points, the path, the blacklist

def test_a_move_of_exactly_the_sensor_range_marks_the_path_and_a_longer_one_the_pose_alone():
    """Without scan points the path from the last pose is marked every sense_every_m, up to a move of the sensor
    range inclusive; a longer jump (a relocalisation) marks the new pose alone."""
    def marked_midpoint(step):
        ex = OnlineExplorer("nearest_frontier", sensor_range_m=2.0, sense_every_m=0.5)
        g = np.zeros((30, 60), np.int8)
        g[:, 50:] = -1
        ex.update(g, RES, (0.0, 0.0), (1.0, 3.0))
        ex.update(g, RES, (0.0, 0.0), (1.0 + step, 3.0))
        mid = ex.to_canvas(np.array([1.0 + step / 2, 3.0]))
        return bool(ex.scanned_from[int(mid[1] / RES), int(mid[0] / RES)])

    assert marked_midpoint(2.0) and not marked_midpoint(2.0 + 0.3)


def test_a_short_move_marks_its_path_not_only_its_ends():
    """A move of 0.9 m (under twice visited_m) with sense_every_m 0.25: a place 0.35 m beside its middle is within
    visited_m (0.5 m) of a mark on the path, and 0.57 m from both ends (a 0.1 m grid, so cells do not blur it)."""
    res = 0.1
    g = np.zeros((60, 120), np.int8)
    g[:, 100:] = -1
    ex = OnlineExplorer("nearest_frontier", sensor_range_m=5.0, sense_every_m=0.25)
    ex.update(g, res, (0.0, 0.0), (2.0, 3.0))
    ex.update(g, res, (0.0, 0.0), (2.9, 3.0))
    beside = ex.to_canvas(np.array([2.45, 3.35]))
    assert ex.scanned_from[int(beside[1] / res), int(beside[0] / res)]
    far = ex.to_canvas(np.array([2.45, 3.75]))  # 0.75 m off the path: not
    assert not ex.scanned_from[int(far[1] / res), int(far[0] / res)]


def test_scan_points_refused_by_name():
    ex = explorer()
    with pytest.raises(ValueError, match=r"^scan_points must be finite \(x, y\) positions$"):
        ex.update(open_grid(), RES, (0.0, 0.0), (1.0, 1.0), scan_points=[(1.0, math.inf)])
    with pytest.raises(ValueError, match=r"^scan_points must be \(x, y\) positions, got "):
        ex.update(open_grid(), RES, (0.0, 0.0), (1.0, 1.0), scan_points=[(1.0, 2.0, 3.0)])


@pytest.mark.parametrize("bl", [[], np.zeros((0, 3)), None])
def test_an_empty_blacklist_blocks_nothing(bl):
    a, b = explorer(), explorer()
    ga = goes(a.update(open_grid(), RES, (0.0, 0.0), (1.0, 1.0), blacklist=bl))
    gb = goes(b.update(open_grid(), RES, (0.0, 0.0), (1.0, 1.0)))
    assert (ga.x, ga.y) == (gb.x, gb.y) and ga.blacklisted == 0


def test_one_blacklisted_disc_is_one_disc():
    """A single (x, y, r) triple, as a list of one, over the map's only viewpoint: that goal is not chosen, and the
    explorer says it is blocked by the blacklist, not done."""
    first = goes(explorer().update(open_grid(), RES, (0.0, 0.0), (1.0, 1.0)))
    second = explorer().update(open_grid(), RES, (0.0, 0.0), (1.0, 1.0), blacklist=[(first.x, first.y, 0.05)])
    assert second.blocked is True and second.done is False and second.blacklisted == 1 and second.x is None
    assert second.reason == "all 1 reachable viewpoints are blacklisted" and 0 < second.decision_s < 60


@pytest.mark.parametrize("bl, match", [
    ([(1.0, 1.0, 0.0)], r"^blacklist entries must be finite with a positive radius$"),
    ([(1.0, 1.0, -0.1)], r"^blacklist entries must be finite with a positive radius$"),
    ([(1.0, math.nan, 0.1)], r"^blacklist entries must be finite with a positive radius$"),
    ([(1.0, 1.0)], r"blacklist must be \(x, y, radius\) triples, got shape \(1, 2\)"),
    ([(1.0, 1.0, 0.1, 0.0)], r"blacklist must be \(x, y, radius\) triples, got shape \(1, 4\)"),
    ([[1.0, 1.0, 0.1], [1.0]], r"blacklist must be \(x, y, radius\) triples: "),
])
def test_bad_blacklists_are_refused_by_name(bl, match):
    with pytest.raises(ValueError, match=match):
        explorer().update(open_grid(), RES, (0.0, 0.0), (1.0, 1.0), blacklist=bl)


def test_a_pose_that_is_not_numbers_is_refused_with_what_was_given():
    with pytest.raises(ValueError, match=r"^pose must be \(x, y\) or \(x, y, yaw\) numbers, got 'here'$"):
        explorer().update(open_grid(), RES, (0.0, 0.0), "here")


# ------------------------------------------------------------------ what the planner is handed

def recording(ex):
    seen, orig = [], ex.planner
    ex.planner = lambda e, o: (seen.append(o), orig(e, o))[1]
    return seen


def test_the_planner_is_handed_the_goal_still_being_driven_to_and_no_hint_for_a_classical_planner():
    """prev_goal: nothing at the first decision; on the way to a goal, one flag, on the valid node nearest that goal
    in the world (within PREV_GOAL_M). A classical planner gets no FAEL-like hint (it is not a network)."""
    from explore_env.decision import PREV_GOAL_M

    g = np.zeros((30, 60), np.int8)
    g[:, 45:] = -1
    ex = OnlineExplorer("fael", sensor_range_m=5.0)
    seen = recording(ex)
    first = goes(ex.update(g, RES, (0.0, 0.0), (1.0, 3.0)))
    assert not seen[0]["prev_goal"].any() and "fael_hint" not in seen[0]
    a, b = first.route[0], first.route[1]
    on_route = a + 0.5 * (b - a) / np.hypot(*(b - a))  # half a metre along the route's first leg
    ex.update(g, RES, (0.0, 0.0), tuple(on_route))
    flags = np.flatnonzero(seen[1]["prev_goal"])
    assert len(flags) == 1 and "fael_hint" not in seen[1]
    valid = np.flatnonzero(ex.mask)
    world = ex.to_world(ex.graph.pos[valid].astype(float)).reshape(-1, 2)
    d = np.hypot(world[:, 0] - first.x, world[:, 1] - first.y)
    assert valid[np.argmin(d)] == flags[0] and d.min() <= PREV_GOAL_M


def test_a_policy_explorer_loads_the_checkpoint_it_is_given_with_the_loop_breaker_it_is_told():
    import torch

    drle = Path(__file__).resolve().parent.parent / "checkpoints" / "drle_like.pt"  # wherever pytest runs from
    ex = OnlineExplorer("policy", checkpoint=str(drle), loop_breaker=False, threads=1)
    assert ex.planner.args.encoder == "mha" and ex.planner.loop_breaker is False and torch.get_num_threads() == 1
    assert (ex.graph_kind, ex.mask_kind, ex.hint) == (ex.planner.args.graph, ex.planner.args.action_mask, False)
    assert ex.planner_name == "policy"
    default = OnlineExplorer("policy")
    assert default.planner.args.encoder == "hybrid" and default.planner.loop_breaker is True


def test_a_planner_that_picks_a_masked_node_is_a_bug_named_as_such():
    ex = explorer()
    ex.update(open_grid(), RES, (0.0, 0.0), (1.0, 1.0))
    ex.planner = lambda e, o: int(o["robot_index"])  # the robot's own node: never a valid goal
    with pytest.raises(RuntimeError, match=r"^nearest_frontier picked the masked node \d+$"):
        ex.update(open_grid(), RES, (0.0, 0.0), (1.0, 1.0))
