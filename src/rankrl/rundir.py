"""Run directories: their state (new, resumable, finished), and the rules that keep them safe.

A run is *finished* when ``summary.json`` says ``"status": "finished"`` and the run
reached the length its ``config.json`` asks for; it is *resumable* when it holds a complete checkpoint (:func:`rankrl.checkpoint.latest_checkpoint`);
otherwise it is *new*.

Nothing already written is lost:

* :func:`prepare_fresh` refuses to start a run in a directory that holds a
  finished run, a resumable one, or one started with other settings; it says
  which run is there and the ways on (``--resume``, another ``--out``, or
  ``--overwrite``, which moves the old run aside and never deletes it);
* :class:`RunLock` lets one process at a time train in a directory (an OS file
  lock, released by the kernel when the process dies, so a crash cannot leave
  it behind);
* a sweep writes ``config.json`` before a run starts, and on a rerun the stored
  one must match the sweep's, so a changed sweep file never silently resumes a
  different run.
"""

from __future__ import annotations

import copy
import json
import os
import time
from pathlib import Path
from typing import Any, Literal, Optional

from rankrl.config import TrainConfig
from rankrl.errors import ConfigError
from rankrl.methods import method_spec

RunState = Literal["new", "resumable", "finished"]

CONFIG_FILE = "config.json"
SUMMARY_FILE = "summary.json"
IGNORED_FIELDS = (("log", "out"), ("log", "progress_bar"))
"""Fields that may differ between the stored and the sweep's configuration (the run dir may move;
``rankrl train`` stores the progress-bar switch it ran with)."""


def has_checkpoint(run_dir: Path) -> bool:
    """Whether the run left a complete checkpoint that ``rankrl train --resume`` can continue from."""
    from rankrl.checkpoint import latest_checkpoint

    return latest_checkpoint(Path(run_dir)) is not None


def read_summary(run_dir: Path) -> dict[str, Any] | None:
    """``summary.json`` as a dict, or None when absent or unreadable (a run killed while writing it)."""
    path = Path(run_dir) / SUMMARY_FILE
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def run_state(run_dir: Path) -> RunState:
    """``finished``, ``resumable`` or ``new`` (see the module's docstring).

    A run whose ``config.json`` asks for more iterations than its summary reached (its
    length was raised to extend it, see :func:`extension_of`) is resumable, not finished.
    """
    summary = read_summary(run_dir)
    if summary is not None and summary.get("status") == "finished" and not _asks_for_more(run_dir, summary):
        return "finished"
    return "resumable" if has_checkpoint(run_dir) else "new"


def _asks_for_more(run_dir: Path, summary: dict[str, Any]) -> bool:
    try:
        cfg = TrainConfig.load(Path(run_dir) / CONFIG_FILE)
    except (OSError, ValueError, TypeError):
        return False
    return int(summary.get("iterations", cfg.iterations)) < cfg.iterations


def extension_of(stored: TrainConfig, wanted: TrainConfig) -> Optional[tuple[int, int]]:
    """``(old, new)`` total steps when ``wanted`` is ``stored`` with only ``loop.total_steps`` raised, else None."""
    if wanted.loop.total_steps <= stored.loop.total_steps:
        return None
    longer = copy.deepcopy(stored)
    longer.loop.total_steps = wanted.loop.total_steps
    return None if config_differences(longer, wanted) else (stored.loop.total_steps, wanted.loop.total_steps)


def _comparable(cfg: TrainConfig) -> dict[str, Any]:
    data = json.loads(json.dumps(cfg.to_dict()))  # both sides were validated: names and tuples agree
    for section, key in IGNORED_FIELDS:
        data[section].pop(key, None)
    return data


def config_differences(stored: TrainConfig, wanted: TrainConfig) -> list[str]:
    """``["loop.total_steps: 1000 -> 2000", ...]`` for every field that differs (``log.out`` ignored)."""
    a, b = _comparable(stored), _comparable(wanted)
    diffs = []
    for section in sorted(set(a) | set(b)):
        va, vb = a.get(section), b.get(section)
        if isinstance(va, dict) and isinstance(vb, dict):
            for key in sorted(set(va) | set(vb)):
                if va.get(key) != vb.get(key):
                    diffs.append(f"{section}.{key}: {va.get(key)!r} -> {vb.get(key)!r}")
        elif va != vb:
            diffs.append(f"{section}: {va!r} -> {vb!r}")
    return diffs


def compare_with_stored(run_dir: Path, cfg: TrainConfig) -> tuple[list[str], bool]:
    """:func:`config_differences` between the run directory's ``config.json`` and ``cfg`` ([] when it
    has none), and whether they amount to a longer ``loop.total_steps`` only (:func:`extension_of`)."""
    path = Path(run_dir) / CONFIG_FILE
    if not path.exists():
        return [], False
    stored = TrainConfig.load(path)
    diffs = config_differences(stored, cfg)
    return diffs, bool(diffs) and extension_of(stored, cfg) is not None


def prepare_run_dir(run_dir: Path, cfg: TrainConfig, extend: bool = False) -> RunState:
    """Create the run directory and its ``config.json`` (or check the existing one); return its state.

    Args:
        run_dir: the run directory.
        cfg: the configuration the run should have.
        extend: a stored run whose only difference from ``cfg`` is a smaller
            ``loop.total_steps`` is lengthened: its ``config.json`` takes the new length,
            and resuming it continues past its old end (see :func:`rankrl.loop.train`).

    Raises:
        ConfigError: the directory holds a run with a different configuration (or, without
            ``extend``, a shorter one).
        RunDirError: ``extend``, and the run to lengthen kept no checkpoint to continue from.
    """
    run_dir = Path(run_dir)
    path = run_dir / CONFIG_FILE
    if path.exists():
        diffs, longer = compare_with_stored(run_dir, cfg)
        if diffs:
            shown = "; ".join(diffs[:5]) + (f"; ... ({len(diffs)} fields)" if len(diffs) > 5 else "")
            if not (longer and extend):
                hint = ", or pass --extend to continue it to the new length" if longer else ""
                raise ConfigError(
                    f"run directory {run_dir}",
                    shown,
                    f"the configuration it was started with: use another --out, or delete that run directory{hint}",
                )
            require_checkpoint_to_extend(run_dir, cfg.loop.total_steps)
            _save_config(cfg, path)
    else:
        run_dir.mkdir(parents=True, exist_ok=True)
        _save_config(cfg, path)
    return run_state(run_dir)


def require_checkpoint_to_extend(run_dir: Path, to_steps: int) -> None:
    """Raise :class:`RunDirError` unless ``run_dir`` holds a checkpoint that an extension can continue from."""
    if not has_checkpoint(run_dir):
        raise RunDirError(
            run_dir,
            f"cannot be extended to {to_steps:,} steps: it kept no checkpoint to continue from "
            "(published results hold none); run it again at the new length in another directory",
        )


def _save_config(cfg: TrainConfig, path: Path) -> None:
    tmp = path.with_suffix(".json.tmp")
    cfg.save(tmp)
    tmp.replace(path)


# --------------------------------------------------------------------------- safety


class RunDirError(ConfigError):
    """A run directory cannot be used as asked; the message says why and what to do instead."""

    def __init__(self, run_dir: Path | str, message: str):
        ValueError.__init__(self, f"{run_dir}: {message}")
        self.field_name, self.value, self.expected = "run directory", str(run_dir), message


LOCK_FILE = ".lock"
RUN_FILES = (CONFIG_FILE, SUMMARY_FILE, "metrics.jsonl", "eval.csv", "checkpoints")
"""What a run writes; a directory holding any of them holds a run."""


def holds_run(run_dir: Path) -> bool:
    return any((Path(run_dir) / name).exists() for name in RUN_FILES)


def load_run_config(run_dir: Path) -> TrainConfig:
    """The ``config.json`` of a run directory.

    Raises:
        RunDirError: the directory or its config.json is missing, or is not a valid rankrl config.
    """
    run_dir = Path(run_dir)
    path = run_dir / CONFIG_FILE
    if not run_dir.is_dir():
        raise RunDirError(run_dir, "no such run directory")
    if not path.is_file():
        raise RunDirError(run_dir, f"not a run directory: it has no {CONFIG_FILE}")
    try:
        return TrainConfig.load(path)
    except ValueError as err:  # json.JSONDecodeError and ConfigError are ValueErrors
        raise RunDirError(path, f"not a valid rankrl config ({err})") from None


def describe_run(run_dir: Path, *, locked_here: bool = False) -> str:
    """One line about the run in ``run_dir``: task, method, steps and how far it got.

    ``locked_here``: this process holds the directory's :class:`RunLock`, so nobody else is training in it.
    """
    run_dir = Path(run_dir)
    try:
        cfg = TrainConfig.load(run_dir / CONFIG_FILE)
        lp = cfg.loop
        what = f"{cfg.env.task}, {lp.method}" + (f" K={lp.k} M={lp.m}" if method_spec(lp.method).uses_teacher else "")
        what += f", seed {lp.seed}, {lp.total_steps:,} steps"
    except (OSError, ValueError, TypeError):
        what = "a run with an unreadable config.json"
    summary = read_summary(run_dir)
    if summary is not None and summary.get("status") == "finished":
        success = summary.get("final_success_rate")
        tail = f", final success {success:.0%}" if isinstance(success, (int, float)) else ""
        return f"{what}: finished at {summary.get('env_steps', 0):,} steps{tail}"
    from rankrl.checkpoint import latest_checkpoint

    ckpt = latest_checkpoint(run_dir)
    after = int(ckpt.name.split("-")[-1]) if ckpt is not None else None  # ckpt-00040 -> 40
    holder = None if locked_here else lock_holder(run_dir)
    if holder is not None:
        since = f", its newest checkpoint after iteration {after}" if after is not None else ""
        return f"{what}: being trained now, by pid {holder}{since}"
    if after is not None:
        return f"{what}: stopped, resumable from its checkpoint after iteration {after}"
    return f"{what}: not finished, no checkpoint yet"


def resume_hint(run_dir: Path) -> str:
    """How a run stopped by a fault goes on: from which checkpoint, with which command."""
    from rankrl.checkpoint import latest_checkpoint

    ckpt = latest_checkpoint(run_dir)
    if ckpt is None:
        return f"{run_dir} kept no checkpoint to resume from: the same command starts it again"
    return f"continue from {ckpt.name} with `rankrl train --resume {run_dir}`"


def prepare_fresh(run_dir: Path, cfg: TrainConfig, overwrite: bool = False, *, locked_here: bool = False) -> Optional[Path]:
    """Check that a new run may start in ``run_dir``; returns where ``overwrite`` moved an old run.

    A directory may take a new run when it holds none, or when it holds this very
    configuration stopped before its first checkpoint (there is nothing to resume,
    and rerunning it rewrites the same files: how a sweep restarts a run).  A run whose
    checkpoints are all incomplete is not such a run: starting over would replace its logs.

    Args:
        run_dir: the run directory.
        cfg: the new run's configuration.
        overwrite: move a run that is there aside (to ``<dir>.old-<time>``) instead of refusing.
        locked_here: the caller holds the directory's :class:`RunLock` (see :func:`describe_run`).

    Raises:
        RunDirError: the directory holds a finished run, a resumable one, one whose checkpoints are
            all incomplete, or one with other settings (unless ``overwrite``), or cannot be written.
    """
    from rankrl.checkpoint import resume_point

    run_dir = Path(run_dir)
    if not holds_run(run_dir):
        return None
    if overwrite:
        aside = run_dir.with_name(f"{run_dir.name}.old-{time.strftime('%Y%m%d-%H%M%S')}")
        os.replace(run_dir, aside)
        return aside
    aside_hint = "choose another --out, or add --overwrite to move it aside"
    ways = f"continue it with `rankrl train --resume {run_dir}`, {aside_hint}"
    state = run_state(run_dir)
    described = describe_run(run_dir, locked_here=locked_here) if state != "new" else ""
    if state == "finished":
        raise RunDirError(run_dir, f"holds a finished run ({described}); {aside_hint}")
    if state == "resumable":
        raise RunDirError(run_dir, f"holds an unfinished run ({described}); {ways}")
    _, damaged = resume_point(run_dir)
    if damaged:
        raise RunDirError(
            run_dir,
            f"holds an unfinished run whose checkpoints are all incomplete ({'; '.join(damaged)}); starting it "
            f"again would replace its logs: {aside_hint}",
        )
    stored = load_run_config(run_dir) if (run_dir / CONFIG_FILE).exists() else None
    diffs = config_differences(stored, cfg) if stored is not None else ["no config.json"]
    if diffs:
        shown = "; ".join(diffs[:4]) + (f"; ... ({len(diffs)} fields)" if len(diffs) > 4 else "")
        raise RunDirError(run_dir, f"holds a run started with other settings ({shown}); {aside_hint}")
    return None


def lock_holder(run_dir: Path) -> Optional[str]:
    """The pid (as the lock file gives it) of the process training in ``run_dir``, or None when none is.

    Probes :class:`RunLock`'s lock with a non-blocking shared lock, released at once;
    creates nothing.
    """
    import fcntl

    try:
        fd = os.open(Path(run_dir) / LOCK_FILE, os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


class RunLock:
    """An exclusive OS lock on a run directory for the life of one process's training.

    ``fcntl.flock`` locks belong to the open file: the kernel drops them when the
    process exits or is killed, so a crash never leaves a stale lock.  The lock
    file holds the owner's pid, for the error message.
    """

    def __init__(self, run_dir: Path):
        self.run_dir = Path(run_dir)
        self._fd: Optional[int] = None

    def acquire(self) -> "RunLock":
        """Raises RunDirError when another process holds the lock or the directory cannot be written."""
        import fcntl

        try:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.run_dir / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise RunDirError(self.run_dir, f"cannot be written ({err.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise RunDirError(
                self.run_dir, f"another rankrl process (pid {owner}) is training in it; wait for it to end or stop it"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            import fcntl

            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "RunLock":
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()
