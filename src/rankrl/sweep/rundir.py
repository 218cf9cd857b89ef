"""The state of one run directory, as a sweep sees it: new, resumable or finished.

A run is *finished* when ``summary.json`` says ``"status": "finished"``; it is
*resumable* when it holds a complete checkpoint (:func:`rankrl.checkpoint.latest_checkpoint`);
otherwise it is *new*.  Before a
run starts its ``config.json`` is written; on a rerun the stored one must match
the sweep's, so a changed sweep file never silently resumes a different run.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any, Literal

from rankrl.config import ConfigError, TrainConfig, validate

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
    summary = read_summary(run_dir)
    if summary is not None and summary.get("status") == "finished":
        return "finished"
    return "resumable" if has_checkpoint(run_dir) else "new"


def _comparable(cfg: TrainConfig) -> dict[str, Any]:
    data = json.loads(json.dumps(validate(copy.deepcopy(cfg)).to_dict()))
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


def prepare_run_dir(run_dir: Path, cfg: TrainConfig) -> RunState:
    """Create the run directory and its ``config.json`` (or check the existing one); return its state.

    Raises :class:`ConfigError` when the directory holds a run with a different configuration.
    """
    run_dir = Path(run_dir)
    path = run_dir / CONFIG_FILE
    if path.exists():
        diffs = config_differences(TrainConfig.load(path), cfg)
        if diffs:
            shown = "; ".join(diffs[:5]) + (f"; ... ({len(diffs)} fields)" if len(diffs) > 5 else "")
            raise ConfigError(
                f"run directory {run_dir}",
                shown,
                "the configuration it was started with: use another --out, or delete that run directory",
            )
    else:
        run_dir.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".json.tmp")
        cfg.save(tmp)
        tmp.replace(path)
    return run_state(run_dir)
