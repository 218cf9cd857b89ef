"""Statistical sanity: labels carry information.  A rational teacher's PL reward (K = 4) orders held-out
frames better than the reward learned from a beta = 0 teacher, whose rankings are uniformly random, at the
same budget, in every seed.  (A random teacher's reward is an arbitrary function of the state; on a few
held-out episodes its tau scatters widely around 0, hence the one-sided paired t-test at 5 %.)"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import ttest_rel

from rankrl.study.grid import StudyGrid
from rankrl.study.pool import get_pool
from rankrl.study.runner import TaskContext, run_series
from study_tiny import tiny_settings

pytestmark = pytest.mark.slow

SEEDS = 5


def test_rational_teacher_beats_a_random_one_across_seeds(cache_dir):
    settings = tiny_settings(epochs=15, patience=5, eval_sets=200)
    grid = StudyGrid.create(tasks=["drawer-open"], inputs=["state"], methods=["pl"], ks=[4],
                            teachers=["rational", "beta=0"], budgets=[160], seeds=SEEDS)
    pool, _ = get_pool("drawer-open", settings.pool, cache_dir)
    context = TaskContext.build(pool, settings)
    tau = {t.name: np.zeros(SEEDS) for t in grid.teachers}
    for series in grid.series():
        (row,) = run_series(series, grid, settings, context)
        tau[series.teacher][series.seed] = row["kendall_tau"]
    rational, random = tau["rational"], tau["beta=0"]
    assert np.all(rational > random), (rational, random)
    assert rational.mean() > 0.6 and (rational - random).mean() > 0.4
    assert ttest_rel(rational, random, alternative="greater").pvalue < 0.05
