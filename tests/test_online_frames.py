"""The online explorer's frames against an invariance that shares none of its code: the same world handed over in
another map frame (shifted, rotated, or as a map that grows and moves its origin every decision) gives the same
goals and routes in the world, to a fraction of a cell.

A simulated robot explores in the identity frame; every decision's map, pose and scan positions are recorded and
replayed to a second explorer with every map-frame quantity moved by a rigid transform T (the grid's cells are the
same; only its origin, the pose and the scan points move), or with the grid padded by unknown cells that change
from decision to decision (every grid holds the true map inside more unknown cells than the LiDAR reaches, so the
padding adds no information: it only moves the grid's edges). The second explorer's goals, moved back by T^-1
here, must be the first's.
"""

import math

import numpy as np
import pytest

from explore_env.robot.online import OnlineExplorer
from explore_env.world.scenes import make_scene
from tests.sim_robot import SimRobot

RES = 0.2
PAD = 45  # unknown cells around the true map in every grid handed over: more than the LiDAR's 8 m reaches


def padded(grid, left, right, down, up):
    big = np.full((grid.shape[0] + down + up, grid.shape[1] + left + right), -1, np.int8)
    big[down:down + grid.shape[0], left:left + grid.shape[1]] = grid
    return big


def record(planner: str, decisions: int, seed: int = 4):
    """(grid, pose, scan points, goal, route) of each decision of a closed loop in the identity frame."""
    gm = make_scene("pillars", seed, width_m=20, height_m=20, res_m=RES)
    robot = SimRobot(gm, sensor_range_m=8.0, seed=seed)
    ex = OnlineExplorer(planner, sensor_range_m=8.0)
    out = []
    for _ in range(decisions):
        grid, res, origin = robot.map_message()
        grid = padded(grid, PAD, PAD, PAD, PAD)  # the world beyond the true map is unknown, not absent
        pose, scans = robot.pose(), robot.take_scans()
        goal = ex.update(grid, res, (-PAD * res, -PAD * res), pose, scan_points=scans)
        if goal.done:
            break
        out.append((grid, pose, np.asarray(scans), np.array([goal.x, goal.y]), goal.route.copy()))
        robot.follow(goal.route)
    assert len(out) >= 5
    return out


def rigid(t):
    """(apply, undo) of the rigid transform t = (tx, ty, yaw) on (..., 2) arrays."""
    tx, ty, th = t
    c, s = math.cos(th), math.sin(th)
    R = np.array([[c, -s], [s, c]])

    def apply(p):
        return np.asarray(p, np.float64) @ R.T + [tx, ty]

    def undo(p):
        return (np.asarray(p, np.float64) - [tx, ty]) @ R

    return apply, undo


@pytest.fixture(scope="module", params=["fael", "policy"])
def episode(request):
    return request.param, record(request.param, 12 if request.param == "fael" else 8)


@pytest.mark.parametrize("t", [(7.3, -2.1, 0.0), (-40.0, 15.5, 0.9), (0.0, 0.0, -2.6), (1e3, -1e3, math.pi)])
def test_a_shifted_or_rotated_map_frame_gives_the_same_goals_in_the_world(episode, t):
    planner, steps = episode
    apply, undo = rigid(t)
    ex = OnlineExplorer(planner, sensor_range_m=8.0)
    for grid, pose, scans, goal_xy, route in steps:
        p = apply(pose[:2])
        g = ex.update(grid, RES, (*apply([-PAD * RES, -PAD * RES]), t[2]), (p[0], p[1], pose[2] + t[2]),
                      scan_points=apply(scans))
        assert not g.done
        assert np.allclose(undo([g.x, g.y]), goal_xy, atol=1e-6), (undo([g.x, g.y]), goal_xy)
        assert len(g.route) == len(route) and np.allclose(undo(g.route), route, atol=1e-6)


def test_a_map_that_grows_and_moves_its_origin_every_decision_gives_the_same_goals(episode):
    """After the first map, each decision the grid arrives padded with a different number of unknown cells on each
    side (its origin moved to match), as a SLAM map grows and re-origins: the canvas regrows, and the goals are the
    ones a canvas that never had to grow gives."""
    planner, steps = episode
    rng = np.random.default_rng(0)
    ex = OnlineExplorer(planner, sensor_range_m=8.0, canvas_margin_m=1.0)
    for k, (grid, pose, scans, goal_xy, route) in enumerate(steps):
        left, right, down, up = (int(v) for v in rng.integers(0, 12 + 4 * k, 4)) if k else (0, 0, 0, 0)
        g = ex.update(padded(grid, left, right, down, up), RES, (-(PAD + left) * RES, -(PAD + down) * RES), pose,
                      scan_points=scans)
        assert np.allclose([g.x, g.y], goal_xy, atol=1e-6), (k, [g.x, g.y], goal_xy)
        assert len(g.route) == len(route) and np.allclose(g.route, route, atol=1e-6)
    assert ex.canvas_regrowths >= 1


def fresh_route(ex, g):
    return ex.to_world(ex.graph.path_xy(g.node))


def test_a_route_kept_across_a_regrowth_is_the_one_a_canvas_that_never_grew_keeps():
    """Decision 2 of this episode keeps the rest of decision 1's route (shorter than the graph's fresh path from
    where the robot stands). Replayed with the grid padded on its low sides at exactly that decision, the canvas
    grows there and its frame moves: the route kept across the move must be the one a canvas that never grew
    keeps, to a fraction of a cell, and still the kept one, not a fresh path."""
    steps = record("fael", 6, seed=1)
    ref = OnlineExplorer("fael", sensor_range_m=8.0)
    ex = OnlineExplorer("fael", sensor_range_m=8.0, canvas_margin_m=1.0)
    kept_at_regrowth = 0
    for k, (grid, pose, scans, goal_xy, route) in enumerate(steps):
        r = ref.update(grid, RES, (-PAD * RES, -PAD * RES), pose, scan_points=scans)
        left, down = (30, 0) if k >= 2 else (0, 0)  # from decision 2 on the map arrives 6 m wider on its low x side
        before = ex.canvas_regrowths
        g = ex.update(padded(grid, left, 0, down, 0), RES, (-(PAD + left) * RES, -(PAD + down) * RES), pose,
                      scan_points=scans)
        assert ex.canvas_regrowths == before + (k == 2)
        assert np.allclose([g.x, g.y], [r.x, r.y], atol=1e-6), (k, [g.x, g.y], [r.x, r.y])
        assert len(g.route) == len(r.route) and np.allclose(g.route, r.route, atol=1e-6), k
        fresh = fresh_route(ref, r)
        kept = not (len(fresh) == len(r.route) and np.allclose(fresh, r.route))
        if k == 2:
            assert kept  # the case this test is about: a kept route, across the regrowth
            # by hand: where the robot stands, then decision 1's route beyond the segment it stands on
            prev = steps[1][4]
            a, b = prev[:-1], prev[1:]
            t = np.clip(np.einsum("ij,ij->i", pose[:2] - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
            on = np.flatnonzero(np.hypot(*(a + t[:, None] * (b - a) - pose[:2]).T) < 1e-6)
            assert len(on) >= 1
            expect = np.concatenate([np.asarray(pose[:2])[None], prev[on[-1] + 1:]])
            assert len(g.route) == len(expect) and np.allclose(g.route, expect, atol=1e-6)
            kept_at_regrowth += 1
    assert kept_at_regrowth == 1
