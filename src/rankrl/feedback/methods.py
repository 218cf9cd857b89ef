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


def uses_teacher(method: str) -> bool:
    return method_spec(method).uses_teacher


def group_size(method: str, k: int) -> int:
    """Frames per query: K for the listwise methods, 2 for the pairwise ones (0 for oracle)."""
    return method_spec(method).frames(k)


def calls_per_query(method: str) -> int:
    """Teacher calls one query costs: RL-VLM-F spends an analysis call and a label call."""
    return method_spec(method).calls_per_label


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
