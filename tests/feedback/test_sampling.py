"""Query sampling: distinctness, uniformity, stage spread, active selection."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from rankrl.errors import ConfigError
from rankrl.feedback.sampling import (
    ensemble_disagreement,
    pl_entropy,
    sample_queries,
    state_diverse_groups,
    uniform_groups,
)


def test_uniform_groups_are_distinct_and_valid():
    rng = np.random.default_rng(0)
    valid = np.arange(100, 350)
    groups = uniform_groups(valid, m=64, k=5, rng=rng)
    assert groups.shape == (64, 5)
    assert all(len(set(row)) == 5 for row in groups)
    assert np.isin(groups, valid).all()


def test_uniform_groups_are_uniform_over_the_buffer():
    rng = np.random.default_rng(1)
    valid = np.arange(20)
    groups = uniform_groups(valid, m=20_000, k=4, rng=rng)
    counts = np.bincount(groups.ravel(), minlength=20)
    expected = 20_000 * 4 / 20
    # chi-square goodness of fit, 19 dof: the 99.9% quantile is ~43.8
    chi2 = ((counts - expected) ** 2 / expected).sum()
    assert chi2 < 43.8


def test_uniform_groups_need_k_frames():
    with pytest.raises(ValueError, match="fewer than K=4"):
        uniform_groups(np.arange(3), 1, 4, np.random.default_rng(0))


def test_state_diverse_groups_span_the_stage_score():
    rng = np.random.default_rng(2)
    pool = np.arange(1000)
    score = pool.astype(float)  # stage = slot index
    groups = state_diverse_groups(pool, m=50, k=4, rng=rng, stage_score=score)
    # one frame from each quartile of the score in every group
    quartile = np.sort(groups // 250, axis=1)
    assert (quartile == np.arange(4)).all()


def test_state_diverse_without_a_model_uses_states():
    rng = np.random.default_rng(3)
    pool = np.arange(600)
    t = np.linspace(0, 1, 600)
    states = np.stack([t, 2 * t, np.zeros_like(t)], axis=1) + 0.001 * rng.normal(size=(600, 3))
    groups = state_diverse_groups(pool, m=30, k=3, rng=rng, states=states)
    tercile = np.sort(groups // 200, axis=1)
    assert (tercile == np.arange(3)).all()


def test_pl_entropy_matches_enumeration_and_bounds():
    scores = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, -5.0], [1.0, 0.5, -0.2]])
    h = pl_entropy(scores)
    assert h[0] == pytest.approx(math.log(6))  # uniform over 3! orderings
    assert h[1] < 0.1  # nearly deterministic
    # direct enumeration for the third row
    s = scores[2]
    total = 0.0
    for perm in itertools.permutations(range(3)):
        p = 1.0
        rest = list(perm)
        for i in perm:
            p *= math.exp(s[i]) / sum(math.exp(s[j]) for j in rest)
            rest.remove(i)
        total -= p * math.log(p)
    assert h[2] == pytest.approx(total)


def test_disagreement_is_zero_when_members_agree():
    same = np.repeat(np.array([[[1.0, 0.0, -1.0]]]), 3, axis=0)  # [E=3, G=1, K=3]
    assert ensemble_disagreement(same)[0] == pytest.approx(0.0)
    differ = same.copy()
    differ[1, 0] = [-1.0, 0.0, 1.0]
    assert ensemble_disagreement(differ)[0] > 0.1


def test_active_sampling_prefers_uncertain_groups():
    rng = np.random.default_rng(4)
    valid = np.arange(400)

    def member_scores(slots):
        slots = np.asarray(slots)
        base = np.where(slots < 200, slots / 10.0, 0.0)  # slots >= 200 all score the same
        noise = np.stack([np.where(slots < 200, 0.0, (-1) ** e * np.sin(slots + e)) for e in range(3)])
        return base[None] + noise

    for criterion in ("entropy", "disagreement"):
        groups = sample_queries(criterion, valid, 4, 3, rng, pool=300, member_scores=member_scores)
        assert groups.shape == (4, 3)
        # uncertainty needs at least two ambiguous frames (>= 200) in a group; uniform groups of
        # 3 from this pool have that only half of the time
        assert ((groups >= 200).sum(axis=1) >= 2).all(), criterion


def test_active_sampling_falls_back_to_uniform_before_a_model():
    rng = np.random.default_rng(5)
    groups = sample_queries("entropy", np.arange(50), 3, 4, rng)
    assert groups.shape == (3, 4)


def test_unknown_sampling_is_rejected():
    with pytest.raises(ConfigError, match="loop.sampling"):
        sample_queries("greedy", np.arange(50), 3, 4, np.random.default_rng(0))
