"""How one run is performed: in-process (Ray workers) or as a ``rankrl train`` subprocess (local backend).

Both paths decide *fresh or resume* at the moment the attempt starts, from the
run directory itself, so a retry after a crash continues from the run's own
checkpoint.  The function that trains is injectable (tests pass fakes).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Literal, Optional

from rankrl.config import TrainConfig
from rankrl.rundir import CONFIG_FILE, has_checkpoint, read_summary, run_state

Runner = Callable[[TrainConfig, Path, bool], dict]
"""``runner(cfg, run_dir, resume) -> summary``: the signature of :func:`rankrl.loop.train`."""
CommandFactory = Callable[[Path, bool], list[str]]
"""``command(run_dir, resume) -> argv`` for one attempt of a run as a subprocess."""

LOG_FILE = "sweep.log"


class RunFailed(RuntimeError):
    """A run ended without a finished ``summary.json``."""


@dataclass
class RunOutcome:
    """What happened to one run of a sweep."""

    run_id: str
    status: Literal["finished", "skipped", "running", "failed"]
    """``skipped``: already finished; ``running``: another process is training it, so this sweep left it alone."""
    attempts: int = 0
    seconds: float = 0.0
    error: Optional[str] = None
    resumed: bool = False
    """Whether any attempt continued from a checkpoint."""


def default_runner(cfg: TrainConfig, run_dir: Path, resume: bool) -> dict:
    """:func:`rankrl.loop.train`, imported only when a run actually starts.

    Args:
        cfg: the run's configuration.
        run_dir: the run directory.
        resume: continue from its newest checkpoint.
    """
    from rankrl.loop import train

    return train(cfg, run_dir, resume=resume)


def execute_run(run_dir: Path | str, runner: Optional[Runner] = None) -> dict[str, Any]:
    """Perform one attempt of the run in ``run_dir`` in this process; return its summary.

    Resumes when the run has a checkpoint, else starts fresh from ``config.json``.
    Raises :class:`RunFailed` if the runner returns without a finished ``summary.json``.
    """
    run_dir = Path(run_dir)
    if run_state(run_dir) == "finished":
        return read_summary(run_dir) or {}
    resume = has_checkpoint(run_dir)
    cfg = TrainConfig.load(run_dir / CONFIG_FILE)
    with open(run_dir / LOG_FILE, "a") as log:
        log.write(f"[{time.strftime('%Y-%m-%d %H:%M:%S')}] attempt in-process resume={resume}\n")
    (runner or default_runner)(cfg, run_dir, resume)
    summary = read_summary(run_dir)
    if summary is None or summary.get("status") != "finished":
        raise RunFailed(f"{run_dir}: the run returned without a finished summary.json")
    return summary


def train_command(run_dir: Path, resume: bool) -> list[str]:
    """``python -m rankrl train --config RUN/config.json --out RUN`` (fresh) or ``--resume RUN``."""
    run_dir = Path(run_dir)
    base = [sys.executable, "-m", "rankrl", "train"]
    if resume:
        return base + ["--resume", str(run_dir)]
    return base + ["--config", str(run_dir / CONFIG_FILE), "--out", str(run_dir)]
