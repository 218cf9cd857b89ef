"""Statistics of the report: mean and SEM, paired t-tests with Holm's correction, IQM with
stratified bootstrap confidence intervals, and performance profiles.

* SEM = sample standard deviation (ddof = 1) / sqrt(n).
* Paired t-test: ``scipy.stats.ttest_rel`` (two-sided), seed as the unit; df = n - 1.
* Holm: ``statsmodels.stats.multitest.multipletests(p, method="holm")`` within a family.
* IQM: the 25 % trimmed mean (``int(0.25 n)`` scores cut at each end, as
  ``scipy.stats.trim_mean(x, 0.25)``), over all runs of all tasks.
* Stratified bootstrap (rliable's method): each replicate resamples, with
  replacement, the runs of every task independently (keeping each task's run
  count); 95 % percentile intervals.
* Performance profile: for each threshold tau, the fraction of runs scoring
  above tau, averaged over tasks (tasks weigh equally), with the same bootstrap bands.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.stats import ttest_rel
from statsmodels.stats.multitest import multipletests


def mean_sem(values: Sequence[float] | np.ndarray) -> tuple[float, float]:
    """Mean and standard error of the mean (NaN SEM for a single value)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return float("nan"), float("nan")
    if x.size == 1:
        return float(x[0]), float("nan")
    return float(x.mean()), float(x.std(ddof=1) / np.sqrt(x.size))


@dataclass
class PairedTest:
    t: float
    df: int
    p: float
    n: int
    mean_a: float
    mean_b: float

    @property
    def mean_diff(self) -> float:
        return self.mean_a - self.mean_b


def paired_ttest(a: Sequence[float], b: Sequence[float]) -> PairedTest:
    """Two-sided paired t-test of ``a`` against ``b`` (matched by position: the same seeds)."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape or x.ndim != 1 or x.size < 2:
        raise ValueError(f"paired t-test needs two equal-length samples of at least 2, got {x.shape} and {y.shape}")
    if np.allclose(x, y):
        t, p = float("nan"), float("nan")  # no variation in the differences: the test is undefined
    else:
        result = ttest_rel(x, y, alternative="two-sided")
        t, p = float(result.statistic), float(result.pvalue)
    return PairedTest(t=t, df=int(x.size - 1), p=p, n=int(x.size), mean_a=float(x.mean()), mean_b=float(y.mean()))


def holm(pvalues: Sequence[float]) -> np.ndarray:
    """Holm-adjusted p-values of one family; NaN p-values stay NaN and are not counted in the family."""
    p = np.asarray(pvalues, dtype=float)
    adjusted = np.full(p.shape, np.nan)
    finite = np.isfinite(p)
    if finite.any():
        adjusted[finite] = multipletests(p[finite], method="holm")[1]
    return adjusted


def iqm(scores: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean along ``axis``: drop ``int(0.25 n)`` lowest and highest, average the rest."""
    x = np.sort(np.asarray(scores, dtype=float), axis=axis)
    n = x.shape[axis]
    cut = int(0.25 * n)
    return np.take(x, np.arange(cut, n - cut), axis=axis).mean(axis=axis)


def _mean(scores: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.asarray(scores, dtype=float).mean(axis=axis)


AGGREGATES: dict[str, Callable[[np.ndarray, int], np.ndarray]] = {"iqm": iqm, "mean": _mean}


def stratified_resample(scores_by_task: Sequence[np.ndarray], reps: int, rng: np.random.Generator) -> list[np.ndarray]:
    """``reps`` bootstrap replicates per task: each task's runs resampled with replacement -> [reps, n_task]."""
    out = []
    for scores in scores_by_task:
        x = np.asarray(scores, dtype=float)
        out.append(x[rng.integers(0, x.size, size=(reps, x.size))])
    return out


@dataclass
class Interval:
    point: float
    low: float
    high: float


def aggregate_with_ci(
    scores_by_task: Sequence[np.ndarray],
    statistic: str = "iqm",
    reps: int = 2000,
    seed: int = 0,
    confidence: float = 0.95,
) -> Interval:
    """Aggregate over all runs of all tasks, with a stratified-bootstrap percentile interval."""
    fn = AGGREGATES[statistic]
    pooled = np.concatenate([np.asarray(s, dtype=float) for s in scores_by_task])
    replicates = np.concatenate(stratified_resample(scores_by_task, reps, np.random.default_rng(seed)), axis=1)
    values = fn(replicates, -1)
    alpha = (1 - confidence) / 2
    low, high = np.quantile(values, [alpha, 1 - alpha])
    return Interval(float(fn(pooled, -1)), float(low), float(high))


def profile_curve(scores_by_task: Sequence[np.ndarray], taus: np.ndarray) -> np.ndarray:
    """Fraction of runs scoring above each tau, averaged over tasks -> [len(taus)]."""
    per_task = [(np.asarray(s, dtype=float)[:, None] > taus[None, :]).mean(axis=0) for s in scores_by_task]
    return np.mean(per_task, axis=0)


def performance_profile(
    scores_by_task: Sequence[np.ndarray],
    taus: np.ndarray,
    reps: int = 2000,
    seed: int = 0,
    confidence: float = 0.95,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Profile and its stratified-bootstrap band: (profile, low, high), each [len(taus)]."""
    point = profile_curve(scores_by_task, taus)
    replicates = stratified_resample(scores_by_task, reps, np.random.default_rng(seed))
    # [reps, n, 1] > [1, 1, T] -> fraction per replicate and tau, then the mean over tasks.
    per_task = [(r[:, :, None] > taus[None, None, :]).mean(axis=1) for r in replicates]
    curves = np.mean(per_task, axis=0)
    alpha = (1 - confidence) / 2
    low, high = np.quantile(curves, [alpha, 1 - alpha], axis=0)
    return point, low, high
