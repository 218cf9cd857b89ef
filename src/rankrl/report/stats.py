"""Statistics of the report: mean and SEM, paired t-tests with Holm's correction, IQM with
stratified bootstrap confidence intervals, and performance profiles.

* SEM = sample standard deviation (ddof = 1) / sqrt(n).
* Paired t-test: ``scipy.stats.ttest_rel`` (two-sided), seed as the unit; df = n - 1.
* Welch's t-test: ``scipy.stats.ttest_ind(equal_var=False)`` (two-sided), two independent
  samples; Welch-Satterthwaite df.  Undefined (NaN, with the reason) when a side has fewer
  than two values or neither side varies.
* Holm: ``statsmodels.stats.multitest.multipletests(p, method="holm")`` within a family.
* Minimal detectable difference of a paired test: the effect size d that
  ``statsmodels.stats.power.TTestPower().solve_power`` finds for n pairs, a two-sided level and a
  power, times the sample SD (ddof = 1) of the paired differences.
* IQM: ``rliable.metrics.aggregate_iqm`` (the 25 % trimmed mean), over all runs of all tasks.
* Stratified bootstrap: ``rliable.library.get_interval_estimates`` with a list of per-task
  score arrays (rliable's ``StratifiedIndependentBootstrap``: each task's runs are resampled
  with replacement, independently, keeping each task's run count); 95 % percentile intervals.
  rliable 1.2 draws its indices from NumPy's global generator and ignores ``random_state``,
  so :func:`seeded_global_rng` seeds that generator for the call and restores it afterwards.
* Performance profile: for each threshold tau, the fraction of runs scoring above tau
  (``rliable.library.score_distributions``), per task and averaged over tasks (tasks weigh
  equally), with bands from the same rliable bootstrap. The bootstrapped curve is computed
  with one vectorised comparison per replicate instead of rliable's per-threshold
  ``np.vectorize`` (same numbers, about 8x faster; see docs/report.md).
"""

from __future__ import annotations

import math
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Callable, Iterator, Sequence

import numpy as np
from rliable import library, metrics
from scipy.stats import ttest_ind, ttest_rel
from statsmodels.stats.multitest import multipletests
from statsmodels.stats.power import TTestPower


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
    sd_diff: float
    """Sample standard deviation (ddof = 1) of the paired differences ``a - b``."""

    @property
    def mean_diff(self) -> float:
        return self.mean_a - self.mean_b


def paired_ttest(a: Sequence[float], b: Sequence[float]) -> PairedTest:
    """Two-sided paired t-test of ``a`` against ``b`` (matched by position: the same seeds)."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape or x.ndim != 1 or x.size < 2:
        raise ValueError(f"paired t-test needs two equal-length samples of at least 2, got {x.shape} and {y.shape}")
    diff = x - y
    if np.allclose(diff, diff[0]):
        t, p = float("nan"), float("nan")  # no variation in the differences: the test is undefined
    else:
        result = ttest_rel(x, y, alternative="two-sided")
        t, p = float(result.statistic), float(result.pvalue)
    return PairedTest(t=t, df=int(x.size - 1), p=p, n=int(x.size), mean_a=float(x.mean()), mean_b=float(y.mean()),
                      sd_diff=float(diff.std(ddof=1)))


def detectable_difference(sd_diff: float, n: int, alpha: float, power: float = 0.8) -> float:
    """The smallest mean paired difference that a two-sided paired t-test of ``n`` pairs at level ``alpha``
    detects with probability ``power``, when the differences have standard deviation ``sd_diff``.

    The standardised effect d solves power(d) = ``power`` for the one-sample t-test of the differences
    (``statsmodels.stats.power.TTestPower``: noncentral t with df = n - 1 and noncentrality d sqrt(n));
    the difference is d times ``sd_diff``.  NaN where it is undefined: fewer than two pairs, or
    differences without spread (then the test itself is undefined).
    """
    if n < 2 or not np.isfinite(sd_diff) or sd_diff <= 0:
        return float("nan")
    d = TTestPower().solve_power(effect_size=None, nobs=n, alpha=alpha, power=power, alternative="two-sided")
    return float(d) * float(sd_diff)


@dataclass
class WelchTest:
    """Welch's two-sided t-test of sample ``a`` against sample ``b``; t, df and p are NaN where it is undefined."""

    t: float
    df: float
    p: float
    n_a: int
    n_b: int
    mean_a: float
    mean_b: float
    undefined: str = ""
    """Why the test is undefined ("" when it is defined)."""

    @property
    def mean_diff(self) -> float:
        return self.mean_a - self.mean_b


def welch_ttest(a: Sequence[float], b: Sequence[float]) -> WelchTest:
    """Welch's t-test (unequal variances), two-sided: ``scipy.stats.ttest_ind(a, b, equal_var=False)``.

    Undefined where the data cannot carry it: a side with fewer than two values has no
    variance, and when neither side varies the standard error is 0 (t would be 0/0 or
    ±inf, and p a 1 or a 0 that no sampling distribution gives).
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.ndim != 1 or y.ndim != 1:
        raise ValueError(f"Welch's t-test needs two one-dimensional samples, got {x.shape} and {y.shape}")
    means = (float(x.mean()) if x.size else float("nan"), float(y.mean()) if y.size else float("nan"))
    undefined = ""
    if min(x.size, y.size) < 2:
        undefined = "fewer than 2 values on a side"
    elif np.ptp(x) == 0 and np.ptp(y) == 0:
        undefined = "no variation on either side"
    if undefined:
        return WelchTest(float("nan"), float("nan"), float("nan"), int(x.size), int(y.size), *means, undefined=undefined)
    with warnings.catch_warnings():
        # a constant side (e.g. five 0.9s) has a variance of 1e-33 in floating point, not 0; harmless here
        warnings.filterwarnings("ignore", "Precision loss occurred", RuntimeWarning)
        result = ttest_ind(x, y, equal_var=False, alternative="two-sided")
    return WelchTest(float(result.statistic), float(result.df), float(result.pvalue), int(x.size), int(y.size), *means)


def holm(pvalues: Sequence[float]) -> np.ndarray:
    """Holm-adjusted p-values of one family; NaN p-values stay NaN and are not counted in the family."""
    p = np.asarray(pvalues, dtype=float)
    adjusted = np.full(p.shape, np.nan)
    finite = np.isfinite(p)
    if finite.any():
        adjusted[finite] = multipletests(p[finite], method="holm")[1]
    return adjusted


def iqm(scores: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean along ``axis`` (``rliable.metrics.aggregate_iqm`` of each slice)."""
    return np.apply_along_axis(metrics.aggregate_iqm, axis, np.asarray(scores, dtype=float))


def _mean(scores: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.asarray(scores, dtype=float).mean(axis=axis)


AGGREGATES: dict[str, Callable[[np.ndarray, int], np.ndarray]] = {"iqm": iqm, "mean": _mean}


@contextmanager
def seeded_global_rng(seed: int) -> Iterator[None]:
    """Seed NumPy's global generator (which rliable's bootstrap draws from) and restore it after."""
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(saved)


def _as_tasks(scores_by_task: Sequence[np.ndarray]) -> list[np.ndarray]:
    tasks = [np.asarray(s, dtype=float).ravel() for s in scores_by_task]
    if not tasks or any(t.size == 0 for t in tasks):
        raise ValueError("the bootstrap needs at least one task and at least one run per task")
    return tasks


def _stratified_bootstrap(scores_by_task: Sequence[np.ndarray], func: Callable[..., np.ndarray], reps: int,
                          seed: int, confidence: float) -> tuple[np.ndarray, np.ndarray]:
    """rliable's stratified bootstrap of ``func(*tasks)``: (point estimate, [2, ...] percentile interval)."""
    with seeded_global_rng(seed), warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # arch's notice that random_state (unused here) is deprecated
        points, intervals = library.get_interval_estimates({"x": _as_tasks(scores_by_task)}, func, method="percentile",
                                                           reps=reps, confidence_interval_size=confidence)
    return np.asarray(points["x"], dtype=float), np.asarray(intervals["x"], dtype=float)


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
    """Aggregate over all runs of all tasks, with a stratified-bootstrap percentile interval.

    Args:
        scores_by_task: One array of run scores per task (tasks may have different run counts).
        statistic: ``"iqm"`` or ``"mean"``.
        reps: Bootstrap replicates.
        seed: Seed of the bootstrap; the same seed gives the same interval.
        confidence: Coverage of the interval.

    Returns:
        The statistic of the pooled runs and its interval.  With one run per task a stratified
        resample is always the data itself, so its zero-width interval would claim a certainty
        the runs do not hold: the bounds are then NaN (shown as the bare value).

    Raises:
        KeyError: For an unknown ``statistic``.
        ValueError: For no tasks or a task without runs.
    """
    fn = AGGREGATES[statistic]

    def pooled(*tasks: np.ndarray) -> np.ndarray:
        return np.atleast_1d(fn(np.concatenate(tasks), -1))

    if all(np.size(task) < 2 for task in scores_by_task):
        return Interval(float(pooled(*_as_tasks(scores_by_task))[0]), math.nan, math.nan)
    point, interval = _stratified_bootstrap(scores_by_task, pooled, reps, seed, confidence)
    return Interval(float(point[0]), float(interval[0, 0]), float(interval[1, 0]))


def profile_curve(scores_by_task: Sequence[np.ndarray], taus: np.ndarray) -> np.ndarray:
    """Fraction of runs scoring above each tau (rliable's score distribution), averaged over tasks."""
    return np.mean([library.score_distributions(t, np.asarray(taus, dtype=float)) for t in _as_tasks(scores_by_task)],
                   axis=0)


def performance_profile(
    scores_by_task: Sequence[np.ndarray],
    taus: np.ndarray,
    reps: int = 2000,
    seed: int = 0,
    confidence: float = 0.95,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Profile and its stratified-bootstrap band: (profile, low, high), each [len(taus)]."""
    thresholds = np.asarray(taus, dtype=float)

    def curve(*tasks: np.ndarray) -> np.ndarray:
        # The same fraction as rliable's score_distributions, one comparison for all thresholds.
        return np.mean([(t[:, None] > thresholds[None, :]).mean(axis=0) for t in tasks], axis=0)

    _, band = _stratified_bootstrap(scores_by_task, curve, reps, seed, confidence)
    return profile_curve(scores_by_task, thresholds), band[0], band[1]
