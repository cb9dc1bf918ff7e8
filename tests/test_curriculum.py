"""The curriculum of ppo_hetgraph.py (Algorithm 1) and its learning-rate schedule, against values worked out by hand."""


import numpy as np
import pytest

import explore_env  # noqa: F401  (registers the env)
import ppo_hetgraph as ph
from explore_env.training.run import check_run_args


def args(**kw):
    a = ph.Args(**kw)
    check_run_args(a, 1, len(ph.CURRICULUM))
    return a


# --------------------------------------------------------------------------- the curriculum (Algorithm 1)

def test_curriculum_splits_episodes_0625_0125_0125_0125():
    args = ph.Args(total_episodes=16)
    stages = [ph.curriculum_stage(args, e, 0) for e in range(16)]
    assert stages == [1] * 10 + [2] * 2 + [3] * 2 + [4] * 2
    assert [ph.STAGE_HZ[s - 1] for s in (1, 2, 3, 4)] == [None, 0.125, 0.5, 2.0]
    by_steps = ph.Args(total_timesteps=1000)
    assert [ph.curriculum_stage(by_steps, 0, s) for s in (0, 624, 625, 749, 750, 875, 999, 5000)] == \
        [1, 1, 2, 2, 3, 4, 4, 4]
    assert ph.curriculum_stage(ph.Args(curriculum=False), 0, 0) == 4
    assert ph.curriculum_stage(ph.Args(stage=2), 15, 10**9) == 2


# --------------------------------------------------------------------------- learning-rate schedules

@pytest.mark.parametrize("progress, frac", [(0.0, 1.0), (0.5, 0.5), (0.875, 0.125), (0.999, 0.001)])
def test_run_schedule_anneals_linearly_over_the_whole_run(progress, frac):
    assert ph.lr_fraction(args(), progress) == pytest.approx(frac)


def test_the_paper_schedule_gives_the_2hz_stage_a_sixteenth_of_the_first_rate():
    """The last 12.5 % of the run (2 Hz) gets a mean rate of 1/16 of --learning-rate (issue 26's finding; the
    per-stage schedule that changed it, arm 0, danced at paper size and was removed)."""
    grid = np.linspace(0, 1, 80_001)[:-1]
    run = np.array([ph.lr_fraction(args(), p) for p in grid])
    assert run[grid >= 0.875].mean() == pytest.approx(0.0625, abs=1e-3)
    assert ph.lr_fraction(args(anneal_lr=False), 0.9) == 1.0
