"""One run's story, evaluation by evaluation, from its ``metrics.jsonl``.

``eval.csv`` says how well the policy did; this says why, between two evaluations:
how many of the policy's own training trajectories succeeded, how far the best one
got, what the teacher was asked and whether it abstained, how well the learned
reward ranked held-out frames, and where SAC's entropy, temperature and values
stood.  ``rankrl inspect`` prints it; published results (config, eval and summary
only) give the evaluation columns alone.
"""

from __future__ import annotations

import csv
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Optional

MOVED_PROGRESS = 0.01
"""Final progress above which a warm-up trajectory counts as having moved the task's object."""


@dataclass(frozen=True)
class TimelineRow:
    """One evaluation and what happened in training since the one before it."""

    env_step: int
    success_rate: float
    success_rate_final: float
    mean_return: float
    mean_final_progress: float
    trajectories: Optional[int] = None
    """Training trajectories after warm-up since the previous evaluation."""
    successes: Optional[int] = None
    best_progress: Optional[float] = None
    """The highest final progress among those trajectories."""
    queries: Optional[int] = None
    abstained: Optional[int] = None
    ties: Optional[int] = None
    reward_kendall_tau: Optional[float] = None
    """The learned reward against ground-truth progress on held-out frames, at the latest fit that
    gave one (a fit whose held-out frames all show the same progress gives none)."""
    entropy: Optional[float] = None
    alpha: Optional[float] = None
    q: Optional[float] = None


@dataclass(frozen=True)
class WarmupSummary:
    trajectories: int
    moved: int
    """Trajectories whose final progress exceeds :data:`MOVED_PROGRESS`."""
    best_progress: Optional[float]


def _finite(value: Any) -> Optional[float]:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != value:
        return None
    return float(value)


def _eval_fields(evaluation: dict[str, Any]) -> dict[str, Any]:
    return {
        "env_step": int(evaluation["env_step"]),
        "success_rate": float(evaluation["success_rate"]),
        "success_rate_final": float(evaluation["success_rate_final"]),
        "mean_return": float(evaluation["mean_return"]),
        "mean_final_progress": float(evaluation["mean_final_progress"]),
    }


def timeline(lines: list[dict[str, Any]], learned_reward: bool = True) -> list[TimelineRow]:
    """One :class:`TimelineRow` per evaluation in ``metrics.jsonl``'s lines (see :func:`rankrl.runlog.read_metrics`).

    Args:
        lines: the run's iterations, in order.
        learned_reward: False for the Oracle, whose rows then leave the teacher's counts unknown.
    """
    rows: list[TimelineRow] = []
    trajectories = successes = queries = abstained = ties = 0
    best: Optional[float] = None
    tau: Optional[float] = None
    for line in lines:
        if line.get("phase") != "warmup" and "episode_success" in line:
            trajectories += 1
            successes += line["episode_success"] > 0
            progress = _finite(line.get("episode_final_progress"))
            if progress is not None:
                best = progress if best is None else max(best, progress)
        feedback = line.get("feedback") or {}
        queries += int(feedback.get("queries", 0))
        abstained += int(feedback.get("abstained", 0))
        ties += int(feedback.get("ties", 0))
        fitted = _finite((line.get("reward") or {}).get("reward_kendall_tau"))
        tau = fitted if fitted is not None else tau
        if "eval" not in line:
            continue
        sac = line.get("sac") or {}
        rows.append(
            TimelineRow(
                **_eval_fields(line["eval"]),
                trajectories=trajectories,
                successes=successes,
                best_progress=best,
                queries=queries if learned_reward else None,
                abstained=abstained if learned_reward else None,
                ties=ties if learned_reward else None,
                reward_kendall_tau=tau,
                entropy=_finite(sac.get("entropy")),
                alpha=_finite(sac.get("alpha")),
                q=_finite(sac.get("q")),
            )
        )
        trajectories = successes = queries = abstained = ties = 0
        best = None
    return rows


def eval_only_timeline(eval_rows: list[dict[str, float]]) -> list[TimelineRow]:
    """The timeline of a run that kept only ``eval.csv`` (published results): evaluation columns only."""
    return [TimelineRow(**_eval_fields(row)) for row in eval_rows]


def warmup_summary(lines: list[dict[str, Any]]) -> WarmupSummary:
    """How far the warm-up's trajectories moved the task's object."""
    progress = [
        p for line in lines if line.get("phase") == "warmup" and (p := _finite(line.get("episode_final_progress"))) is not None
    ]
    return WarmupSummary(
        trajectories=len(progress),
        moved=sum(p > MOVED_PROGRESS for p in progress),
        best_progress=max(progress) if progress else None,
    )


def write_timeline_csv(rows: list[TimelineRow], path: Path) -> None:
    """The timeline as CSV, one column per :class:`TimelineRow` field (empty where unknown)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = [f.name for f in fields(TimelineRow)]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=names)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if v is None else v) for k, v in asdict(row).items()})
