"""FAEL-like improved by rollouts: a planner that tries FAEL-like's alternatives on a copy of the world.

In:  the (unwrapped) ``HetGraphExploreEnv`` and the observation dict, as every planner.
Out: ``RolloutFAEL``, a planner that knows the world (Table I's ``fael_rollout`` row): issue 33's candidate teacher,
     measured as a planner before anything imitates it.

At an evaluation point the planner lists its options: **follow FAEL-like** for ``hold`` decisions, or **drive to one
of FAEL-like's next best viewpoints** (the ``alternatives`` candidates of highest FAEL-like utility other than its
own choice) for up to ``hold`` decisions or until it is reached. Each option is played on a deep copy of the env
(which holds the true map: this planner knows the world, like ``explore_env.planners.oracle``'s, so it is a reference
row, never a classical planner), and then FAEL-like is played on that copy to the episode's end. The option whose
episode ends first by distance (completed episodes before cut ones; an alternative must end more than ``margin_m``
shorter than following FAEL-like, 0 by default) is executed; then the next evaluation point. This is one step of
policy iteration over FAEL-like (a rollout algorithm): every option played is executed exactly as it was simulated
(env and FAEL-like are deterministic, and FAEL-like's own state, its loop breaker, is copied into each rollout), and
"follow FAEL-like" is always one of the options, so the planner's episode is never longer than FAEL-like's from the
same start (``tests/test_rollout.py`` checks it).

The price is the rollouts: ``1 + alternatives`` episodes' rest of FAEL-like at each evaluation point, one every
``hold`` decisions at most. ``rollouts`` and ``rollout_decisions`` count them over an episode, ``changed`` the
evaluations that chose other than FAEL-like, and ``best`` holds each evaluation's winning (completed, metres): as
every option runs as simulated, these never grow, and the episode ends with the last one's metres.
"""

from __future__ import annotations

import copy

import numpy as np

from .classical import FAEL, LABELS, Planner


class RolloutFAEL:
    """FAEL-like improved by rollouts on a copy of the true world (module docstring).

    hold: decisions an option lasts at most (at 2 Hz, 10 decisions are 5 s of driving).
    alternatives: FAEL-like's next best candidates tried beside its own choice.
    reach_m: a goal option ends when the robot is this close to its viewpoint.
    match_m: a goal option's viewpoint is found again in the rebuilt graph within this distance; when it is gone the
        option ends.
    margin_m: an alternative is taken only where its episode completes more than this many metres shorter than
        following FAEL-like (and shorter than any alternative before it); 0 takes any shorter one. A margin keeps
        FAEL-like's choice where the options are near-equal, so a teacher's labels leave it only for a clear win.
    fael_kw: FAEL-like's settings (its defaults otherwise).
    """

    name = "fael_rollout"
    label = LABELS[name]
    env_kwargs: dict = {}

    def __init__(self, hold: int = 10, alternatives: int = 2, reach_m: float = 1.0, match_m: float = 1.0,
                 margin_m: float = 0.0, fael_kw: dict | None = None):
        if int(hold) < 1:
            raise ValueError(f"hold must be at least 1 decision, got {hold!r}")
        if int(alternatives) < 0:
            raise ValueError(f"alternatives must be 0 or more, got {alternatives!r}")
        if not float(margin_m) >= 0.0:
            raise ValueError(f"margin_m must be 0 or more metres, got {margin_m!r}")
        self.hold, self.alternatives = int(hold), int(alternatives)
        self.reach_m, self.match_m, self.margin_m = float(reach_m), float(match_m), float(margin_m)
        self.fael_kw = dict(fael_kw or {})
        self.fael = FAEL(**self.fael_kw)
        self._option: tuple | None = None  # (kind, goal_xy or None, decisions left)
        self.rollouts = self.rollout_decisions = self.changed = self.evaluations = 0
        self.best: list[tuple[bool, float]] = []

    def reset(self, env) -> None:
        self.fael = FAEL(**self.fael_kw)
        self.fael.reset(env)
        self._option = None
        self.rollouts = self.rollout_decisions = self.changed = self.evaluations = 0
        self.best = []

    @property
    def loops_broken(self) -> int:
        """How often FAEL-like's loop breaker acted while it drove (``run_episode`` records it)."""
        return self.fael.loops_broken

    # ------------------------------------------------------------------ options

    def options(self, env, obs) -> list[tuple]:
        """The options at an evaluation point: ("fael", None) first, then ("goal", xy) for FAEL-like's next best
        candidates (by its utility, ties by node index), none within ``match_m`` of its own choice or of another, nor
        within ``reach_m`` of the robot (such an option would end before it drove)."""
        out: list[tuple] = [("fael", None)]
        if self.alternatives == 0:
            return out
        g = env.graph
        cand = self.fael.candidates(env, obs)
        if len(cand) == 0:
            return out
        own = copy.deepcopy(self.fael)(env, obs)  # FAEL-like's choice, without touching its state
        util = self.fael.utility(g, cand)
        taken = [np.asarray(g.pos[own], np.float64)]
        here = np.asarray(env.pos, np.float64)
        for c in cand[np.lexsort((cand, -util))]:
            xy = np.asarray(g.pos[c], np.float64)
            if np.hypot(*(xy - here)) <= self.reach_m or min(np.hypot(*(xy - t)) for t in taken) <= self.match_m:
                continue
            out.append(("goal", xy))
            taken.append(xy)
            if len(out) > self.alternatives:
                break
        return out

    def _act(self, option: tuple, fael: Planner, env, obs) -> int | None:
        """The action an option takes now, or None when it has ended (its goal gone or reached)."""
        kind, xy = option
        if kind == "fael":
            return int(fael(env, obs))
        g = env.graph
        if np.hypot(*(np.asarray(env.pos, np.float64) - xy)) <= self.reach_m:
            return None
        cand = fael.candidates(env, obs)
        if len(cand) == 0:
            return None
        d = np.linalg.norm(g.pos[cand] - xy, axis=1)
        k = int(np.argmin(d))
        return int(cand[k]) if d[k] <= self.match_m else None

    def _play(self, option: tuple, env, obs, bound: float = np.inf) -> tuple[bool, float]:
        """One rollout: ``option`` on a copy of ``env``, then FAEL-like to the end. Returns (completed, metres).
        A rollout that has driven ``bound`` metres (an earlier option's completed episode) can no longer win: it
        stops there and returns (False, metres)."""
        teacher, env.teacher = env.teacher, None  # the copy labels nothing (and never copies this planner)
        try:
            sim = copy.deepcopy(env)
        finally:
            env.teacher = teacher
        fael = copy.deepcopy(self.fael)
        obs = copy.deepcopy(obs)
        self.rollouts += 1
        left, done, info = self.hold, False, {"completed": False, "distance_m": float(sim.odometer_m)}
        while not done and left > 0:
            a = self._act(option, fael, sim, obs)
            if a is None:
                break
            obs, _, term, trunc, info = sim.step(a)
            self.rollout_decisions += 1
            left -= 1
            done = term or trunc
        while not done and not (info["distance_m"] >= bound and not info["completed"]):
            obs, _, term, trunc, info = sim.step(int(fael(sim, obs)))
            self.rollout_decisions += 1
            done = term or trunc
        return bool(info["completed"]), float(info["distance_m"])

    def _evaluate(self, env, obs) -> tuple:
        """The option to execute: the one whose rollout completes shortest (ties to the earlier option, "fael"
        first), an alternative's metres counted ``margin_m`` longer. Each rollout is bounded by the best completed one
        before it: a later option must be shorter to win, so one that has driven as far is stopped (it would rank
        behind)."""
        opts = self.options(env, obs)
        self.evaluations += 1
        if len(opts) == 1:
            return opts[0]
        best, best_key, best_m = 0, None, np.inf
        for i, o in enumerate(opts):
            extra = self.margin_m if i else 0.0
            bound = best_key[1] - extra if best_key is not None and best_key[0] is False else np.inf
            done, metres = self._play(o, env, obs, bound)
            key = (not done, metres + extra)
            if best_key is None or key < best_key:
                best, best_key, best_m = i, key, metres
        self.changed += int(best != 0)
        self.best.append((not best_key[0], best_m))
        return opts[best]

    # ------------------------------------------------------------------ the planner

    def __call__(self, env, obs) -> int:
        for _ in range(2):  # an option that ends at once gives way to a fresh evaluation
            if self._option is None:
                kind, xy = self._evaluate(env, obs)
                self._option = (kind, xy, self.hold)
            kind, xy, left = self._option
            a = self._act((kind, xy), self.fael, env, obs)
            if a is not None:
                left -= 1
                self._option = None if left <= 0 else (kind, xy, left)
                return a
            self._option = None
        return int(self.fael(env, obs))  # unreachable in practice: "fael" always acts


class RolloutTeacher(RolloutFAEL):
    """The rollout planner as a DAgger teacher (``HetGraphExploreEnv(teacher="rollout")``, ``ppo_hetgraph.py --teacher
    rollout``): at every ``every``-th decision it evaluates the options from the learner's own state, FAEL-like fresh
    there (the learner drove, not FAEL-like), and labels the first action of the winner; every other decision gets no
    label (-1, which the imitation loss skips). A label costs ``1 + alternatives`` rollouts of FAEL-like to the
    episode's end: about a second on the 40-60 m training maps.

    phase: where the count of decisions starts. "episode" (the default): at each episode's first decision, which is
    labelled. "run": at the teacher's first decision and never again, so that the envs of a vector env, which all
    take one decision per step (a reset's first decision included), label at the same steps and wait for each
    other's rollouts once instead of in turn; an episode's first decision is then labelled only when the count
    falls on it."""

    name = "rollout_teacher"
    PHASES = ("episode", "run")

    def __init__(self, every: int = 8, phase: str = "episode", **kw):
        if int(every) < 1:
            raise ValueError(f"every must be at least 1 decision, got {every!r}")
        if phase not in self.PHASES:
            raise ValueError(f"phase must be one of {', '.join(map(repr, self.PHASES))}, got {phase!r}")
        super().__init__(**kw)
        self.every, self.phase = int(every), phase
        self._n = 0
        self.labels = 0

    def reset(self, env) -> None:
        super().reset(env)
        self.labels = 0
        if self.phase == "episode":
            self._n = 0

    def __call__(self, env, obs) -> int:
        n, self._n = self._n, self._n + 1
        if n % self.every:
            return -1
        self.fael = FAEL(**self.fael_kw)
        self.fael.reset(env)
        option = self._evaluate(env, obs)
        a = self._act(option, self.fael, env, obs)
        self.labels += 1
        return int(self.fael(env, obs)) if a is None else int(a)
