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
manifest (cut short by a power loss or a full disk) is never loaded:
:func:`resume_point` falls back to the previous one and says so.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import Any, Callable, Optional

import torch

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
        # Written before manifests existed (rankrl 0.1's checkpoints were complete once renamed).
        return None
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
    for old in checkpoints(run_dir)[KEEP:]:
        shutil.rmtree(old, ignore_errors=True)
    return final


def load_checkpoint(path: Path) -> dict[str, Any]:
    return torch.load(Path(path) / STATE_FILE, map_location="cpu", weights_only=False)
