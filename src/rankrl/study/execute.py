"""Run a study's pending cells, in this process or in worker processes, appending rows as series finish.

The study directory holds ``study.json`` (the settings, the last grid and
one entry per invocation with its wall time and machine load) and
``results.csv``.  Work is split into series (the budgets of one task, input,
method, K, teacher and seed); only cells missing from results.csv are
computed.  Ctrl-C (or SIGTERM) stops the workers at once; every row written
so far stays, and rerunning the same command continues.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

from rankrl.errors import ConfigError
from rankrl.study.grid import Series, StudyGrid
from rankrl.study.pool import get_pool, pool_summary
from rankrl.study.progress import StudyProgress
from rankrl.study.results import ResultsFile
from rankrl.study.settings import StudySettings

STUDY_FILE = "study.json"
RESULTS_FILE = "results.csv"
LOCK_FILE = "study.lock"
_FORMAT = "rankrl-label-efficiency"

RowsCallback = Callable[[list[dict[str, Any]]], None]


@dataclass
class StudyRun:
    """What one invocation did."""

    cells_total: int
    cells_before: int
    cells_computed: int
    seconds: float
    rendered_pools: list[str]


def grid_dict(grid: StudyGrid) -> dict[str, Any]:
    """The grid's axes, JSON-ready."""
    data = dataclasses.asdict(grid)
    data["teachers"] = [t.name for t in grid.teachers]
    return data


def prepare_study_dir(out: Path, grid: StudyGrid, settings: StudySettings) -> dict[str, Any]:
    """Create ``out`` and its study.json, or check that the stored settings match; returns study.json's content.

    Args:
        out: the study directory.
        grid: the study's grid.
        settings: the study's settings.

    Raises:
        ConfigError: ``out`` holds a study made with other settings.
    """
    out.mkdir(parents=True, exist_ok=True)
    path = out / STUDY_FILE
    wanted = json.loads(json.dumps(settings.to_dict()))
    if path.exists():
        meta = json.loads(path.read_text())
        stored = meta.get("settings")
        if meta.get("format") != _FORMAT or stored != wanted:
            diffs = _differences(stored or {}, wanted)
            raise ConfigError(f"--out {out}", "; ".join(diffs[:4]) or "another kind of directory",
                              "a new directory, or the settings this study was started with")
    else:
        meta = {"format": _FORMAT, "settings": wanted, "runs": []}
    meta["grid"] = grid_dict(grid)
    _write_json(path, meta)
    return meta


def _differences(a: dict, b: dict, prefix: str = "") -> list[str]:
    out = []
    for key in sorted(set(a) | set(b)):
        va, vb = a.get(key), b.get(key)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += _differences(va, vb, f"{prefix}{key}.")
        elif va != vb:
            out.append(f"{prefix}{key}: {va!r} -> {vb!r}")
    return out


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, path)


def pending_series(grid: StudyGrid, finished: set[tuple]) -> list[Series]:
    """The grid's series restricted to their unfinished budgets (series with none left are dropped)."""
    out = []
    for s in grid.series():
        left = tuple(b for b, key in zip(s.budgets, s.cell_keys()) if key not in finished)
        if left:
            out.append(dataclasses.replace(s, budgets=left))
    return out


def work_order(series: Series) -> tuple[int, float]:
    """Seed by seed, so a study stopped early holds whole seeds; within a seed, the costliest series first
    (frames shown over its fits, images weighing more than states) so the workers finish together."""
    cost = sum(b.queries for b in series.budgets) * series.k * (4.0 if series.input == "image" else 1.0)
    return series.seed, -cost


# --------------------------------------------------------------------------- workers

_WORKER: dict[str, Any] = {}


def _init_worker(grid: StudyGrid, settings: StudySettings, cache_dir: str) -> None:
    """Worker set-up: one torch thread, Ctrl-C left to the parent, task contexts built on first use."""
    import torch

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    torch.set_num_threads(1)
    _WORKER.update(grid=grid, settings=settings, cache_dir=Path(cache_dir), contexts={})


def _context(task: str) -> Any:
    from rankrl.study.runner import TaskContext

    contexts = _WORKER["contexts"]
    if task not in contexts:
        pool, _ = get_pool(task, _WORKER["settings"].pool, _WORKER["cache_dir"])
        contexts[task] = TaskContext.build(pool, _WORKER["settings"])
    return contexts[task]


def _run_one(series: Series) -> list[dict[str, Any]]:
    from rankrl.study.runner import run_series

    return run_series(series, _WORKER["grid"], _WORKER["settings"], _context(series.task))


def _results_in_process(todo: list[Series]) -> Iterator[list[dict[str, Any]]]:
    for series in todo:
        yield _run_one(series)


# --------------------------------------------------------------------------- the study


def run_study(
    grid: StudyGrid,
    settings: StudySettings,
    out: Path,
    cache_dir: Path,
    *,
    workers: int = 1,
    progress: bool = True,
    on_rows: Optional[RowsCallback] = None,
    note: Callable[[str], None] = print,
) -> StudyRun:
    """Compute every cell of ``grid`` missing from ``out/results.csv``.

    Args:
        grid: the study's axes.
        settings: pool, fit, evaluation and prices (must match a study already in ``out``).
        out: the study directory.
        cache_dir: where frame pools are cached.
        workers: worker processes (1: run in this process).
        progress: show a rich progress bar.
        on_rows: called with each finished series' rows after they are written (tests use it to interrupt).
        note: prints one-line messages (pool rendering).

    Returns:
        What this invocation did; its wall time is also appended to study.json.

    Raises:
        ConfigError: ``out`` holds a study with other settings, or ``workers < 1``.
        KeyboardInterrupt: on Ctrl-C or SIGTERM, after stopping the workers.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError("--workers", workers, "an integer >= 1")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with _exclusive(out):
        return _run_locked(grid, settings, out, cache_dir, workers, progress, on_rows, note)


@contextlib.contextmanager
def _exclusive(out: Path) -> Iterator[None]:
    """Hold ``out/study.lock`` so that two studies never append to one results.csv.

    Raises:
        ConfigError: another process holds the lock.
    """
    import fcntl

    with open(out / LOCK_FILE, "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError("--out", str(out), "a study directory no other running study is writing to") from None
        yield


def _run_locked(grid: StudyGrid, settings: StudySettings, out: Path, cache_dir: Path, workers: int, progress: bool,
                on_rows: Optional[RowsCallback], note: Callable[[str], None]) -> StudyRun:
    """The body of :func:`run_study`, run while holding the directory's lock."""
    start = time.perf_counter()
    cpu_start = _cpu_seconds()
    load_start = os.getloadavg()
    meta = prepare_study_dir(out, grid, settings)
    results = ResultsFile(out / RESULTS_FILE)
    finished = results.finished_keys()
    all_keys = grid.cell_keys()
    before = sum(key in finished for key in all_keys)
    todo = sorted(pending_series(grid, finished), key=work_order)

    rendered = []
    for task in grid.tasks:
        t0 = time.perf_counter()
        task_pool, fresh = get_pool(task, settings.pool, cache_dir)
        meta.setdefault("pools", {})[task] = pool_summary(task_pool, settings.pool.bins)
        if fresh:
            rendered.append(task)
            note(f"rendered the frame pool of {task} in {time.perf_counter() - t0:.0f} s (cached in {cache_dir})")

    import torch

    computed = 0
    threads = torch.get_num_threads()
    previous_sigterm = signal.signal(signal.SIGTERM, _raise_interrupt)
    pool = None
    try:
        with StudyProgress(len(all_keys), before, enabled=progress) as bar:
            if workers == 1 or len(todo) <= 1:
                _init_in_process(grid, settings, cache_dir)
                stream: Iterator[list[dict[str, Any]]] = _results_in_process(todo)
            else:
                context = multiprocessing.get_context("spawn")
                pool = context.Pool(workers, initializer=_init_worker, initargs=(grid, settings, str(cache_dir)))
                stream = pool.imap_unordered(_run_one, todo, chunksize=1)
            for rows in stream:
                results.append(rows)
                computed += len(rows)
                bar.advance(rows)
                if on_rows is not None:
                    on_rows(rows)
        if pool is not None:
            pool.close()
            pool.join()
    except KeyboardInterrupt:
        if pool is not None:
            pool.terminate()
            pool.join()
        _record_run(out, meta, start, cpu_start, load_start, computed, workers, completed=False)
        raise
    finally:
        signal.signal(signal.SIGTERM, previous_sigterm)
        torch.set_num_threads(threads)
    results.sort(all_keys)
    seconds = _record_run(out, meta, start, cpu_start, load_start, computed, workers, completed=True)
    return StudyRun(len(all_keys), before, computed, seconds, rendered)


def _init_in_process(grid: StudyGrid, settings: StudySettings, cache_dir: Path) -> None:
    """Like :func:`_init_worker`, but keeps this process's Ctrl-C handling (the caller restores the thread count)."""
    import torch

    torch.set_num_threads(1)  # as in the workers, so a cell's numbers do not depend on --workers
    if _WORKER.get("grid") != grid or _WORKER.get("settings") != settings or _WORKER.get("cache_dir") != Path(cache_dir):
        _WORKER.update(grid=grid, settings=settings, cache_dir=Path(cache_dir), contexts={})


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _cpu_seconds() -> float:
    """CPU time (user + system) of this process and its finished children, e.g. the study's workers."""
    import resource

    return sum(u.ru_utime + u.ru_stime for u in (resource.getrusage(resource.RUSAGE_SELF),
                                                  resource.getrusage(resource.RUSAGE_CHILDREN)))


def _record_run(out: Path, meta: dict[str, Any], start: float, cpu_start: float, load_start: tuple, computed: int,
                workers: int, completed: bool) -> float:
    """Append this invocation's wall time, CPU time (a load-independent measure) and load average to study.json."""
    seconds = time.perf_counter() - start
    meta.setdefault("runs", []).append({
        "finished_at": time.strftime("%Y-%m-%d %H:%M:%S"),
        "seconds": round(seconds, 1),
        "cpu_seconds": round(_cpu_seconds() - cpu_start, 1),
        "cells_computed": computed,
        "completed": completed,
        "workers": workers,
        "cpus": os.cpu_count(),
        "load_average_start": [round(x, 2) for x in load_start],
        "load_average_end": [round(x, 2) for x in os.getloadavg()],
    })
    _write_json(out / STUDY_FILE, meta)
    return seconds
