"""Where a result came from: the code's git revision, the library versions and the machine.

A published run is only rerunnable when one knows which code produced it.  Every
run's ``summary.json`` therefore carries a ``provenance`` list, one entry per
distinct software state the run was trained under (a run resumed after a code
change has two), and ``rankrl bench`` prints the same machine description.
"""

from __future__ import annotations

import datetime as dt
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any, Optional

PACKAGES = ("rankrl", "torch", "numpy", "gymnasium", "metaworld", "mujoco")
"""The distributions whose versions decide a run's numbers."""

_SOURCE_DIR = Path(__file__).resolve().parent


def package_versions(packages: tuple[str, ...] = PACKAGES) -> dict[str, Optional[str]]:
    """Installed version of each distribution; None for one that is not installed."""
    from rankrl import __version__

    versions: dict[str, Optional[str]] = {}
    for name in packages:
        if name == "rankrl":  # the imported package, which need not be the installed one
            versions[name] = __version__
            continue
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def git_revision(path: Path = _SOURCE_DIR) -> Optional[dict[str, Any]]:
    """``{"commit": sha, "dirty": bool}`` of the checkout holding ``path``; None outside one.

    ``dirty`` is whether tracked files under ``path`` differ from the commit, so an
    edit to the package (not to a note beside it) marks the run as not rerunnable
    from the commit alone.
    """

    def git(*args: str) -> Optional[str]:
        try:
            done = subprocess.run(
                ["git", "-C", str(path), *args], capture_output=True, text=True, timeout=10, check=False
            )
        except (OSError, subprocess.TimeoutExpired):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if not commit:
        return None
    changed = git("status", "--porcelain", "--untracked-files=no", "--", ".")
    return {"commit": commit, "dirty": bool(changed)}


def machine_info() -> dict[str, Any]:
    """Python, platform, CPU count, torch's threads and CUDA device, MuJoCo's version."""
    import torch

    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
        "mujoco": package_versions(("mujoco",))["mujoco"],
    }


def provenance() -> dict[str, Any]:
    """This process's software state: git revision, package versions, Python, platform, time."""
    return {
        "git": git_revision(),
        "packages": package_versions(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "started": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
    }


def same_software(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two provenance entries describe the same code and libraries (times aside)."""
    keys = ("git", "packages", "python")
    return all(a.get(k) == b.get(k) for k in keys)


def extend_history(history: list[dict[str, Any]], current: dict[str, Any]) -> list[dict[str, Any]]:
    """``history`` with ``current`` appended unless the last entry already has its software."""
    if history and same_software(history[-1], current):
        return list(history)
    return [*history, current]


def code_label(history: Optional[list[dict[str, Any]]]) -> str:
    """The commits a run was trained at, short and in order: ``"3f2a9c1d0b7e"``, ``"3f2a9c1d0b7e+dirty -> 8e1f..."``.

    ``""`` for a run without provenance (written before it was recorded) and
    ``"unknown"`` for a stretch trained outside a git checkout.
    """
    labels: list[str] = []
    for entry in history or []:
        git = entry.get("git")
        label = "unknown" if not git else git["commit"][:12] + ("+dirty" if git.get("dirty") else "")
        if not labels or labels[-1] != label:
            labels.append(label)
    return " -> ".join(labels)
