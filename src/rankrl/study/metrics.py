"""How well a learned reward orders held-out frames: Kendall tau, pairwise accuracy, top-1 of a random K-set.

* **Kendall tau**: :func:`rankrl.reward.trainer.kendall_tau` (over the pairs
  whose progress differs; the loop's held-out check uses the same one).
* **Pairwise accuracy**: :func:`rankrl.teachers.audit.pairwise_accuracy` of the
  order the reward gives the held-out frames.  Without tied rewards it equals
  ``(1 + tau) / 2``; it is reported because it reads as a rate.
* **Top-1 accuracy**: over fixed random sets of ``eval_k`` held-out frames, how
  often the frame with the highest reward is a most advanced one (a frame tied
  for the highest progress counts, as in the label audit).  This is what a
  reward needs to pick the best of K frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rankrl.reward.trainer import kendall_tau
from rankrl.teachers.audit import PROGRESS_TOL, pairwise_accuracy

METRICS = ("kendall_tau", "pairwise_accuracy", "top1_accuracy")
METRIC_NAMES = {"kendall_tau": "Kendall τ", "pairwise_accuracy": "pairwise accuracy", "top1_accuracy": "top-1 accuracy"}
METRIC_RANGES = {"kendall_tau": (-1.0, 1.0), "pairwise_accuracy": (0.0, 1.0), "top1_accuracy": (0.0, 1.0)}


@dataclass
class HeldoutSets:
    """Held-out progress and the random K-sets (rows of indices into it) the top-1 accuracy uses."""

    progress: np.ndarray  # float [N]
    sets: np.ndarray  # int64 [n_sets, eval_k]


def heldout_sets(progress: np.ndarray, eval_k: int, n_sets: int, rng: np.random.Generator) -> HeldoutSets:
    """``n_sets`` random sets of ``eval_k`` distinct held-out frames that do not all share one progress.

    Args:
        progress: progress of the held-out frames.
        eval_k: frames per set.
        n_sets: sets to draw.
        rng: the draw's generator.

    Raises:
        ValueError: fewer than ``eval_k`` held-out frames.
    """
    progress = np.asarray(progress, dtype=np.float64)
    if len(progress) < eval_k:
        raise ValueError(f"{len(progress)} held-out frames cannot fill sets of {eval_k}")
    sets = []
    while len(sets) < n_sets:
        s = rng.choice(len(progress), size=eval_k, replace=False)
        if np.ptp(progress[s]) > PROGRESS_TOL:  # a set of equally advanced frames has no right answer
            sets.append(s)
    return HeldoutSets(progress, np.asarray(sets, dtype=np.int64))


def top1_accuracy(pred: np.ndarray, heldout: HeldoutSets) -> float:
    """Fraction of the sets whose highest-reward frame has the set's highest progress (up to the audit's tolerance)."""
    p = heldout.progress[heldout.sets]
    best = np.argmax(np.asarray(pred)[heldout.sets], axis=1)
    return float(np.mean(p[np.arange(len(p)), best] >= p.max(axis=1) - PROGRESS_TOL))


def score_reward(pred: np.ndarray, heldout: HeldoutSets) -> dict[str, float]:
    """The three metrics of a reward's predictions ``pred`` on the held-out frames."""
    pred = np.asarray(pred, dtype=np.float64)
    order = np.argsort(-pred, kind="stable").tolist()
    accuracy = pairwise_accuracy(order, heldout.progress)
    return {
        "kendall_tau": float(kendall_tau(pred, heldout.progress)),
        "pairwise_accuracy": float("nan") if accuracy is None else float(accuracy),
        "top1_accuracy": top1_accuracy(pred, heldout),
    }
