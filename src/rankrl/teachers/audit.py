"""Label audit: how well a teacher's ranking agrees with the ground-truth progress order.

All metrics look only at pairs of frames whose true progress differs by more
than ``PROGRESS_TOL`` (a pair of equally advanced frames has no right answer;
the tolerance absorbs floating-point noise such as 1e-14 at "no progress"):

* pairwise accuracy: the fraction of those pairs the ranking orders correctly;
* Kendall tau: ``(concordant - discordant) / (concordant + discordant)`` over
  the same pairs, i.e. ``2 * accuracy - 1`` (equal to tau-b when progress has
  no ties);
* top-1 accuracy: 1 when the teacher's best frame has the highest true progress
  (any frame tied for the highest, within the tolerance, counts).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

PROGRESS_TOL = 1e-6


def true_ranking(progress: Sequence[float]) -> list[int]:
    """Positions from most to least progress; ties keep their query order."""
    p = np.asarray(progress, dtype=np.float64)
    return np.argsort(-p, kind="stable").tolist()


def _concordance(ranking: Sequence[int], progress: Sequence[float]) -> tuple[int, int]:
    p = np.asarray(progress, dtype=np.float64)
    k = p.shape[0]
    rank_of = np.empty(k, dtype=np.int64)
    rank_of[np.asarray(ranking, dtype=np.int64)] = np.arange(k)
    # i ranked above j by the teacher, and i truly ahead of j
    teacher_above = rank_of[:, None] < rank_of[None, :]
    diff = p[:, None] - p[None, :]
    truly_ahead = diff > PROGRESS_TOL
    truly_behind = diff < -PROGRESS_TOL
    concordant = int(np.sum(teacher_above & truly_ahead))
    discordant = int(np.sum(teacher_above & truly_behind))
    return concordant, discordant


def kendall_tau(ranking: Sequence[int], progress: Sequence[float]) -> float | None:
    """Kendall tau over pairs with distinct progress; None when every pair is tied."""
    c, d = _concordance(ranking, progress)
    return (c - d) / (c + d) if c + d else None


def pairwise_accuracy(ranking: Sequence[int], progress: Sequence[float]) -> float | None:
    c, d = _concordance(ranking, progress)
    return c / (c + d) if c + d else None


def top1_accuracy(ranking: Sequence[int], progress: Sequence[float]) -> float:
    p = np.asarray(progress, dtype=np.float64)
    return float(p[ranking[0]] >= p.max() - PROGRESS_TOL)


def audit_ranking(ranking: Sequence[int], progress: Sequence[float]) -> dict[str, Any]:
    """All audit metrics of one answer, plus the true order and the number of scored pairs."""
    if sorted(ranking) != list(range(len(progress))):
        raise ValueError(f"ranking {list(ranking)} is not a permutation of 0..{len(progress) - 1}")
    c, d = _concordance(ranking, progress)
    n = c + d
    return {
        "kendall_tau": (c - d) / n if n else None,
        "pairwise_accuracy": c / n if n else None,
        "top1_accuracy": top1_accuracy(ranking, progress),
        "pairs": n,
        "true_ranking": true_ranking(progress),
    }
