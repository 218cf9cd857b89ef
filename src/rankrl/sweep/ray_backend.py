"""Ray backend: each run is a Ray task with its own CPU/GPU request.

Ray does the distribution: tasks are placed by their resources (fractional
GPUs let several runs share a card), and a task that raises or whose worker
dies is retried by Ray (``max_retries``, ``retry_exceptions=True``).  Every
attempt calls :func:`rankrl.sweep.execute.execute_run`, which resumes from the
run's checkpoint when one exists, so a retry continues instead of restarting.

Without ``address`` a small local Ray instance is started (and shut down
afterwards); with one, the existing cluster is joined.  On a cluster the sweep's
output directory must be on a file system that every node sees.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Optional

from rankrl.errors import ConfigError
from rankrl.sweep.display import SweepProgress
from rankrl.sweep.execute import LOG_FILE, Runner, RunOutcome, execute_run
from rankrl.sweep.spec import Resources

LOCAL_OBJECT_STORE_BYTES = 200 * 1024**2
"""Runs pass only paths and summaries through Ray, so the local object store can stay small."""


def _attempt_lines(run_dir: Path) -> int:
    try:
        return sum("attempt in-process" in line for line in (run_dir / LOG_FILE).read_text().splitlines())
    except OSError:
        return 0


def _ray_execute(run_dir: str, runner: Optional[Runner], threads: int) -> dict[str, Any]:
    """One attempt of one run inside a Ray worker."""
    import torch

    from rankrl.rundir import has_checkpoint

    torch.set_num_threads(threads)
    start = time.monotonic()
    resume = has_checkpoint(Path(run_dir))
    execute_run(run_dir, runner)
    return {"resumed": resume, "seconds": time.monotonic() - start}


def _error_text(err: BaseException) -> str:
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    return (lines[-1] if lines else type(err).__name__)[:300]


def init_ray(address: Optional[str], local_cpus: int) -> bool:
    """Connect to ``address`` or start a local instance; True when this call started Ray."""
    import ray

    if ray.is_initialized():
        return False
    if address:
        ray.init(address=address, log_to_driver=False)
    else:
        ray.init(
            num_cpus=local_cpus,
            include_dashboard=False,
            object_store_memory=LOCAL_OBJECT_STORE_BYTES,
            log_to_driver=False,
        )
    return True


def run_ray(
    runs: list[tuple[str, Path]],
    *,
    resources: Resources,
    max_retries: int = 1,
    address: Optional[str] = None,
    workers: Optional[int] = None,
    local_cpus: Optional[int] = None,
    runner: Optional[Runner] = None,
    progress: Optional[SweepProgress] = None,
) -> list[RunOutcome]:
    """Run ``(run_id, run_dir)`` pairs as Ray tasks; at most ``workers`` in flight when given.

    Args:
        runs: ``(run_id, run_dir)`` pairs, each directory holding its ``config.json``.
        resources: CPUs and GPUs per run.
        max_retries: Ray's retries of a failed task (each resumes from the run's checkpoint).
        address: a Ray cluster to join (default: start a local instance, shut down at the end).
        workers: at most this many runs in flight.
        local_cpus: CPUs of a local instance (default: enough for ``workers`` runs).
        runner: how one run is performed (tests pass a fake).
        progress: the sweep's progress display.
    """
    import ray

    if local_cpus is None:
        local_cpus = max(2, math.ceil((workers or 2) * resources.num_cpus))
    started = init_ray(address, local_cpus)
    in_flight: dict[Any, tuple[str, Path, float]] = {}
    try:
        available_gpus = ray.cluster_resources().get("GPU", 0.0)
        if resources.num_gpus > 0 and available_gpus == 0 and not address:
            raise ConfigError("resources.num_gpus", resources.num_gpus,
                              "0 here (--num-gpus 0): the local Ray instance has no GPU")
        task = ray.remote(_ray_execute).options(
            num_cpus=resources.num_cpus,
            num_gpus=resources.num_gpus,
            max_retries=max_retries,
            retry_exceptions=True,
        )
        threads = max(1, math.ceil(resources.num_cpus))
        lines_before = {run_id: _attempt_lines(run_dir) for run_id, run_dir in runs}
        queue = list(runs)
        outcomes: dict[str, RunOutcome] = {}
        limit = workers or len(runs) or 1
        while queue or in_flight:
            while queue and len(in_flight) < limit:
                run_id, run_dir = queue.pop(0)
                in_flight[task.remote(str(run_dir), runner, threads)] = (run_id, run_dir, time.monotonic())
                if progress is not None:
                    progress.started(run_id, verb="submitted")
            if progress is not None:
                progress.running(len(in_flight))
            ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=1.0)
            for ref in ready:
                run_id, run_dir, started_at = in_flight.pop(ref)
                attempts = _attempt_lines(run_dir) - lines_before[run_id]
                try:
                    result = ray.get(ref)
                    outcome = RunOutcome(run_id, "finished", attempts, time.monotonic() - started_at,
                                         resumed=bool(result["resumed"]))
                except Exception as err:  # a RayTaskError after the last retry, or a lost worker
                    outcome = RunOutcome(run_id, "failed", attempts, time.monotonic() - started_at,
                                         f"{type(err).__name__}: {_error_text(err)}")
                outcomes[run_id] = outcome
                if progress is not None:
                    progress.done(outcome)
                    progress.running(len(in_flight))
        return [outcomes[run_id] for run_id, _ in runs]
    except KeyboardInterrupt:
        for ref in in_flight:  # stop this sweep's tasks, not the cluster
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()
