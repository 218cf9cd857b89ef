"""How teacher answers become labels, per feedback method (the paper's Algorithms 2 and 3).

The facts of each method (query kind, frames per query, teacher calls, loss)
are the table in :mod:`rankrl.methods`; this module reads them there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from rankrl.methods import method_spec
from rankrl.teachers.base import Query, TeacherResult


def build_queries(
    method: str,
    uid_groups: np.ndarray,
    jpegs: Callable[[np.ndarray], list[bytes]],
    progress: np.ndarray | None,
    task: str,
    iteration: int,
    cues: np.ndarray | None = None,
) -> list[Query]:
    """One :class:`Query` per row of ``uid_groups`` ([M, n] frame uids).

    ``progress`` and ``cues`` ([M, n] each, optional) are the frames' ground truth
    for the simulated teacher and the audit: task progress, and the prompt's
    tie-break cue (:func:`rankrl.envs.tasks.prompt_cue`).

    Args:
        method: the feedback method (its row gives the query kind).
        uid_groups: [M, n] frame uids, one row per query.
        jpegs: frame uids -> their JPEG bytes at the teacher's resolution.
        progress: [M, n] ground-truth progress of the frames, or None.
        task: the run's task.
        iteration: the feedback iteration (part of each query id).
        cues: [M, n] the prompt's tie-break cue per frame, or None.
    """
    kind = method_spec(method).query_kind
    queries = []
    for q, uids in enumerate(uid_groups):
        queries.append(
            Query(
                query_id=f"it{iteration:05d}-q{q:03d}",
                kind=kind,
                jpegs=jpegs(uids),
                uids=[int(u) for u in uids],
                progress=None if progress is None else [float(p) for p in progress[q]],
                task=task,
                cue=None if cues is None else [float(c) for c in cues[q]],
            )
        )
    return queries


@dataclass
class LabelStats:
    """What one feedback round produced."""

    stored: int = 0
    discarded: int = 0
    abstained: int = 0
    ties: int = 0


def store_labels(
    method: str,
    queries: Sequence[Query],
    results: Sequence[TeacherResult],
    dataset: Any,
    inputs: Callable[[list[int]], Any],
    iteration: int,
    teacher_name: str,
) -> LabelStats:
    """Add every usable answer to ``dataset``; count the rest.

    ``inputs(uids)`` returns what the reward model needs for those frames (JPEG
    bytes or states); the dataset keeps its own copy so that labels stay valid
    after the replay buffer overwrites the frames.

    Args:
        method: the feedback method (listwise methods store rankings, the others pairs).
        queries: the queries asked.
        results: the teacher's answers, one per query.
        dataset: the preference dataset (``add_ranking`` / ``add_pair``).
        inputs: frame uids -> what the reward model reads for them.
        iteration: the feedback iteration the labels belong to.
        teacher_name: recorded with each label.
    """
    stats = LabelStats()
    listwise = method_spec(method).listwise
    for query, result in zip(queries, results):
        if result.discarded:
            stats.discarded += 1
            continue
        if result.abstained or result.ranking is None:
            stats.abstained += 1
            continue
        if listwise:
            dataset.add_ranking(
                query.uids, list(result.ranking), teacher_name, iteration, inputs(query.uids), tiers=result.tiers
            )
            stats.ties += int(result.tiers is not None)
        else:
            a, b = query.uids
            label = 0.5 if result.tie else (1.0 if result.ranking[0] == 0 else 0.0)
            stats.ties += int(result.tie)
            dataset.add_pair(a, b, label, teacher_name, iteration, inputs([a, b]))
        stats.stored += 1
    return stats
