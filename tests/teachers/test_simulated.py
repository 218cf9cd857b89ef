"""Simulated teacher: rational order, noise-model statistics with fixed seeds, determinism, budget."""

import itertools
import math

import numpy as np
import pytest
from scipy.stats import chisquare

from rankrl.config import TeacherConfig
from rankrl.errors import ConfigError
from rankrl.teachers import Query, SimulatedTeacher, make_teacher
from rankrl.teachers.audit import true_ranking

JPEG = b"\xff\xd8fake"


def q(i, progress, kind="rank"):
    return Query(f"q{i}", kind, [JPEG] * len(progress), list(range(len(progress))), list(progress), "drawer-open")


def many(n, k, seed=0, kind="rank"):
    rng = np.random.default_rng(seed)
    return [q(i, rng.random(k).round(6).tolist(), kind) for i in range(n)]


def test_rational_teacher_returns_the_true_order():
    teacher = make_teacher(TeacherConfig(kind="sim"), "drawer-open", seed=0, run_dir=None)
    queries = many(50, 5)
    for query, result in zip(queries, teacher.answer(queries)):
        assert result.ranking == true_ranking(query.progress)
        assert result.audit["kendall_tau"] == 1.0
        assert not (result.abstained or result.discarded) and result.requests == 1
    c = teacher.counters()
    assert c["label_kendall_tau"] == 1.0 and c["teacher_requests"] == 50 and c["estimated_cost"] == 0.0


def test_exact_ties_are_broken_at_random_not_by_position():
    teacher = SimulatedTeacher(TeacherConfig(ties="random"), seed=0)
    results = teacher.answer([q(i, [0.0, 0.0, 0.5]) for i in range(400)])
    firsts = np.array([r.ranking[1] for r in results])  # the two tied frames come second and third
    assert all(r.ranking[0] == 2 and r.tiers is None for r in results)
    assert 0.4 < np.mean(firsts == 0) < 0.6


def test_weak_ties_put_equal_frames_in_one_tier():
    teacher = SimulatedTeacher(TeacherConfig(), seed=0)  # ties="weak" is the default
    (r,) = teacher.answer([q(0, [0.0, 0.7, 0.0, 0.3, 0.7])])
    assert r.tiers == [0, 0, 1, 2, 2]
    assert sorted(r.ranking[:2]) == [1, 4] and r.ranking[2] == 3 and sorted(r.ranking[3:]) == [0, 2]
    assert r.audit["kendall_tau"] == 1.0  # pairs of equal progress are not scored
    strict = teacher.answer([q(1, [0.1, 0.2, 0.3])])[0]
    assert strict.tiers is None and strict.ranking == [2, 1, 0]


def test_weak_ties_of_identical_frames_abstain_for_lists_and_tie_pairs():
    teacher = SimulatedTeacher(TeacherConfig(), seed=0)
    lst, pair, rlvlmf = teacher.answer([q(0, [0.2] * 4), q(1, [0.0, 0.0], "pair"), q(2, [0.0, 0.0], "rlvlmf")])
    assert lst.abstained and lst.reason == "all-equal"
    assert pair.tie and pair.answered and pair.reason == "equal"
    assert rlvlmf.abstained  # RL-VLM-F's -1: "no meaningful difference" is dropped


def test_abstain_ties_mode_abstains_on_any_tie():
    teacher = SimulatedTeacher(TeacherConfig(ties="abstain"), seed=0)
    tied, clean = teacher.answer([q(0, [0.0, 0.0, 0.5]), q(1, [0.0, 0.1, 0.5])])
    assert tied.abstained and tied.reason == "tie" and clean.answered


def test_prompt_cue_orders_frames_of_equal_progress():
    def cued(i, progress, cue):
        return Query(f"c{i}", "rank", [JPEG] * len(progress), list(range(len(progress))), progress, "button-press", cue)

    teacher = SimulatedTeacher(TeacherConfig(), seed=0)
    (r,) = teacher.answer([cued(0, [0.0, 0.0, 0.0, 0.5], [-0.3, -0.1, -0.2, -0.9])])
    assert r.ranking == [3, 1, 2, 0] and r.tiers is None  # progress first, then the cue
    off = SimulatedTeacher(TeacherConfig(prompt_cues=False), seed=0)
    (r,) = off.answer([cued(1, [0.0, 0.0, 0.0, 0.5], [-0.3, -0.1, -0.2, -0.9])])
    assert r.ranking[0] == 3 and r.tiers == [0, 1, 1, 1]


def test_a_mistake_on_a_weak_order_swaps_neighbouring_tiers():
    teacher = SimulatedTeacher(TeacherConfig(mistake_prob=1.0), seed=0)
    for r in teacher.answer([q(i, [0.0, 0.0, 0.5]) for i in range(20)]):
        assert r.raw == "mistake" and r.tiers == [0, 0, 1] and r.ranking[2] == 2  # {0, 1} now above 2


def test_mistake_rate_matches_epsilon():
    eps = 0.2
    teacher = SimulatedTeacher(TeacherConfig(mistake_prob=eps), seed=1)
    queries = many(4000, 4, seed=1)
    wrong = [r.ranking != true_ranking(x.progress) for x, r in zip(queries, teacher.answer(queries))]
    assert abs(np.mean(wrong) - eps) < 4 * math.sqrt(eps * (1 - eps) / len(queries))


def test_mistake_swaps_one_neighbouring_pair():
    teacher = SimulatedTeacher(TeacherConfig(mistake_prob=1.0), seed=2)
    for x, r in zip(many(200, 5, seed=2), teacher.answer(many(200, 5, seed=2))):
        truth = true_ranking(x.progress)
        diff = [i for i in range(5) if truth[i] != r.ranking[i]]
        assert len(diff) == 2 and diff[1] == diff[0] + 1
        assert r.audit["kendall_tau"] == pytest.approx(1 - 2 * 1 / 10)
    reverse = SimulatedTeacher(TeacherConfig(mistake_prob=1.0), seed=2, corruption="reverse")
    x = many(1, 4)[0]
    assert reverse.answer([x])[0].ranking == true_ranking(x.progress)[::-1]


def test_pair_mistakes_flip_the_label():
    teacher = SimulatedTeacher(TeacherConfig(mistake_prob=0.3), seed=3)
    queries = [q(i, [0.8, 0.2], "pair") for i in range(3000)]
    flipped = np.mean([r.ranking == [1, 0] for r in teacher.answer(queries)])
    assert abs(flipped - 0.3) < 4 * math.sqrt(0.3 * 0.7 / 3000)


def _pl_probability(order, scores):
    p, remaining = 1.0, list(range(len(scores)))
    for item in order:
        z = sum(math.exp(scores[j]) for j in remaining)
        p *= math.exp(scores[item]) / z
        remaining.remove(item)
    return p


def test_stochastic_teacher_follows_plackett_luce():
    beta, progress, n = 3.0, [0.9, 0.5, 0.1], 6000
    teacher = SimulatedTeacher(TeacherConfig(beta=beta), seed=4)
    results = teacher.answer([q(i, progress) for i in range(n)])
    perms = list(itertools.permutations(range(3)))
    observed = np.array([sum(tuple(r.ranking) == p for r in results) for p in perms])
    expected = np.array([_pl_probability(p, [beta * x for x in progress]) for p in perms]) * n
    assert chisquare(observed, expected).pvalue > 1e-3
    # a larger beta is closer to the rational teacher
    sharp = SimulatedTeacher(TeacherConfig(beta=30.0), seed=4).answer([q(i, progress) for i in range(500)])
    assert np.mean([r.ranking == [0, 1, 2] for r in sharp]) > observed[0] / n + 0.3


def test_beta_zero_is_uniform():
    teacher = SimulatedTeacher(TeacherConfig(beta=0.0), seed=5)
    results = teacher.answer([q(i, [0.9, 0.5, 0.1]) for i in range(3000)])
    counts = np.array([sum(tuple(r.ranking) == p for r in results) for p in itertools.permutations(range(3))])
    assert chisquare(counts).pvalue > 1e-3


def test_skip_threshold_abstains_when_no_frame_shows_progress():
    teacher = SimulatedTeacher(TeacherConfig(skip_threshold=0.1), seed=0)
    r_skip, r_ok = teacher.answer([q(0, [0.05, 0.1, 0.0]), q(1, [0.05, 0.3, 0.0])])
    assert r_skip.abstained and r_skip.reason == "skip" and r_skip.ranking is None
    assert r_ok.ranking == [1, 0, 2]
    assert teacher.counters()["abstained_queries"] == 1


def test_equal_threshold_ties_pairs_and_abstains_lists():
    teacher = SimulatedTeacher(TeacherConfig(equal_threshold=0.05, mistake_prob=1.0), seed=0)
    pair, far_pair, lst, rlvlmf = teacher.answer(
        [q(0, [0.50, 0.52], "pair"), q(1, [0.5, 0.9], "pair"), q(2, [0.1, 0.5, 0.52]), q(3, [0.5, 0.52], "rlvlmf")]
    )
    assert pair.tie and pair.ranking == [0, 1] and not pair.abstained and pair.audit is None
    assert far_pair.ranking == [0, 1] and not far_pair.tie  # mistake_prob=1 flips the clear pair
    assert lst.abstained and lst.reason == "equal"
    assert rlvlmf.abstained and rlvlmf.reason == "equal" and rlvlmf.requests == 2
    assert teacher.counters()["tie_queries"] == 1


def test_answers_depend_only_on_seed_and_query():
    cfg = TeacherConfig(beta=5.0, mistake_prob=0.3)
    queries = many(40, 4, seed=6)
    a = [r.ranking for r in SimulatedTeacher(cfg, seed=7).answer(queries)]
    b = [r.ranking for r in SimulatedTeacher(cfg, seed=7).answer(queries[::-1])][::-1]
    c = [r.ranking for r in SimulatedTeacher(cfg, seed=8).answer(queries)]
    assert a == b and a != c


def test_request_cap_stops_answering_and_survives_resume():
    cfg = TeacherConfig(max_requests=3)
    teacher = SimulatedTeacher(cfg, seed=0)
    r = teacher.answer([q(0, [0.1, 0.9], "rlvlmf"), q(1, [0.1, 0.9], "rlvlmf"), q(2, [0.1, 0.9], "pair")])
    assert [x.reason for x in r] == [None, "budget", "budget"]
    assert teacher.budget_exhausted and teacher.counters()["teacher_requests"] == 2
    resumed = SimulatedTeacher(cfg, seed=0)
    resumed.load_state_dict(teacher.state_dict())
    assert resumed.budget_exhausted and resumed.counters()["abstained_queries"] == 2
    assert resumed.answer([q(3, [0.2, 0.4])])[0].reason == "budget"


def test_bad_configuration_is_rejected():
    with pytest.raises(ConfigError, match="corruption"):
        SimulatedTeacher(TeacherConfig(), seed=0, corruption="shuffle")
    with pytest.raises(ValueError, match="progress"):
        SimulatedTeacher(TeacherConfig(), seed=0).answer([Query("x", "rank", [JPEG, JPEG], [0, 1], None, "t")])
