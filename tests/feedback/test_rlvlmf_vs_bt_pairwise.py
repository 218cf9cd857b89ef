"""RL-VLM-F against BT-Pairwise under the simulated teacher: where their labels are the same, and where not.

With a VLM the two methods differ in what they ask (RL-VLM-F's analysis call, then its label call).
The simulated teacher has nothing to analyse, so the only differences left are those the code
makes, and these tests pin them down:

* an answer depends only on the teacher seed and the query id (``query_rng(seed, query_id)``), and
  the ids (``it<iteration>-q<index>``) and query draws are the same for both methods;
* where the teacher finds the two frames equal (``equal_threshold``, or ``ties = weak`` with equal
  progress), BT-Pairwise stores a tie (label 0.5) and RL-VLM-F abstains (its -1), so the query is
  dropped; every other answer is the same, mistakes and Plackett-Luce draws included;
* RL-VLM-F's query costs 2 requests, so a spend cap holds half as many of its queries.

After the first dropped tie the runs part: a different dataset fits a different reward, the policy
collects other frames, and later queries differ.  Until then, and throughout a run whose teacher
never ties (the stochastic teacher of issue 45, ``teacher.beta = 5``), the two runs are the same run.
docs/teachers.md states the finding.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Optional

import numpy as np
import pytest

from loop_configs import STATE_RUN, record_answers, tiny_config
from rankrl.config import TeacherConfig
from rankrl.loop import Trainer
from rankrl.teachers import Query, SimulatedTeacher
from rankrl.teachers.base import TeacherResult

JPEG = b"\xff\xd8fake"
# (settings, whether ties occur): ties occur only where the teacher can find two frames equal.
TEACHER_SETTINGS = {
    "rational, ties=weak": ({}, True),
    "beta=5": ({"beta": 5.0}, False),
    "beta=5, mistake_prob=0.3": ({"beta": 5.0, "mistake_prob": 0.3}, False),
    "rational, ties=weak, mistake_prob=0.3": ({"mistake_prob": 0.3}, True),
    "beta=5, equal_threshold=0.05": ({"beta": 5.0, "equal_threshold": 0.05}, True),
    "rational, ties=random": ({"ties": "random"}, False),
    "rational, ties=abstain": ({"ties": "abstain"}, False),
    "skip_threshold=0.5": ({"skip_threshold": 0.5}, False),
}


def _progress_pairs(n: int, seed: int = 0) -> list[list[float]]:
    """Pairs of progress values with the cases that matter: both at 0 (Drawer Open before the handle
    moves), one at 0, two close values, two far apart."""
    rng = np.random.default_rng(seed)
    cases = [lambda: [0.0, 0.0], lambda: [0.0, rng.random()], lambda: [x := rng.random(), x + 0.01],
             lambda: rng.random(2).tolist()]
    return [[float(p) for p in cases[i % len(cases)]()] for i in range(n)]


def _ask(kind: str, progress: list[list[float]], config: TeacherConfig, seed: int = 3) -> list[TeacherResult]:
    teacher = SimulatedTeacher(config, seed)
    queries = [Query(f"it{i // 4:05d}-q{i % 4:03d}", kind, [JPEG, JPEG], [2 * i, 2 * i + 1], p, "drawer-open")
               for i, p in enumerate(progress)]
    return teacher.answer(queries)


@pytest.mark.parametrize("name", list(TEACHER_SETTINGS))
def test_the_simulated_teacher_answers_rlvlmf_as_a_pair_but_drops_its_ties(name):
    settings, ties = TEACHER_SETTINGS[name]
    progress = _progress_pairs(400)
    pairs = _ask("pair", progress, TeacherConfig(**settings))
    rlvlmf = _ask("rlvlmf", progress, TeacherConfig(**settings))
    tied = 0
    for pair, vlmf in zip(pairs, rlvlmf):
        assert (pair.requests, vlmf.requests) == (1, 2)
        if pair.tie:
            # the teacher found the frames equal: a 0.5 label for BT-Pairwise, RL-VLM-F's -1 abstains
            tied += 1
            assert pair.answered and pair.reason == "equal"
            assert vlmf.abstained and vlmf.ranking is None
            assert vlmf.reason == ("equal" if "equal_threshold" in settings else "all-equal")
        else:
            assert (vlmf.ranking, vlmf.tie, vlmf.abstained, vlmf.reason, vlmf.raw, vlmf.audit) == \
                   (pair.ranking, pair.tie, pair.abstained, pair.reason, pair.raw, pair.audit)
    assert (tied > 0) == ties
    answered = [r for r in pairs if r.answered and not r.tie]
    assert len(answered) > 100  # the equal answers above are most of what was compared
    if "mistake_prob" in settings:
        assert sum(r.raw == "mistake" for r in answered) > 20
    if settings.get("beta") is not None:  # the stochastic teacher errs, and both methods get the same errors
        assert any(r.audit is not None and r.audit["pairwise_accuracy"] == 0.0 for r in answered)


def test_a_spend_cap_holds_half_as_many_rlvlmf_queries():
    progress = _progress_pairs(40)
    capped = TeacherConfig(beta=5.0, max_requests=30)
    pairs, rlvlmf = _ask("pair", progress, capped), _ask("rlvlmf", progress, capped)
    assert [r.reason == "budget" for r in pairs] == [i >= 30 for i in range(40)]
    assert [r.reason == "budget" for r in rlvlmf] == [i >= 15 for i in range(40)]
    assert [r.ranking for r in rlvlmf[:15]] == [r.ranking for r in pairs[:15]]


# --------------------------------------------------------------------------- whole runs


@dataclass
class Run:
    asked: list[tuple[Query, TeacherResult]]
    """Every query the teacher was asked, with its answer."""
    summary: dict[str, Any]
    labels: list[tuple[int, int, int, float]]
    """(iteration, uid a, uid b, label) of every stored pair."""
    eval_rows: list[dict[str, str]]


def _train(method: str, teacher: dict[str, Any], run_dir: Path) -> Run:
    """tests/loop_configs.py's short Reach run with a state reward: four feedback iterations of M = 3 pairs."""
    cfg = tiny_config(**{"loop.method": method, **STATE_RUN, **{f"teacher.{k}": v for k, v in teacher.items()}})
    trainer = Trainer(cfg, run_dir)
    asked = record_answers(trainer)
    summary = trainer.run(progress_bar=False)
    table = trainer.dataset.pair_table()
    labels = [(int(i), int(a), int(b), float(v)) for i, (a, b), v in zip(table.iteration, table.uids, table.label)]
    with (run_dir / "eval.csv").open() as f:
        eval_rows = list(csv.DictReader(f))
    return Run(asked, summary, labels, eval_rows)


def _iteration(query_id: str) -> int:
    return int(query_id[2:7])


def _without_cost(result: TeacherResult) -> TeacherResult:
    return replace(result, requests=0, latency_s=0.0)


def _first_tie(run: Run) -> Optional[int]:
    """The iteration of the first query the teacher answered with a tie (None: no tie)."""
    return next((_iteration(q.query_id) for q, r in run.asked if r.tie), None)


RUN_NUMBERS = ("final_success_rate", "final_success_rate_final", "final_mean_return", "final_mean_progress", "labels",
               "label_kendall_tau", "label_pairwise_accuracy", "label_top1_accuracy", "reward_kendall_tau",
               "training_successes")


@pytest.mark.parametrize("name", ["rational, ties=weak", "beta=5", "beta=5, mistake_prob=0.3",
                                  "beta=5, equal_threshold=0.05"])
def test_rlvlmf_and_bt_pairwise_runs_are_one_run_until_the_first_tie(tmp_path, name):
    settings, ties = TEACHER_SETTINGS[name]
    pairwise = _train("bt-pairwise", settings, tmp_path / "bt-pairwise")
    rlvlmf = _train("rl-vlm-f", settings, tmp_path / "rl-vlm-f")
    assert len(pairwise.asked) == len(rlvlmf.asked) == 4 * 3
    assert [q.query_id for q, _ in pairwise.asked] == [q.query_id for q, _ in rlvlmf.asked]
    assert all((p.requests, r.requests) == (1, 2) for (_, p), (_, r) in zip(pairwise.asked, rlvlmf.asked))
    assert rlvlmf.summary["teacher_requests"] == 2 * pairwise.summary["teacher_requests"] == 2 * 4 * 3

    first_tie = _first_tie(pairwise)
    assert (first_tie is not None) == ties
    if first_tie is None:  # the same queries, answers, labels, reward and policy: the same run
        for (pq, p), (rq, r) in zip(pairwise.asked, rlvlmf.asked):
            assert (pq.uids, pq.progress, _without_cost(p)) == (rq.uids, rq.progress, _without_cost(r))
        assert pairwise.labels == rlvlmf.labels and len(pairwise.labels) == 4 * 3
        assert pairwise.eval_rows == rlvlmf.eval_rows
        assert {k: pairwise.summary[k] for k in RUN_NUMBERS} == {k: rlvlmf.summary[k] for k in RUN_NUMBERS}
        assert pairwise.summary["abstained_queries"] == rlvlmf.summary["abstained_queries"] == 0
        return
    # Up to and including the first tie's iteration the queries are the same (they are drawn before
    # the iteration's answers are stored); there every tie is RL-VLM-F's abstention, all else equal.
    for (pq, p), (rq, r) in zip(pairwise.asked, rlvlmf.asked):
        if _iteration(pq.query_id) > first_tie:
            break
        assert (pq.uids, pq.progress) == (rq.uids, rq.progress)
        if p.tie:
            assert r.abstained and r.reason in ("equal", "all-equal")
        else:
            assert _without_cost(p) == _without_cost(r)
    upto = [label for label in pairwise.labels if label[0] <= first_tie]
    assert [label for label in upto if label[3] != 0.5] == [label for label in rlvlmf.labels if label[0] <= first_tie]
    assert any(label[3] == 0.5 for label in upto)
