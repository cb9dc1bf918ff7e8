"""One decision's pieces, shared by the env (``explore_env.env``) and the online explorer
(``explore_env.robot.online``), so that both build the same observation and drive the same route.

In:  a ``HetGraph`` (``explore_env.graph.hetgraph``), the kind of action mask and graph, the goal being driven to.
Out: the valid actions, the padded observation dict (with ``prev_goal``, and ``fael_hint`` when asked for), the
     route to a chosen node, and the cells the LiDAR has scanned from.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from .graph.hetgraph import HetGraph, homogeneous, observation
from .planners.classical import FAEL
from .world.motion import polyline_cum

PREV_GOAL_M = 1.0  # observation "prev_goal": how far the goal's node may have moved since it was chosen


def mark_scanned(scanned_from: np.ndarray, xy, visited_m: float, res_m: float) -> None:
    """Remember where the LiDAR scanned from (cells within ``visited_m`` of ``xy``): no viewpoint is placed there
    again."""
    rad = visited_m / res_m
    r0, c0 = float(xy[1]) / res_m, float(xy[0]) / res_m
    H, W = scanned_from.shape
    ra, rb = max(0, int(r0 - rad)), min(H, int(r0 + rad) + 1)
    ca, cb = max(0, int(c0 - rad)), min(W, int(c0 + rad) + 1)
    if rb <= ra or cb <= ca:  # the disc lies off the grid (a negative end would index from the far side)
        return
    rr, cc = np.ogrid[ra:rb, ca:cb]
    scanned_from[ra:rb, ca:cb] |= (rr + 0.5 - r0) ** 2 + (cc + 0.5 - c0) ** 2 <= rad * rad


def action_mask(g: HetGraph, mask_kind: str) -> tuple[np.ndarray, bool]:
    """(the valid actions over the graph's nodes, int8 (n,); True when no viewpoint is reachable). "viewpoint":
    the reachable viewpoints; "none": every reachable node. With nothing to choose, staying put is the one action."""
    mask = np.zeros(g.n, np.int8)
    if mask_kind == "viewpoint":
        mask[g.reachable_viewpoints] = 1
        mask[g.robot] = 0
    else:
        mask[np.isfinite(g.dist)] = 1
    if not mask.any():
        mask[g.robot] = 1
    return mask, len(g.reachable_viewpoints) == 0


def mask_blacklisted(g: HetGraph, mask: np.ndarray, discs) -> int:
    """Clear ``mask`` (from ``action_mask``) at the nodes within any disc ``(x, y, radius)`` of ``discs`` (the graph's
    frame): goals given up on (the ROS node's blacklist). Returns how many valid nodes it cleared; when it clears
    them all, staying put is the one valid action again (as ``action_mask`` leaves it when nothing is valid)."""
    discs = np.asarray(discs, np.float64).reshape(-1, 3)
    valid = np.flatnonzero(mask)
    if not len(discs) or not len(valid):
        return 0
    d = np.hypot(g.pos[valid, None, 0] - discs[None, :, 0], g.pos[valid, None, 1] - discs[None, :, 1])
    hit = valid[(d <= discs[None, :, 2]).any(1)]
    mask[hit] = 0
    if not mask.any():
        mask[g.robot] = 1
    return int(len(hit))


def fael_hint(g: HetGraph, mask: np.ndarray, max_nodes: int) -> np.ndarray:
    """FAEL-like's own view of this decision, (max_nodes, 2) float32, 0 off its candidates: column 0 each candidate
    viewpoint's utility ``gain * exp(-lam * path)`` over the largest candidate's (FAEL-like's defaults), column 1 a 1
    at FAEL-like's choice (its route's first viewpoint; ``Planner.candidates``' rule, no loop breaking: the same graph
    gives the same hint). All zeros when only staying put is valid."""
    hint = np.zeros((max_nodes, 2), np.float32)
    fael = FAEL()
    view = SimpleNamespace(graph=g)
    cand = fael.candidates(view, {"action_mask": mask})
    if not len(cand):
        return hint
    util = fael.utility(g, cand)
    top = float(util.max())
    if top > 0:
        hint[cand, 0] = util / top
    hint[int(fael.choose(view, None, cand)), 1] = 1.0
    return hint


def decision_observation(g: HetGraph, max_nodes: int, mask: np.ndarray, graph_kind: str, goal_xy=None,
                         hint: bool = False) -> dict:
    """The observation dict of one decision; ``goal_xy``: the goal the robot is still driving to, or None;
    ``hint``: add ``fael_hint`` (``fael_hint``)."""
    homo = graph_kind == "homo"
    obs = observation(homogeneous(g) if homo else g, max_nodes, mask, homo=homo)
    if hint:
        obs["fael_hint"] = fael_hint(g, mask, max_nodes)
    obs["prev_goal"] = np.zeros(max_nodes, np.int8)
    valid = np.flatnonzero(mask)
    if goal_xy is not None and valid.size:
        # the valid node nearest that goal, within PREV_GOAL_M (the graph is rebuilt at every decision: the goal's
        # viewpoint may move a little or vanish)
        d = np.hypot(*(g.pos[valid] - np.asarray(goal_xy)).T)
        i = int(np.argmin(d))
        if d[i] <= PREV_GOAL_M:
            obs["prev_goal"][valid[i]] = 1
    return obs


def route_to(g: HetGraph, a: int, kept=None) -> np.ndarray:
    """The polyline to drive to node ``a``: the graph's shortest path, or, when ``kept`` = (goal xy, the rest of
    the route being driven to it) names the same goal and that rest is shorter, the rest (see
    ``HetGraphExploreEnv._route_to``)."""
    path = g.path_xy(a)
    if kept is not None and np.array_equal(kept[0], g.pos[a]) and \
            polyline_cum(kept[1])[-1] < polyline_cum(path)[-1] - 1e-9:
        return kept[1]
    return path
