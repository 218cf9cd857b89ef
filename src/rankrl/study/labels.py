"""A series' labels: queries drawn from the train split, answered by a simulated teacher, stored budget by budget.

Common random numbers: the frames of query ``i`` depend only on (seed, task,
frames per query), and the teacher's randomness only on (seed, task, frames
per query, query id).  PL and BT-Kwise at the same K therefore learn from the
very same rankings, and PL at K = 2 sees the pairs BT-Pairwise sees; the
methods differ only in how they learn.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rankrl.feedback.labels import build_queries, store_labels
from rankrl.reward.dataset import PreferenceDataset
from rankrl.study.grid import TeacherSpec
from rankrl.study.pool import StudyPool
from rankrl.teachers.base import Query, TeacherResult
from rankrl.teachers.simulated import SimulatedTeacher, query_rng


def derived_seed(seed: int, *parts: object) -> int:
    """A 31-bit seed that depends only on ``seed`` and ``parts`` (not on the order work is done in)."""
    name = "/".join(str(p) for p in parts)
    return int(query_rng(seed, f"rankrl-study/{name}").integers(2**31 - 1))


def query_frames(train_ids: np.ndarray, k: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """[n, k] frame ids: each query ``k`` distinct train frames drawn uniformly.

    Queries are drawn one after another, so the first ``m`` rows are the same
    for any ``n >= m``.

    Args:
        train_ids: the frames queries may show.
        k: frames per query.
        n: queries.
        rng: the stream of this (seed, task, K).
    """
    return np.stack([rng.choice(train_ids, size=k, replace=False) for _ in range(n)]).astype(np.int64)


@dataclass
class LabelStream:
    """The answered queries of one series and the dataset built from their first ``stored_queries``."""

    method: str
    teacher_name: str
    queries: list[Query]
    results: list[TeacherResult]
    dataset: PreferenceDataset
    inputs: Callable[[Sequence[int]], Any]  # frame ids -> their JPEG bytes or states
    stored_queries: int = 0
    answered: int = 0
    ties: int = 0
    _label_accuracy: list[float] = field(default_factory=list)

    def advance(self, queries: int) -> None:
        """Add the answers of queries ``stored_queries .. queries - 1`` to the dataset."""
        if queries > len(self.queries):
            raise ValueError(f"only {len(self.queries)} queries were asked, not {queries}")
        new_q = self.queries[self.stored_queries : queries]
        new_r = self.results[self.stored_queries : queries]
        stats = store_labels(self.method, new_q, new_r, self.dataset, self.inputs, 0, self.teacher_name)
        self.answered += stats.stored
        self.ties += stats.ties
        self._label_accuracy += [r.audit["pairwise_accuracy"] for r in new_r
                                 if r.audit is not None and r.audit.get("pairwise_accuracy") is not None]
        self.stored_queries = queries

    @property
    def label_accuracy(self) -> float:
        """Mean pairwise agreement of the stored (non-tie) answers with the true order; NaN when there are none."""
        return float(np.mean(self._label_accuracy)) if self._label_accuracy else float("nan")


def label_stream(
    pool: StudyPool, method: str, k: int, teacher: TeacherSpec, seed: int, n_queries: int, input_kind: str
) -> LabelStream:
    """Ask ``n_queries`` queries of ``k`` frames of ``pool``'s train split and return the stream of answers.

    Args:
        pool: the task's frame pool.
        method: ``pl``, ``bt-kwise`` or ``bt-pairwise`` (decides the query kind and how answers are stored).
        k: frames per query (2 for BT-Pairwise).
        teacher: the simulated teacher's noise model.
        seed: the series' seed.
        n_queries: the largest budget of the series.
        input_kind: ``image`` (the dataset keeps JPEG bytes) or ``state``.

    Returns:
        A :class:`LabelStream` with nothing stored yet; call :meth:`LabelStream.advance`.
    """
    frames = query_frames(pool.train_ids, k, n_queries, query_rng(seed, f"rankrl-study/frames/{pool.task}/k{k}"))
    queries = build_queries(method, frames, lambda ids: [pool.jpegs[i] for i in ids], pool.progress[frames],
                            pool.task, iteration=0)
    sim = SimulatedTeacher(teacher.teacher_config(), seed=derived_seed(seed, "teacher", pool.task, f"k{k}"))
    results = sim.answer(queries)

    def inputs(ids: Sequence[int]) -> Any:
        if input_kind == "image":
            return [pool.jpegs[i] for i in ids]
        return pool.states[np.asarray(ids, dtype=np.int64)]

    dataset = PreferenceDataset("jpeg" if input_kind == "image" else "state")
    return LabelStream(method, teacher.name, queries, results, dataset, inputs)
