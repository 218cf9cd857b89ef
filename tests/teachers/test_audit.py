"""Label audit: Kendall tau, pairwise and top-1 accuracy against ground-truth progress."""

import numpy as np
import pytest
from scipy.stats import kendalltau

from rankrl.teachers.audit import audit_ranking, kendall_tau, pairwise_accuracy, top1_accuracy, true_ranking
from rankrl.teachers.base import TeacherResult, summarize


def test_perfect_and_reversed_rankings():
    progress = [0.1, 0.7, 0.4, 0.9]
    best = true_ranking(progress)
    assert best == [3, 1, 2, 0]
    a = audit_ranking(best, progress)
    assert (a["kendall_tau"], a["pairwise_accuracy"], a["top1_accuracy"], a["pairs"]) == (1.0, 1.0, 1.0, 6)
    r = audit_ranking(best[::-1], progress)
    assert (r["kendall_tau"], r["pairwise_accuracy"], r["top1_accuracy"]) == (-1.0, 0.0, 0.0)


def test_matches_scipy_kendall_tau_without_ties():
    rng = np.random.default_rng(0)
    for _ in range(50):
        k = int(rng.integers(2, 7))
        progress = rng.random(k)
        ranking = rng.permutation(k).tolist()
        teacher_score = np.empty(k)
        teacher_score[ranking] = -np.arange(k)  # best first -> highest score
        expected = kendalltau(teacher_score, progress).statistic
        assert kendall_tau(ranking, progress) == pytest.approx(expected)
        assert pairwise_accuracy(ranking, progress) == pytest.approx((expected + 1) / 2)


def test_tied_progress_pairs_are_not_scored():
    progress = [0.5, 0.5, 0.1]
    a = audit_ranking([1, 0, 2], progress)
    assert a["pairs"] == 2 and a["kendall_tau"] == 1.0
    assert top1_accuracy([1, 0, 2], progress) == 1.0  # either frame tied for the best counts
    flat = audit_ranking([0, 1], [0.3, 0.3])
    assert flat["pairs"] == 0 and flat["kendall_tau"] is None and flat["pairwise_accuracy"] is None


def test_invalid_ranking_is_rejected():
    with pytest.raises(ValueError, match="permutation"):
        audit_ranking([0, 0, 1], [0.1, 0.2, 0.3])


def test_summarize_averages_only_scored_answers():
    results = [
        TeacherResult("a", ranking=[0, 1], audit=audit_ranking([0, 1], [0.9, 0.1]), requests=1, input_tokens=10),
        TeacherResult("b", ranking=[1, 0], audit=audit_ranking([1, 0], [0.9, 0.1]), requests=1, input_tokens=5),
        TeacherResult("c", ranking=[0, 1], audit=audit_ranking([0, 1], [0.2, 0.2])),
        TeacherResult("d", discarded=True, reason="invalid_permutation", requests=1),
        TeacherResult("e", abstained=True, reason="budget"),
    ]
    s = summarize(results)
    assert s["label_audited"] == 2
    assert s["label_kendall_tau"] == 0.0 and s["label_pairwise_accuracy"] == 0.5 and s["label_top1_accuracy"] == 0.5
    assert (s["queries"], s["answered_queries"], s["discarded_queries"], s["abstained_queries"]) == (5, 3, 1, 1)
    assert s["teacher_requests"] == 3 and s["input_tokens"] == 15
    assert s["reasons"] == {"budget": 1, "invalid_permutation": 1}
