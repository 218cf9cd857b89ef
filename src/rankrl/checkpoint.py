"""Atomic, verified checkpoints: a kill at any moment leaves a complete checkpoint to resume from.

Layout::

    checkpoints/
      ckpt-00020/          the previous complete checkpoint
      ckpt-00040/          the newest: state.pt, the preference dataset, MANIFEST.json
      LATEST               the name of the newest complete checkpoint

A checkpoint is written into ``ckpt-NNNNN.tmp/``, with ``MANIFEST.json`` last
(every file's size and SHA-256), renamed into place, and only then does
``LATEST`` (replaced atomically with ``os.replace``) point at it.  The two
newest checkpoints are kept.  A checkpoint whose files do not match its
manifest, or that has none (cut short by a power loss or a full disk), is never
loaded: :func:`resume_point` falls back to the previous one and says so.

A write that fails (a full disk) removes what it wrote and raises
:class:`CheckpointWriteError`, one line naming the intact checkpoint before it.
A first Ctrl-C during the write is held until the checkpoint is complete, then
raised; a second one stops the write at once (its files are removed).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import sys
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator, Optional

import torch

from rankrl.errors import RunFault

STATE_FILE = "state.pt"
MANIFEST_FILE = "MANIFEST.json"
KEEP = 2


def checkpoint_dir(run_dir: Path) -> Path:
    return Path(run_dir) / "checkpoints"


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _files(ckpt: Path) -> list[Path]:
    return sorted(p for p in ckpt.rglob("*") if p.is_file() and p.name != MANIFEST_FILE)


def verify(ckpt: Path) -> Optional[str]:
    """None when ``ckpt`` is complete; otherwise what is wrong with it, in a few words."""
    ckpt = Path(ckpt)
    if not (ckpt / STATE_FILE).is_file():
        return f"{STATE_FILE} is missing"
    manifest = ckpt / MANIFEST_FILE
    if not manifest.is_file():
        # Every checkpoint gets its manifest before it is renamed into place: without one,
        # nothing says its files are whole.
        return f"{MANIFEST_FILE} is missing"
    try:
        expected = json.loads(manifest.read_text())["files"]
    except (ValueError, KeyError, TypeError):
        return f"{MANIFEST_FILE} is unreadable"
    for name, meta in expected.items():
        path = ckpt / name
        if not path.is_file():
            return f"{name} is missing"
        size = path.stat().st_size
        if size != meta["size"]:
            return f"{name} has {size:,} of {meta['size']:,} bytes"
        if _digest(path) != meta["sha256"]:
            return f"{name} does not match its checksum"
    return None


def checkpoints(run_dir: Path) -> list[Path]:
    """Checkpoint directories of ``run_dir``, newest first (complete or not)."""
    root = checkpoint_dir(run_dir)
    if not root.is_dir():
        return []
    found = [p for p in root.iterdir() if p.is_dir() and p.name.startswith("ckpt-") and not p.name.endswith(".tmp")]
    return sorted(found, key=lambda p: p.name, reverse=True)


def resume_point(run_dir: Path) -> tuple[Optional[Path], list[str]]:
    """``(newest complete checkpoint or None, ["ckpt-00040: state.pt has 1,024 of 9,999 bytes", ...])``.

    The second item lists the newer checkpoints that were skipped, and why.
    """
    skipped = []
    for ckpt in checkpoints(run_dir):
        problem = verify(ckpt)
        if problem is None:
            return ckpt, skipped
        skipped.append(f"{ckpt.name}: {problem}")
    return None, skipped


def latest_checkpoint(run_dir: Path) -> Optional[Path]:
    """The newest complete checkpoint of ``run_dir``, or None."""
    return resume_point(run_dir)[0]


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class CheckpointWriteError(RunFault):
    """A checkpoint could not be written (a full disk); the message names the one resumed from instead."""


@contextmanager
def _interrupt_after_write() -> Iterator[None]:
    """Hold a first Ctrl-C (SIGINT) until the block ends, then raise it; a second one raises at once.

    Only in the main thread, and only while Python's own handler is in place (a caller that
    handles SIGINT itself keeps doing so).
    """
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    held: list[int] = []

    def hold(signum: int, frame: Any) -> None:
        if held:
            raise KeyboardInterrupt
        held.append(signum)
        print("interrupted: finishing the checkpoint being written first (Ctrl-C again stops at once)", file=sys.stderr, flush=True)

    previous = signal.signal(signal.SIGINT, hold)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if held:
        raise KeyboardInterrupt


def _chain(err: BaseException) -> Iterator[BaseException]:
    """``err`` and the exceptions it was raised from or while handling (torch wraps what its writer met)."""
    seen: set[int] = set()
    current: Optional[BaseException] = err
    while current is not None and id(current) not in seen:
        seen.add(id(current))
        yield current
        current = current.__cause__ or current.__context__


def save_checkpoint(
    run_dir: Path,
    iteration: int,
    state: dict[str, Any],
    extra_writer: Optional[Callable[[Path], None]] = None,
) -> Path:
    """Write ``state`` (torch-serialisable) and whatever ``extra_writer(dir)`` writes, atomically.

    Raises:
        CheckpointWriteError: the disk refused the write (full, read-only, ...); nothing of it is left.
        KeyboardInterrupt: Ctrl-C during the write: once the checkpoint is complete, or at a second
            Ctrl-C with nothing of it left.
    """
    root = checkpoint_dir(run_dir)
    name = f"ckpt-{iteration:05d}"
    tmp = root / f"{name}.tmp"
    with _interrupt_after_write():
        try:
            return _write(root, name, iteration, state, extra_writer)
        except BaseException as err:
            shutil.rmtree(tmp, ignore_errors=True)
            causes = list(_chain(err))
            if any(isinstance(e, KeyboardInterrupt) for e in causes):
                raise KeyboardInterrupt from None  # torch reports it as a RuntimeError of its writer
            failed = next((e for e in causes if isinstance(e, OSError)), None)
            if failed is None:
                raise
            previous = latest_checkpoint(run_dir)
            kept = f"{previous.name} is intact" if previous is not None else "there is no earlier checkpoint"
            raise CheckpointWriteError(
                f"cannot write checkpoint {name} in {root}: {failed.strerror or failed}; its files were removed and {kept}"
            ) from None


def _write(
    root: Path, name: str, iteration: int, state: dict[str, Any], extra_writer: Optional[Callable[[Path], None]]
) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    tmp = root / f"{name}.tmp"
    final = root / name
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    with open(tmp / STATE_FILE, "wb") as f:
        torch.save(state, f)
        f.flush()
        os.fsync(f.fileno())
    if extra_writer is not None:
        extra_writer(tmp)
    manifest = {p.relative_to(tmp).as_posix(): {"size": p.stat().st_size, "sha256": _digest(p)} for p in _files(tmp)}
    with open(tmp / MANIFEST_FILE, "w") as f:
        json.dump({"iteration": iteration, "files": manifest}, f, indent=1)
        f.flush()
        os.fsync(f.fileno())
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
    _fsync_dir(root)
    pointer_tmp = root / "LATEST.tmp"
    pointer_tmp.write_text(name + "\n")
    os.replace(pointer_tmp, root / "LATEST")
    _fsync_dir(root)
    for old in checkpoints(root.parent)[KEEP:]:
        shutil.rmtree(old, ignore_errors=True)
    return final


def load_checkpoint(path: Path) -> dict[str, Any]:
    return torch.load(Path(path) / STATE_FILE, map_location="cpu", weights_only=False)
