"""The online explorer (explore_env.robot.online): the same goals as the env's episode on a fixed map, closed loops with a
simulated robot on a map that grows and moves its origin, the frames, and every bad input refused by name with the
explorer's state left as it was."""

import math

import gymnasium as gym
import numpy as np
import pytest

import explore_env  # noqa: F401
from explore_env.episode import run_episode
from explore_env.graph.hetgraph import GraphParams, lattice_cells
from explore_env.planners.classical import make_planner
from explore_env.planners.policy import PolicyPlanner
from explore_env.robot.online import Goal, OnlineExplorer
from explore_env.world.maps import FREE, OCCUPIED, UNKNOWN
from explore_env.world.scenes import make_scene
from tests.sim_robot import SimRobot


def grid_of(belief):
    return np.where(belief == UNKNOWN, -1, np.where(belief == FREE, 0, 100)).astype(np.int8)


@pytest.fixture(scope="module")
def policy_explorer():
    return OnlineExplorer(sensor_range_m=10.0)


# --------------------------------------------------------------------------- the env's decisions

@pytest.mark.parametrize("planner", ["policy", "tare"])
def test_on_a_fixed_map_it_picks_the_env_episodes_goals(planner):
    """The env's belief, pose and scan positions handed over as an OccupancyGrid each decision: every goal is the
    node the same planner picks inside the env, to the end of the episode."""
    kw = dict(scene="partitions", map_side_m=24.0, res_m=0.2, sensor_range_m=10.0, decision_hz=2.0)
    env = gym.make("explore_env/HetGraphExplore-v0", **kw).unwrapped
    ref = PolicyPlanner(loop_breaker=True) if planner == "policy" else make_planner(planner)
    picked = []
    rec = run_episode(env, ref, seed=5, on_step=lambda u, o, a: picked.append(a))
    assert rec["completed"]

    env = gym.make("explore_env/HetGraphExplore-v0", **kw).unwrapped
    scans, sense = [], env._sense
    env._sense = lambda xy: (scans.append(np.array(xy, float)), sense(xy))
    env.reset(seed=5)
    ex = OnlineExplorer(planner, sensor_range_m=10.0)
    got, done = [], False
    while not done:
        pts = scans[:]
        scans.clear()
        goal = ex.update(grid_of(env.belief), 0.2, (0.0, 0.0), (*env.pos, 0.3), scan_points=pts)
        assert not goal.done and np.allclose(env.graph.pos[goal.node], (goal.x, goal.y))
        assert np.allclose(goal.route[0], env.pos) and np.allclose(goal.route[-1], (goal.x, goal.y))
        got.append(goal.node)
        _, _, term, trunc, _ = env.step(goal.node)
        done = term or trunc
    assert got == picked


# --------------------------------------------------------------------------- closed loops

def closed_loop(ex, robot, max_decisions=1500):
    goal = None
    for _ in range(max_decisions):
        grid, res, origin = robot.map_message()
        goal = ex.update(grid, res, origin, robot.pose())
        if goal.done or robot.coverage() >= 0.95:
            break
        robot.follow(goal.route)
    return goal


def test_closed_loop_on_a_growing_re_origined_map_reaches_the_coverage_goal(policy_explorer):
    """SLAM-like: the map holds only what was seen (it grows, its origin moves down and left), in a frame whose
    origin is not the grid's; the robot drives the returned routes. The canvas grows and the run completes."""
    gm = make_scene("pillars", 3, width_m=28.0, height_m=28.0, res_m=0.2)
    robot = SimRobot(gm, sensor_range_m=10.0, seed=3, world_origin=(-7.3, 2.1), crop=True)
    ex = policy_explorer
    ex.reset()
    closed_loop(ex, robot)
    assert robot.coverage() >= 0.95
    assert ex.canvas_regrowths >= 1  # the map outgrew the first canvas: the frame moved and the run went on
    assert ex.decisions > 20


def test_closed_loop_with_a_classical_planner_ends_done_when_no_frontier_is_left():
    gm = make_scene("maze", 1, width_m=16.0, height_m=16.0, res_m=0.2)
    robot = SimRobot(gm, sensor_range_m=8.0, seed=1, crop=True)
    ex = OnlineExplorer("fael", sensor_range_m=8.0)
    goal = None
    for _ in range(2000):
        grid, res, origin = robot.map_message()
        goal = ex.update(grid, res, origin, robot.pose())
        if goal.done:
            break
        robot.follow(goal.route)
    assert goal.done and "no reachable frontier" in goal.reason
    assert goal.x is None and len(goal.route) == 0
    assert robot.coverage() >= 0.95


# --------------------------------------------------------------------------- frames

def room(h=30, w=40, res=0.2):
    """A walled room, all known: (int8 grid, a free pose at its centre)."""
    g = np.zeros((h, w), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 100
    return g, (w * res / 2, h * res / 2)


def test_frames_round_trip_under_a_yawed_origin():
    ex = OnlineExplorer("nearest_frontier", sensor_range_m=5.0)
    g, _ = room()
    g[1:-1, 20:] = -1  # unknown beyond x = 4 m of the grid: a frontier to go to
    yaw = 0.7
    origin = (3.0, -2.0, yaw)
    local = np.array([1.5, 3.0])  # a free spot in the grid's own frame
    c, s = math.cos(yaw), math.sin(yaw)
    pose_world = (origin[0] + c * local[0] - s * local[1], origin[1] + s * local[0] + c * local[1])
    goal = ex.update(g, 0.2, origin, pose_world)
    assert not goal.done
    assert np.allclose(ex.pos, local)  # the first map is the canvas: its frame is the grid's
    assert np.allclose(ex.to_world(ex.to_canvas(np.array([[1.0, 2.0], [-3.0, 0.5]]))), [[1.0, 2.0], [-3.0, 0.5]])
    assert np.allclose(goal.route[0], pose_world)
    gx, gy = ex.to_canvas(np.array([goal.x, goal.y]))
    assert 0 <= gx < 40 * 0.2 and 0 <= gy < 30 * 0.2 and g[int(gy / 0.2), int(gx / 0.2)] == 0


def test_a_map_inside_the_canvas_keeps_the_canvas_and_a_map_beyond_it_grows_it_by_the_margin():
    ex = OnlineExplorer("nearest_frontier", sensor_range_m=5.0, canvas_margin_m=2.0)
    g, pose = room()
    g[1:-1, 30:-1] = -1
    ex.update(g, 0.2, (0.0, 0.0), pose)
    assert ex.belief.shape == (30, 40) and ex.canvas_regrowths == 0
    ex.update(g[:, 5:], 0.2, (1.0, 0.0), pose)  # the same world, cropped on the left: inside the canvas
    assert ex.belief.shape == (30, 40) and ex.canvas_regrowths == 0
    assert (ex.belief[:, :5] == UNKNOWN).all()  # what the map no longer holds is unknown again
    big = np.full((30, 50), -1, np.int8)
    big[:, 10:] = g
    before = ex.pos.copy()
    ex.update(big, 0.2, (-2.0, 0.0), pose)  # 10 cells more on the left: grown by them plus the 2 m margin, rounded
    # up to the period of the graph's block grids: lcm of the frontier's 10, the border's 15, the skeleton's 12 and
    # the coarse grids' 2 cells at 0.2 m/cell
    assert lattice_cells(GraphParams(), 0.2) == 60
    assert ex.belief.shape == (30, 40 + 60) and ex.canvas_regrowths == 1
    assert np.allclose(ex.pos - before, [60 * 0.2, 0.0])  # the frame moved; the robot did not
    assert np.allclose(ex.to_world(ex.pos), pose)


# --------------------------------------------------------------------------- the pose

def test_a_pose_on_an_occupied_cell_next_to_free_space_snaps_and_one_deep_in_a_wall_is_refused():
    ex = OnlineExplorer("nearest_frontier", sensor_range_m=5.0)
    g, _ = room()
    g[1:-1, 30:-1] = -1
    goal = ex.update(g, 0.2, (0.0, 0.0), (0.19, 3.05))  # the wall cell at x = 0..0.2, free from x = 0.2
    assert goal.pose_snapped and np.allclose(ex.pos, (0.3, 3.1))
    thick = g.copy()
    thick[:, :5] = 100
    ex.reset()
    with pytest.raises(ValueError, match="occupied cell with no free cell within its radius"):
        ex.update(thick, 0.2, (0.0, 0.0), (0.1, 3.0))


# --------------------------------------------------------------------------- bad input

def state(ex):
    return (None if ex.belief is None else ex.belief.copy(), None if ex.pos is None else ex.pos.copy(),
            None if ex.scanned_from is None else ex.scanned_from.copy(), ex.decisions, ex.res_m, ex._route)


def same_state(a, b):
    for x, y in zip(a, b):
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y)
        elif isinstance(x, tuple):
            assert all(np.array_equal(p, q) for p, q in zip(x, y))
        else:
            assert x == y


g0, pose0 = room()
g0[1:-1, 30:-1] = -1


@pytest.mark.parametrize("call, match", [
    (lambda ex: ex.update(g0, 0.2, (0.0, 0.0), (math.nan, 1.0)), "pose must be"),
    (lambda ex: ex.update(g0, 0.2, (0.0, 0.0), (1.0,)), "pose must be"),
    (lambda ex: ex.update(g0, 0.2, (0.0, 0.0), (50.0, 1.0)), "outside the map"),
    (lambda ex: ex.update(g0, 0.2, (0.0, 0.0), (-0.1, 1.0)), "outside the map"),
    (lambda ex: ex.update(np.full((30, 40), -1, np.int8), 0.2, (0.0, 0.0), pose0), "no free cell"),
    (lambda ex: ex.update(g0, 0.1, (0.0, 0.0), pose0), "resolution changed from 0.2 to 0.1"),
    (lambda ex: ex.update(g0, 0.0, (0.0, 0.0), pose0), "resolution must be a positive number"),
    (lambda ex: ex.update(g0.ravel(), 0.2, (0.0, 0.0), pose0, width=41, height=30), "size does not match"),
    (lambda ex: ex.update(g0.ravel(), 0.2, (0.0, 0.0), pose0), "needs width and height"),
    (lambda ex: ex.update(g0.astype(np.float32), 0.2, (0.0, 0.0), pose0), "integer cells"),
    (lambda ex: ex.update(np.where(g0 == 100, 101, g0), 0.2, (0.0, 0.0), pose0), "-1 \\(unknown\\) or 0-100"),
    (lambda ex: ex.update(g0, 0.2, (0.0, 0.0, 0.5), pose0), "yaw changed"),
    (lambda ex: ex.update(g0, 0.2, (0.0, math.inf), pose0), "origin must be"),
    (lambda ex: ex.update(np.zeros((0, 5), np.int8), 0.2, (0.0, 0.0), pose0), "empty"),
    (lambda ex: ex.update(g0, 0.2, (0.0, 0.0), pose0, scan_points=[(1.0, math.nan)]), "scan_points must be finite"),
])
def test_bad_input_is_refused_by_name_and_leaves_the_state_as_it_was(call, match):
    ex = OnlineExplorer("nearest_frontier", sensor_range_m=5.0)
    first = ex.update(g0, 0.2, (0.0, 0.0), pose0)
    assert not first.done
    before = state(ex)
    with pytest.raises(ValueError, match=match):
        call(ex)
    same_state(before, state(ex))
    again = ex.update(g0, 0.2, (0.0, 0.0), pose0)  # and it goes on as if nothing had happened
    assert isinstance(again, Goal) and not again.done


def test_the_flat_message_data_with_width_and_height_is_the_grid():
    a, b = OnlineExplorer("fael", sensor_range_m=5.0), OnlineExplorer("fael", sensor_range_m=5.0)
    ga = a.update(g0, 0.2, (1.0, 2.0), (pose0[0] + 1.0, pose0[1] + 2.0))
    gb = b.update(g0.ravel().tolist(), 0.2, (1.0, 2.0), (pose0[0] + 1.0, pose0[1] + 2.0), width=40, height=30)
    assert (ga.x, ga.y) == (gb.x, gb.y) and np.array_equal(ga.route, gb.route)


def test_occupancy_thresholds_follow_map_saver():
    ex = OnlineExplorer("nearest_frontier", sensor_range_m=5.0)
    g = g0.copy()
    g[5, 5], g[5, 6], g[5, 7], g[5, 8] = 25, 26, 64, 65
    ex.update(g, 0.2, (0.0, 0.0), pose0)
    assert [ex.belief[5, c] for c in (5, 6, 7, 8)] == [FREE, UNKNOWN, UNKNOWN, OCCUPIED]


def test_constructor_refuses_bad_settings_by_name():
    for kw, match in ((dict(planner="astar"), "planner must be"), (dict(robot_radius_m=0.0), "robot_radius_m"),
                      (dict(planner="fael", checkpoint="x.pt"), "checkpoint is for"),
                      (dict(free_thresh=70), "free_thresh < occupied_thresh")):
        with pytest.raises(ValueError, match=match):
            OnlineExplorer(**kw)


def test_a_closed_room_all_known_is_done_at_once():
    ex = OnlineExplorer("nearest_frontier", sensor_range_m=5.0)
    g, pose = room()
    goal = ex.update(g, 0.2, (0.0, 0.0), pose)
    assert goal.done and goal.x is None
