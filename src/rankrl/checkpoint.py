"""Atomic checkpoints: a kill at any moment leaves the previous checkpoint intact.

Layout::

    checkpoints/
      ckpt-00040/          a complete checkpoint (state.pt + the preference dataset)
      LATEST               the name of the newest complete checkpoint

A checkpoint is written into ``ckpt-NNNNN.tmp/``, renamed into place, and only
then does ``LATEST`` (replaced atomically with ``os.replace``) point at it.
Older checkpoints are removed after the pointer moved.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any, Callable, Optional

import torch

STATE_FILE = "state.pt"


def checkpoint_dir(run_dir: Path) -> Path:
    return Path(run_dir) / "checkpoints"


def latest_checkpoint(run_dir: Path) -> Optional[Path]:
    """The newest complete checkpoint of ``run_dir``, or None."""
    root = checkpoint_dir(run_dir)
    pointer = root / "LATEST"
    if not pointer.exists():
        return None
    path = root / pointer.read_text().strip()
    return path if (path / STATE_FILE).exists() else None


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def save_checkpoint(
    run_dir: Path,
    iteration: int,
    state: dict[str, Any],
    extra_writer: Optional[Callable[[Path], None]] = None,
) -> Path:
    """Write ``state`` (torch-serialisable) and whatever ``extra_writer(dir)`` writes, atomically."""
    root = checkpoint_dir(run_dir)
    root.mkdir(parents=True, exist_ok=True)
    name = f"ckpt-{iteration:05d}"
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
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
    _fsync_dir(root)
    pointer_tmp = root / "LATEST.tmp"
    pointer_tmp.write_text(name + "\n")
    os.replace(pointer_tmp, root / "LATEST")
    _fsync_dir(root)
    for old in root.iterdir():
        if old.is_dir() and old.name != name:
            shutil.rmtree(old, ignore_errors=True)
    return final


def load_checkpoint(path: Path) -> dict[str, Any]:
    return torch.load(Path(path) / STATE_FILE, map_location="cpu", weights_only=False)
