"""The planners of Table I: tours, set cover, complete episodes, valid actions, determinism
and the oracle as a reference below every planner."""

import itertools
import os
import warnings

import gymnasium as gym
import numpy as np
import pytest

import explore_env  # noqa: F401
from explore_env.episode import run_episode
from explore_env.planners.classical import FAEL, TARE, NearestFrontier, make_planner
from explore_env.planners.oracle import oracle_tour
from explore_env.planners.tours import _discounted, greedy_set_cover, route_discounted, tour_2opt, tour_length
from explore_env.training.checkpoint import save_checkpoint

SCENES = ("pillars", "partitions", "maze")
PLANNERS = ("nearest_frontier", "fael", "tare")
SIDE_M = 24.0

pytestmark = pytest.mark.filterwarnings("ignore:.*reward scale")
SEED = 1


def make_env(scene, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return gym.make("explore_env/HetGraphExplore-v0", scene=scene, map_side_m=SIDE_M, **{"decision_hz": 2.0, **kw})


# --------------------------------------------------------------------------- tours

def brute_force_open_tour(D):
    n = len(D)
    return min(tour_length(D, [0, *p]) for p in itertools.permutations(range(1, n)))


def test_tour_visits_every_stop_once_from_the_start_and_is_near_optimal():
    rng = np.random.default_rng(0)
    for _ in range(60):
        n = int(rng.integers(2, 8))
        p = rng.uniform(0, 20, (n, 2))
        D = np.linalg.norm(p[:, None] - p[None], axis=2)
        order = tour_2opt(D)
        assert order[0] == 0 and sorted(order.tolist()) == list(range(n))
        assert tour_length(D, order) <= 1.10 * brute_force_open_tour(D) + 1e-9


def test_tour_along_a_line_is_the_sweep():
    x = np.array([0.0, 5.0, 1.0, 4.0, 2.0, 3.0])
    D = np.abs(x[:, None] - x[None])
    assert tour_length(D, tour_2opt(D)) == pytest.approx(5.0)


def test_discounted_route_is_near_the_brute_force_optimum():
    rng = np.random.default_rng(1)
    for _ in range(40):
        n = int(rng.integers(2, 7))
        p = rng.uniform(0, 20, (n, 2))
        D = np.linalg.norm(p[:, None] - p[None], axis=2)
        gain = rng.uniform(1, 100, n)
        order, value = route_discounted(D, gain, 0.15)
        assert order[0] == 0 and sorted(order.tolist()) == list(range(n))
        assert value == pytest.approx(_discounted(D, gain, 0.15, order))
        best = max(_discounted(D, gain, 0.15, np.array([0, *q])) for q in itertools.permutations(range(1, n)))
        assert value >= 0.97 * best


def test_discounted_route_takes_the_big_near_gain_first():
    # robot at 0; stop 1 near with a big gain, stop 2 far with a small one
    p = np.array([[0.0, 0.0], [2.0, 0.0], [-10.0, 0.0]])
    D = np.linalg.norm(p[:, None] - p[None], axis=2)
    order, _ = route_discounted(D, np.array([0.0, 100.0, 10.0]), 0.15)
    assert order.tolist() == [0, 1, 2]


def test_greedy_set_cover_covers_all_coverable_with_the_obvious_sets():
    # elements 0..5; set 0 = {0,1,2,3}, set 1 = {0,1}, set 2 = {4}, set 3 = {3,4}; element 5 uncoverable
    cover = np.zeros((4, 6), bool)
    cover[0, :4] = cover[1, :2] = cover[2, 4] = cover[3, 3:5] = True
    chosen = greedy_set_cover(cover, np.ones(6))
    assert chosen[0] == 0 and cover[chosen].any(0)[:5].all() and len(chosen) == 2


# --------------------------------------------------------------------------- episodes

@pytest.fixture(scope="module")
def episodes():
    """One episode per planner and scene (small maps), with the chosen actions checked."""
    out = {}
    for scene in SCENES:
        env = make_env(scene)
        for name in PLANNERS:
            planner = make_planner(name)
            out[(name, scene)] = run_checked(env, planner, SEED)
        env.close()
    return out


def run_checked(env, planner, seed):
    obs, info = env.reset(seed=seed)
    u = env.unwrapped
    planner.reset(u)
    picks, done = [], False
    while not done:
        a = planner(u, obs)
        assert obs["action_mask"][a] == 1, f"{planner.name} picked masked action {a}"
        picks.append(a)
        obs, _, term, trunc, info = env.step(a)
        done = term or trunc
    return dict(info=info, picks=picks, trajectory=np.asarray(u.trajectory), truth=u.truth.copy(),
                start=np.asarray(u.trajectory[0]), res_m=u.res_m, range_m=u.sensor_range_m)


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("name", PLANNERS)
def test_every_planner_completes_each_scene_with_valid_actions(episodes, name, scene):
    info = episodes[(name, scene)]["info"]
    assert info["completed"], f"{name} on {scene}: coverage {info['coverage']:.3f} after {info['decisions']} decisions"
    assert info["coverage"] >= 0.95


@pytest.mark.parametrize("name", PLANNERS)
def test_same_seed_same_result(episodes, name):
    env = make_env("partitions")
    again = run_checked(env, make_planner(name), SEED)
    first = episodes[(name, "partitions")]
    assert again["picks"] == first["picks"]
    np.testing.assert_array_equal(again["trajectory"], first["trajectory"])
    assert again["info"]["distance_m"] == first["info"]["distance_m"]


def test_run_episode_reports_the_table_fields():
    env = make_env("maze")
    rec = run_episode(env, NearestFrontier(), SEED)
    for key in ("completed", "coverage", "exploration_time_s", "distance_m", "decisions", "runtime_s",
                "plan_time_s", "graph_time_s", "start_xy", "map"):
        assert key in rec
    assert rec["runtime_s"] == pytest.approx(rec["plan_time_s"] + rec["graph_time_s"])
    assert rec["decisions"] > 0 and rec["distance_m"] > 0
    d = rec["distance_at_coverage"]
    assert len(d) == 19 and rec["completed"] and None not in d  # a completed episode reached every level to 95 %
    assert all(0 <= a <= b for a, b in zip(d, d[1:])) and d[-1] <= rec["distance_m"]  # in order, within the drive
    assert 0 <= rec["goal_switches"] < rec["decisions"]


def test_goal_switches_count_changes_of_mind_not_arrivals():
    class Alternate(NearestFrontier):
        """Flips between the two reachable viewpoints farthest apart at every decision."""

        def __call__(self, u, obs):
            vp = np.flatnonzero(obs["action_mask"])
            pos = u.graph.pos[vp]
            far = np.argmax(np.hypot(*(pos - pos[0]).T))
            self.flip = not getattr(self, "flip", False)
            return int(vp[0] if self.flip or far == 0 else vp[far])

    env = make_env("maze", max_decisions=10)
    flipping = run_episode(env, Alternate(), SEED)
    steady = run_episode(make_env("maze", max_decisions=10, decision_hz=None), NearestFrontier(), SEED)
    assert flipping["goal_switches"] >= 3  # goals metres apart, never reached in 0.5 s
    assert steady["goal_switches"] == 0  # full traversal: every goal is reached before the next is picked


def test_planners_are_deterministic_objects_with_names():
    assert [type(make_planner(n)) for n in PLANNERS] == [NearestFrontier, FAEL, TARE]
    with pytest.raises(ValueError):
        make_planner("policy")
    with pytest.raises(ValueError):
        make_planner("random")


@pytest.mark.parametrize("scene", SCENES)
def test_oracle_tour_is_shorter_than_every_planner(episodes, scene):
    ep = episodes[(PLANNERS[0], scene)]
    o = oracle_tour(ep["truth"], ep["start"], ep["res_m"], ep["range_m"], 0.95)
    assert o.coverage >= 0.95
    assert o.length_m == pytest.approx(np.sum(np.linalg.norm(np.diff(o.path_xy, axis=0), axis=1)), rel=1e-6)
    for name in PLANNERS:
        assert o.length_m < episodes[(name, scene)]["info"]["distance_m"], name


def test_oracle_path_stays_in_free_space():
    env = make_env("maze")
    env.reset(seed=SEED)
    u = env.unwrapped
    o = oracle_tour(u.truth, u.pos, u.res_m, u.sensor_range_m)
    for a, b in zip(o.path_xy[:-1], o.path_xy[1:]):
        for f in np.linspace(0, 1, 50):
            x, y = a + f * (b - a)
            assert not u.truth[int(y / u.res_m), int(x / u.res_m)]


# --------------------------------------------------------------------------- the learned policy

def test_policy_planner_loads_a_checkpoint_and_plays_valid_actions(tmp_path):
    from dataclasses import asdict

    import torch

    import ppo_hetgraph as ppo
    from explore_env.planners.policy import PolicyPlanner

    for encoder, label in (("hybrid", "Proposed"), ("mha", "DRLE-like")):
        args = ppo.Args(encoder=encoder, max_nodes=256)
        torch.manual_seed(0)
        agent = ppo.Agent(args)
        path = tmp_path / f"{encoder}.pt"
        save_checkpoint(str(path), {"format": ppo.CHECKPOINT_FORMAT, "model_state_dict": agent.state_dict(),
                                        "args": asdict(args), "global_step": 0, "iteration": 0})
        planner = PolicyPlanner(str(path))
        assert planner.label == label and planner.trained_max_nodes == 256 and "max_nodes" not in planner.env_kwargs
        env = make_env("maze", max_decisions=8, **planner.env_kwargs)
        rec = run_episode(env, planner, SEED)
        assert rec["decisions"] >= 1


def test_fael_without_its_route_takes_the_utility_argmax():
    """FAEL(route=False) (benchmarks/agreement.py's diagnostic) is the argmax of gain x exp(-lam x path metres)
    over the candidates at every decision, and differs from the routed FAEL-like somewhere in an episode."""
    env = make_env("pillars")
    obs, _ = env.reset(seed=SEED)
    u = env.unwrapped
    no_route, routed = FAEL(route=False), FAEL()
    differs, done, n = 0, False, 0
    while not done and n < 80:
        a, b = no_route(u, obs), routed(u, obs)
        cand = no_route.candidates(u, obs)
        util = u.graph.attr[cand, 1] * np.exp(-no_route.lam * u.graph.dist[cand])
        assert util[list(cand).index(a)] == util.max() and obs["action_mask"][a] == 1
        differs += a != b
        obs, _, term, trunc, _ = env.step(b)
        done, n = term or trunc, n + 1
    assert differs > 0


# --------------------------------------------------------------------------- loop breaking

class _Swing(NearestFrontier):
    """Goal 1 from x = 0, goal 2 from x = 1: with a robot that steps towards its goal this
    swings between the two positions for ever."""

    def choose(self, env, obs, cand):
        return 1 if env.pos[0] < 0.5 else 2


def _stub(pos_x, belief):
    from types import SimpleNamespace as NS
    g = NS(n=3, robot=0, pos=np.array([[pos_x, 0.0], [-5.0, 0.0], [6.0, 0.0]]),
           dist=np.array([0.0, 5.0 + pos_x, 6.0 - pos_x]))
    return NS(graph=g, pos=np.array([pos_x, 0.0]), belief=belief), {"action_mask": np.array([1, 1, 1], np.int8)}


@pytest.mark.parametrize("new_information", [False, True])
def test_a_recurring_state_commits_to_its_goal(new_information):
    """The same position, belief and previous goal seen twice is a loop: the goal chosen there is
    kept (the robot leaves the swing); while scans still change the belief nothing is kept."""
    from explore_env.world.maps import FREE, UNKNOWN
    p = _Swing()
    belief = np.full((4, 4), UNKNOWN, np.int8)
    p.reset(None)
    goals = []
    for k in range(6):
        if new_information:
            belief.flat[k] = FREE  # every scan reveals a cell
        env, obs = _stub(float(k % 2), belief)
        goals.append(p(env, obs))
    if new_information:
        assert goals == [1, 2, 1, 2, 1, 2] and p.loops_broken == 0
    else:  # (x=0, prev None), (1, goal 1), (0, goal 2), (1, goal 1) recurs: goal 2 is kept from then on
        assert goals == [1, 2, 1, 2, 2, 2] and p.loops_broken == 1


@pytest.mark.parametrize("tol", [0.0, 0.01])
def test_a_creeping_loop_is_seen_only_within_a_tolerance(tol):
    """The swing again, but each visit of a position lands 0.1 mm further on (issue 33's creeping cycle): to the bit
    no state recurs and the swing goes on; with a 1 cm tolerance the third decision's state is the first's again."""
    from explore_env.world.maps import UNKNOWN
    p = _Swing(loop_tol_m=tol)
    belief = np.full((4, 4), UNKNOWN, np.int8)
    p.reset(None)
    goals = []
    for k in range(8):
        env, obs = _stub(float(k % 2) + 1e-4 * k, belief)
        goals.append(p(env, obs))
    if tol == 0.0:
        assert goals == [1, 2] * 4 and p.loops_broken == 0
    else:
        assert goals == [1, 2, 1, 2, 2, 2, 2, 2] and p.loops_broken == 1


def test_a_negative_loop_tolerance_is_refused_by_name():
    with pytest.raises(ValueError, match="loop_tol_m must be 0 or more metres, got -1"):
        _Swing(loop_tol_m=-1)


@pytest.mark.parametrize("loop_breaker", [True, False])
def test_the_policy_planner_breaks_loops_as_the_planners_do(loop_breaker):
    """A checkpoint as a planner gets the classical planners' loop breaker when asked (explore.py asks): a network
    that swings between two goals from two positions, with nothing new to see, is held to one goal."""
    from explore_env.planners.policy import PolicyPlanner
    from explore_env.world.maps import UNKNOWN

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    p = PolicyPlanner(os.path.join(root, "checkpoints", "proposed.pt"), loop_breaker=loop_breaker)
    assert not PolicyPlanner(os.path.join(root, "checkpoints", "proposed.pt")).loop_breaker  # Table I's default
    where = {}

    class SwingingNetwork:
        def act(self, obs, greedy=True):
            return 1 if where["x"] < 0.5 else 2

    p.agent = SwingingNetwork()
    belief = np.full((4, 4), UNKNOWN, np.int8)
    p.reset(None)
    goals = []
    for k in range(6):
        where["x"] = float(k % 2)
        env, obs = _stub(where["x"], belief)
        goals.append(p(env, obs))
    assert goals == ([1, 2, 1, 2, 2, 2] if loop_breaker else [1, 2, 1, 2, 1, 2])
    assert p.loops_broken == int(loop_breaker)
