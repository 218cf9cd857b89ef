"""The run-directory side of one run: its lock, a fresh start or a resume, and extensions.

:func:`rankrl.loop.train` opens the run directory with :func:`open_run`, which
decides what the run is (fresh, resumed, extended, or finished and left alone)
and holds the directory's lock while the loop trains.  The loop itself only
steps through iterations; the bookkeeping of a resume lives here:

* :func:`resume_checkpoint`: the newest complete checkpoint, and the notes on the
  newer ones skipped;
* :func:`extension_record`: a resumed run asked for more steps than it planned;
* :func:`capture_rng` / :func:`restore_rng`: every random generator a resumed
  run must continue exactly.
"""

from __future__ import annotations

import random
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Optional

import torch

from rankrl.checkpoint import resume_point
from rankrl.config import TrainConfig
from rankrl.errors import RunFault
from rankrl.rundir import (
    SUMMARY_FILE,
    RunDirError,
    RunLock,
    prepare_fresh,
    read_summary,
    require_checkpoint_to_extend,
    resume_hint,
)
from rankrl.runlog import write_json_atomic


@dataclass
class OpenRun:
    """A run directory held for training (see :func:`open_run`)."""

    run_dir: Path
    resume: bool
    finished: Optional[dict[str, Any]] = None
    """The summary of a finished run this one extends; None otherwise."""
    done: Optional[dict[str, Any]] = None
    """The summary of a finished run that is already as long as asked: nothing to train."""
    notes: list[str] = field(default_factory=list)

    def started(self, restored_iteration: int) -> None:
        """Call once the trainer is built (and restored): marks an extended run as not finished."""
        if self.finished is None:
            return
        if restored_iteration < int(self.finished["iterations"]):
            self.notes.append(
                f"its newest checkpoint precedes its end: iterations {restored_iteration + 1}-{self.finished['iterations']} "
                "are run again (resuming repeats them exactly)"
            )
        # Until the extension ends, the run is not finished (a report must not read it as done).
        write_json_atomic(self.run_dir / SUMMARY_FILE, {**self.finished, "status": "extending"})


def _finished_summary(run_dir: Path, cfg: TrainConfig) -> Optional[dict[str, Any]]:
    """The summary of a finished run in ``run_dir`` that ``cfg`` resumes, after checking it may be."""
    summary = read_summary(run_dir)
    if summary is None or summary.get("status") != "finished":
        return None
    done = int(summary.get("iterations", 0))
    if done > cfg.iterations:
        raise RunDirError(
            run_dir,
            f"it finished at {summary.get('env_steps', 0):,} steps; a run cannot be shortened "
            f"to {cfg.loop.total_steps:,} (its eval.csv holds every step it reached)",
        )
    return summary


@contextmanager
def open_run(run_dir: Path, cfg: TrainConfig, resume: bool, overwrite: bool) -> Iterator[OpenRun]:
    """Hold ``run_dir`` for one run of ``cfg``: checked, locked, and released when the block ends.

    A fresh run (``resume`` False) may start only where :func:`rankrl.rundir.prepare_fresh`
    allows; ``overwrite`` moves another run aside.  A resumed run that finished as long as
    ``cfg`` asks is left untouched (:attr:`OpenRun.done`); one that finished shorter is
    extended from its last checkpoint (:attr:`OpenRun.finished`).

    Args:
        run_dir: the run directory.
        cfg: the run's validated configuration.
        resume: continue from the newest complete checkpoint.
        overwrite: a fresh run moves another run found in ``run_dir`` aside instead of refusing.

    Raises:
        RunDirError: the directory holds another run, is in use by another process, cannot be
            written, or finished longer than ``cfg`` asks, or cannot be extended.
        RunFault: a fault outside rankrl stopped the run inside the block; its message then
            says how to resume (:func:`rankrl.rundir.resume_hint`).
    """
    run_dir = Path(run_dir)
    opened = OpenRun(run_dir, resume)
    if resume:
        summary = _finished_summary(run_dir, cfg)
        if summary is not None and int(summary.get("iterations", 0)) == cfg.iterations:
            opened.done = summary  # nothing to do, and nothing is touched
            yield opened
            return
        if summary is not None:
            require_checkpoint_to_extend(run_dir, cfg.loop.total_steps)
            opened.finished = summary
    lock = RunLock(run_dir).acquire()
    try:
        if not resume and prepare_fresh(run_dir, cfg, overwrite, locked_here=True) is not None:
            lock.release()  # the old run, lock file included, was moved aside
            lock = RunLock(run_dir).acquire()
        try:
            yield opened
        except RunFault as err:  # a full disk, a teacher that stopped answering: say how to go on
            raise err.with_hint(resume_hint(run_dir)) from None
    finally:
        lock.release()


def resume_checkpoint(run_dir: Path, checkpoint_every: int) -> tuple[Path, list[str]]:
    """The newest complete checkpoint of ``run_dir`` and a note for each newer one skipped.

    Raises:
        RunDirError: there is none, with the command that starts the run again.
    """
    ckpt, skipped = resume_point(run_dir)
    if ckpt is None:
        why = "; ".join(skipped) or f"the first is written after iteration {checkpoint_every}"
        raise RunDirError(
            run_dir,
            f"no complete checkpoint to resume from ({why}); "
            f"start it again with `rankrl train --config {run_dir}/config.json --out {run_dir} --overwrite`",
        )
    return ckpt, [f"skipped incomplete checkpoint {s}" for s in skipped]


def extension_record(
    extensions: list[dict[str, int]], planned_steps: int, wanted_steps: int, iteration: int
) -> tuple[list[dict[str, int]], Optional[str]]:
    """The run's extensions after a resume, and the note to show when this resume extends it.

    Args:
        extensions: the extensions the checkpoint holds.
        planned_steps: the run's length when the checkpoint was written.
        wanted_steps: the length the resumed configuration asks for.
        iteration: the iteration the run resumes from.
    """
    if wanted_steps <= planned_steps:
        return list(extensions), None
    record = {"from_steps": planned_steps, "to_steps": wanted_steps, "at_iteration": iteration}
    note = (f"extending the run from {planned_steps:,} to {wanted_steps:,} steps, "
            f"from its checkpoint after iteration {iteration}")
    return [*extensions, record], note


def capture_rng() -> dict[str, Any]:
    """The states of the global generators a run draws from: torch's, CUDA's and Python's.

    NumPy's global generator is only seeded; the run draws from its own, saved with it.
    """
    return {
        "torch_rng": torch.get_rng_state(),
        "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
        "python_rng": random.getstate(),
    }


def restore_rng(state: dict[str, Any]) -> None:
    """Restore what :func:`capture_rng` captured."""
    torch.set_rng_state(state["torch_rng"])
    if state["cuda_rng"] is not None and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda_rng"])
    random.setstate(state["python_rng"])

