"""Statistics against hand formulas (never against the library call the code itself makes)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from report_hand import holm as hand_holm
from report_hand import sem as hand_sem
from scipy.stats import t as t_dist

from rliable import library as rliable_library

from rankrl.report.stats import (
    aggregate_with_ci,
    holm,
    iqm,
    mean_sem,
    paired_ttest,
    performance_profile,
    profile_curve,
)
from rankrl.report.tables import fmt_interval


def test_mean_sem_matches_formula():
    x = [0.85, 0.85, 0.80, 0.80, 1.00]
    mean, sem = mean_sem(x)
    assert mean == pytest.approx(sum(x) / 5)
    assert sem == pytest.approx(hand_sem(x))
    assert 100 * sem == pytest.approx(3.67, abs=0.01)  # the paper's Drawer Open PL K=4: 86.0 ± 3.7


def test_mean_sem_of_one_value_has_no_sem():
    mean, sem = mean_sem([0.4])
    assert mean == 0.4 and math.isnan(sem)


def test_paired_ttest_matches_formula():
    a = [0.15, 0.45, 0.30, 0.10, 0.30]
    b = [0.00, 0.00, 0.20, 0.00, 0.15]
    d = [x - y for x, y in zip(a, b)]
    n = len(d)
    mean_d = sum(d) / n
    sd_d = math.sqrt(sum((v - mean_d) ** 2 for v in d) / (n - 1))
    t_expected = mean_d / (sd_d / math.sqrt(n))
    p_expected = 2 * t_dist.sf(abs(t_expected), n - 1)
    test = paired_ttest(a, b)
    assert test.t == pytest.approx(t_expected)
    assert test.df == n - 1 == 4
    assert test.p == pytest.approx(p_expected)
    assert test.mean_diff == pytest.approx(mean_d)
    # Swapping the sides flips t and keeps p.
    swapped = paired_ttest(b, a)
    assert swapped.t == pytest.approx(-t_expected) and swapped.p == pytest.approx(p_expected)


def test_paired_ttest_without_variation_is_undefined_and_short_samples_fail():
    shifted = paired_ttest([0.6, 0.8, 1.0], [0.5, 0.7, 0.9])  # every seed differs by the same 0.1
    assert math.isnan(shifted.t) and math.isnan(shifted.p) and shifted.mean_diff == pytest.approx(0.1)
    same = paired_ttest([0.5, 0.7, 0.9], [0.5, 0.7, 0.9])
    assert math.isnan(same.t) and math.isnan(same.p)
    with pytest.raises(ValueError, match="at least 2"):
        paired_ttest([0.5], [0.4])
    with pytest.raises(ValueError):
        paired_ttest([0.5, 0.6], [0.4, 0.3, 0.2])


@pytest.mark.parametrize("p", [
    [0.045, 0.307, 0.845, 0.436, 0.883, 0.607, 0.836, 0.839, 0.830],
    [0.01, 0.04, 0.03, 0.005],
    [0.2, 0.2, 0.2],
    [0.5],
])
def test_holm_matches_step_down_definition(p):
    np.testing.assert_allclose(holm(p), hand_holm(p))


def test_holm_leaves_nan_out_of_the_family():
    adjusted = holm([0.01, float("nan"), 0.04])
    assert math.isnan(adjusted[1])
    np.testing.assert_allclose(adjusted[[0, 2]], hand_holm([0.01, 0.04]))


def test_iqm_is_the_25_percent_trimmed_mean():
    x = np.array([0.9, 0.1, 0.5, 0.3, 1.0, 0.0, 0.7, 0.2])  # n = 8: drop 2 at each end
    middle = sorted(x)[2:6]
    assert iqm(x) == pytest.approx(sum(middle) / 4)
    y = np.array([0.4, 0.0, 1.0, 0.6, 0.2])  # n = 5: drop 1 at each end
    assert iqm(y) == pytest.approx((0.2 + 0.4 + 0.6) / 3)
    both = iqm(np.stack([x[:5], y]), axis=-1)  # row-wise over replicates
    assert both[1] == pytest.approx((0.2 + 0.4 + 0.6) / 3)


def test_stratified_bootstrap_resamples_within_each_task():
    # Task A is all 0, task B all 1, equal sizes: any within-task resample has mean exactly 0.5,
    # while resampling the pooled runs would not.
    scores = [np.zeros(5), np.ones(5)]
    interval = aggregate_with_ci(scores, "mean", reps=500, seed=1)
    assert interval.point == interval.low == interval.high == pytest.approx(0.5)


def test_bootstrap_interval_brackets_the_point_and_is_reproducible():
    rng = np.random.default_rng(3)
    scores = [rng.uniform(size=5), rng.uniform(size=7)]
    first = aggregate_with_ci(scores, "iqm", reps=800, seed=7)
    again = aggregate_with_ci(scores, "iqm", reps=800, seed=7)
    assert (first.low, first.high) == (again.low, again.high)
    pooled = np.concatenate(scores)
    assert pooled.min() <= first.low <= first.point <= first.high <= pooled.max()
    assert first.point == pytest.approx(iqm(pooled))
    assert first.high - first.low > 0


def test_performance_profile_by_hand():
    taus = np.array([0.0, 0.5, 0.9])
    scores = [np.array([0.0, 0.6, 1.0, 0.4]), np.array([1.0, 1.0])]
    # Task 1: above 0 -> 3/4, above 0.5 -> 2/4, above 0.9 -> 1/4; task 2: 1, 1, 1; mean over tasks.
    expected = [(0.75 + 1) / 2, (0.5 + 1) / 2, (0.25 + 1) / 2]
    np.testing.assert_allclose(profile_curve(scores, taus), expected)
    point, low, high = performance_profile(scores, taus, reps=300, seed=0)
    np.testing.assert_allclose(point, expected)
    assert np.all(low <= point + 1e-12) and np.all(point <= high + 1e-12)
    assert np.all((0 <= low) & (high <= 1))


def test_one_run_per_task_has_no_interval():
    # a stratified resample of one run per task is the data itself: no spread to report
    alone = aggregate_with_ci([np.array([1.0]), np.array([0.4])], "mean", reps=200, seed=0)
    assert alone.point == pytest.approx(0.7) and np.isnan(alone.low) and np.isnan(alone.high)
    assert fmt_interval(alone.point, alone.low, alone.high) == "70.0"
    two = aggregate_with_ci([np.array([1.0]), np.array([0.4, 0.6])], "mean", reps=200, seed=0)
    assert two.low < two.high  # one task with two runs is enough to resample


def test_bootstrap_interval_of_a_known_distribution():
    # One task with runs {0, 1}: a replicate's mean is 0, 0.5 or 1 with chances 1/4, 1/2, 1/4.
    # The 95 % interval is therefore [0, 1]; the 40 % interval (30th to 70th percentile) is [0.5, 0.5].
    wide = aggregate_with_ci([np.array([0.0, 1.0])], "mean", reps=2000, seed=0)
    assert (wide.point, wide.low, wide.high) == (0.5, 0.0, 1.0)
    narrow = aggregate_with_ci([np.array([0.0, 1.0])], "mean", reps=2000, seed=0, confidence=0.4)
    assert (narrow.low, narrow.high) == (0.5, 0.5)


def test_seed_fixes_the_interval_and_leaves_numpys_global_generator_alone():
    rng = np.random.default_rng(5)
    scores = [rng.uniform(size=6), rng.uniform(size=6), rng.uniform(size=4)]
    np.random.seed(123)
    expected_next = np.random.random()
    np.random.seed(123)
    first = aggregate_with_ci(scores, "iqm", reps=300, seed=11)
    assert np.random.random() == expected_next  # the caller's global stream is restored
    again = aggregate_with_ci(scores, "iqm", reps=300, seed=11)
    other = aggregate_with_ci(scores, "iqm", reps=300, seed=12)
    assert (first.low, first.high) == (again.low, again.high)
    assert (first.low, first.high) != (other.low, other.high)
    taus = np.linspace(0, 1, 11)
    band = performance_profile(scores, taus, reps=200, seed=3)
    np.testing.assert_array_equal(band[1], performance_profile(scores, taus, reps=200, seed=3)[1])


def test_profile_with_equal_run_counts_is_rliables_pooled_profile():
    rng = np.random.default_rng(8)
    matrix = rng.uniform(size=(5, 3))  # runs x tasks, as rliable takes them
    taus = np.linspace(0, 1, 21)
    rliable_profiles, _ = rliable_library.create_performance_profile({"x": matrix}, taus, reps=50)
    np.testing.assert_allclose(profile_curve(list(matrix.T), taus), rliable_profiles["x"])
