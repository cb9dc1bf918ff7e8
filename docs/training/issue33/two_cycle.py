"""Issue 33's two_cycle.png: two episodes that end truncated, each drawn at two decisions of its cycle.

    python docs/training/issue33/two_cycle.py docs/training/issue33/two_cycle.png   # from the repository root

Each policy runs the network alone (no loop breaker) on a fresh validation seed of Pillars at the paper protocol
(0.2 m/cell, 2 Hz); the episode is cut at 2,000 decisions (it is the same as the 3,000-decision one up to there: env
and policy are deterministic) and its last decisions are drawn over the belief: the robot's two positions, the goal
chosen at each and the route to it."""
import sys

import gymnasium as gym
import numpy as np
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import explore_env  # noqa: E402,F401
from explore_env.episode import run_episode  # noqa: E402
from explore_env.planners.policy import PolicyPlanner  # noqa: E402
out = sys.argv[1]
cases = [("checkpoints/proposed.pt", 2323, "proposed.pt"), ("docs/training/issue33/checkpoints/i33_rollout_r2_10k.pt", 2315, "arm I at 10,240")]
fig, axes = plt.subplots(1, 2, figsize=(10, 5))
for ax, (ck, seed, name) in zip(axes, cases):
    p = PolicyPlanner(ck)
    env = gym.make("explore_env/HetGraphExplore-v0", scene="pillars", decision_hz=2.0, coverage_goal=0.95,
                   max_decisions=2000, **p.env_kwargs)
    snap = []
    def on_step(u, obs, a):
        if u.decisions >= 1996:
            snap.append((u.pos.copy(), u.graph.pos[a].copy(), u._route_to(a).copy()))
    run_episode(env, p, seed, on_step=on_step)
    u = env.unwrapped
    res = u.res_m
    c = np.mean([s[0] for s in snap], axis=0)
    half = 14.0
    b = np.asarray(u.belief).astype(float)
    ext = [0, b.shape[1] * res, 0, b.shape[0] * res]
    from matplotlib.colors import ListedColormap
    ax.imshow(b, origin="lower", extent=ext, cmap=ListedColormap(["#c8c8c8", "white", "black"]), vmin=0, vmax=2, interpolation="nearest")
    for (pos, goal, route), col in zip(snap[:2], ("tab:red", "tab:blue")):
        ax.plot(route[:, 0], route[:, 1], "-", color=col, lw=2, label=f"from ({pos[0]:.2f}, {pos[1]:.2f}): goal ({goal[0]:.1f}, {goal[1]:.1f})")
        ax.plot(*goal, "*", color=col, ms=14)
        ax.plot(*pos, "o", color=col, ms=6)
    ax.set_xlim(c[0] - half, c[0] + half); ax.set_ylim(c[1] - half, c[1] + half)
    ax.set_title(f"{name}, Pillars seed {seed}: two decisions of its cycle", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    env.close()
fig.suptitle("Two-cycles: each goal's route leaves the other way, the robot moves 0.4 m and the state repeats exactly (unknown grey, free white)", fontsize=10)
fig.tight_layout(); fig.savefig(out, dpi=110)
print("wrote", out)
