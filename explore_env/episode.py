"""The one episode loop: any planner (classical, or ``explore_env.planners.policy.PolicyPlanner``) from
``env.reset(seed)`` to the episode's end, returning the Table I record. Every caller uses it:
``benchmarks/table1.py``, the ablations' evaluation, ``benchmarks/agreement.py`` and
``explore.py``."""

from __future__ import annotations

import time

import numpy as np

COVERAGE_LEVELS = tuple(round(0.05 * k, 2) for k in range(1, 20))  # 5 %, 10 %, ... 95 %


def run_episode(env, planner, seed: int, keep_trajectory: bool = False, on_step=None) -> dict:
    """One episode from ``env.reset(seed=seed)`` to its end. Returns the Table I record:
    ``completed``, ``coverage``, ``exploration_time_s``, ``distance_m``, ``decisions``,
    ``runtime_s`` (mean wall-clock seconds per decision: the env's sensing and graph
    update, ``env.last_compute_s``, plus the planner's own time), ``plan_time_s``
    and ``graph_time_s`` (its two parts), ``start_xy``, ``map``; ``distance_at_coverage``
    (the distance driven when coverage first reached 5 %, 10 %, ... 95 %; None for a level
    never reached), ``goal_switches`` (decisions whose goal lies more than 1 m from the
    previous decision's goal while that goal was still more than 1 m away: a change of
    mind, not an arrival); ``return`` (the sum of rewards), ``start_coverage``, ``loops_broken`` (how often
    the planner's loop breaker acted, see explore_env.planners.classical.Planner); and ``trajectory`` (M, 2) when
    asked. ``planner`` is anything with ``reset(env)`` and ``planner(env, obs) -> action``;
    ``on_step(env, obs, action)``, when given, is called before every step (the observation the action was
    chosen from). Raises ``ValueError`` if the planner picks a masked action."""
    obs, info = env.reset(seed=seed)
    u = env.unwrapped
    start = [float(v) for v in u.pos]
    start_coverage = float(info["coverage"])
    planner.reset(u)
    plan_s = graph_s = 0.0
    n = switches = 0
    ret = 0.0
    reached = [0.0 if info["coverage"] >= level - 1e-9 else None for level in COVERAGE_LEVELS]  # seen at the start
    goal = None
    done = False
    while not done:
        t0 = time.perf_counter()
        a = planner(u, obs)
        plan_s += time.perf_counter() - t0
        if not (0 <= a < len(obs["action_mask"]) and obs["action_mask"][a]):
            raise ValueError(f"{planner.name} picked the masked action {a} at decision {n}")
        new_goal = np.array(u.graph.pos[a], np.float64)
        if goal is not None and np.hypot(*(new_goal - goal)) > 1.0 and np.hypot(*(np.asarray(u.pos) - goal)) > 1.0:
            switches += 1
        goal = new_goal
        if on_step is not None:
            on_step(u, obs, a)
        obs, reward, term, trunc, info = env.step(a)
        ret += float(reward)
        graph_s += u.last_compute_s
        for q, level in enumerate(COVERAGE_LEVELS):
            if reached[q] is None and info["coverage"] >= level - 1e-9:
                reached[q] = float(info["distance_m"])
        n += 1
        done = term or trunc
    rec = {
        "completed": bool(info["completed"]),
        "coverage": float(info["coverage"]),
        "exploration_time_s": float(info["exploration_time_s"]),
        "distance_m": float(info["distance_m"]),
        "decisions": int(info["decisions"]),
        "truncated": bool(trunc and not term),
        "runtime_s": (plan_s + graph_s) / max(n, 1),
        "plan_time_s": plan_s / max(n, 1),
        "graph_time_s": graph_s / max(n, 1),
        "start_xy": start,
        "map": u.gm.name,
        "distance_at_coverage": reached,
        "goal_switches": switches,
        "return": ret,
        "start_coverage": start_coverage,
        "loops_broken": int(getattr(planner, "loops_broken", 0)),
    }
    if keep_trajectory:
        rec["trajectory"] = np.asarray(u.trajectory, np.float64)
    return rec
