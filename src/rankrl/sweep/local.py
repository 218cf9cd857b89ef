"""Local backend: each run is a separate ``rankrl train`` process, N at a time.

A failed attempt (non-zero exit, or exit 0 without a finished summary) is
retried up to ``max_retries`` times; the retry resumes from the run's
checkpoint when there is one.  Each attempt's output is appended to
``RUN_DIR/sweep.log``.
"""

from __future__ import annotations

import os
import subprocess
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Optional

from rankrl.sweep.display import SweepProgress
from rankrl.sweep.execute import LOG_FILE, CommandFactory, RunOutcome, train_command
from rankrl.rundir import has_checkpoint, run_state

THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


@dataclass
class _Attempt:
    run_id: str
    run_dir: Path
    process: subprocess.Popen
    log: IO[str]
    started: float


def _last_line(path: Path) -> str:
    try:
        lines = [line.strip() for line in path.read_text(errors="replace").splitlines() if line.strip()]
    except OSError:
        return ""
    return lines[-1][:300] if lines else ""


def child_env(threads: Optional[int]) -> dict[str, str]:
    """The parent's environment, with per-run thread limits (unless the user set them) and unbuffered output."""
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    if threads is not None:
        for var in THREAD_VARS:
            env.setdefault(var, str(threads))
    return env


def run_local(
    runs: list[tuple[str, Path]],
    *,
    workers: int = 1,
    max_retries: int = 1,
    command: CommandFactory = train_command,
    threads: Optional[int] = None,
    progress: Optional[SweepProgress] = None,
    poll_s: float = 0.2,
) -> list[RunOutcome]:
    """Run ``(run_id, run_dir)`` pairs as subprocesses, ``workers`` at a time; one outcome per run.

    Args:
        runs: ``(run_id, run_dir)`` pairs, each directory holding its ``config.json``.
        workers: runs at a time.
        max_retries: further attempts of a failed run (each resumes from its checkpoint).
        command: ``(run_dir, resume, threads) -> argv`` of one attempt (tests pass a fake).
        threads: torch threads per run (default: the CPUs shared out among the workers).
        progress: the sweep's progress display.
        poll_s: seconds between checks of the running processes.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    env = child_env(threads)
    pending = deque(runs)
    attempts: dict[str, int] = {run_id: 0 for run_id, _ in runs}
    resumed: dict[str, bool] = {run_id: False for run_id, _ in runs}
    first_start: dict[str, float] = {}
    running: list[_Attempt] = []
    outcomes: dict[str, RunOutcome] = {}

    def launch(run_id: str, run_dir: Path) -> None:
        resume = has_checkpoint(run_dir)
        resumed[run_id] |= resume
        attempts[run_id] += 1
        argv = command(run_dir, resume)
        log = open(run_dir / LOG_FILE, "a")
        log.write(f"\n=== [{time.strftime('%Y-%m-%d %H:%M:%S')}] attempt {attempts[run_id]}: {' '.join(argv)}\n")
        log.flush()
        process = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env, stdin=subprocess.DEVNULL)
        first_start.setdefault(run_id, time.monotonic())
        running.append(_Attempt(run_id, run_dir, process, log, time.monotonic()))
        if progress is not None:
            progress.started(run_id, run_dir / LOG_FILE, attempts[run_id])

    try:
        while pending or running:
            while pending and len(running) < workers:
                launch(*pending.popleft())
            if progress is not None:
                progress.running(len(running))
            time.sleep(poll_s)
            for attempt in list(running):
                code = attempt.process.poll()
                if code is None:
                    continue
                running.remove(attempt)
                attempt.log.close()
                run_id = attempt.run_id
                if code == 0 and run_state(attempt.run_dir) == "finished":
                    outcome = RunOutcome(run_id, "finished", attempts[run_id],
                                         time.monotonic() - first_start[run_id], resumed=resumed[run_id])
                else:
                    why = f"exit code {code}" if code != 0 else "exited 0 without a finished summary.json"
                    detail = _last_line(attempt.run_dir / LOG_FILE)
                    error = f"{why}: {detail} (log: {attempt.run_dir / LOG_FILE})"
                    if attempts[run_id] <= max_retries:
                        pending.append((run_id, attempt.run_dir))
                        if progress is not None:
                            progress.note(f"[yellow]retrying[/yellow] {run_id} after {why}")
                        continue
                    outcome = RunOutcome(run_id, "failed", attempts[run_id],
                                         time.monotonic() - first_start[run_id], error, resumed[run_id])
                outcomes[run_id] = outcome
                if progress is not None:
                    progress.done(outcome)
            if progress is not None:
                progress.running(len(running))
    finally:
        for attempt in running:  # only on interrupt: stop the processes this function started
            attempt.process.terminate()
        for attempt in running:
            try:
                attempt.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                attempt.process.kill()
            attempt.log.close()
    return [outcomes[run_id] for run_id, _ in runs]
