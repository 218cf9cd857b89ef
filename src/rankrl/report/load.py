"""Read results: run directories (config.json, summary.json, eval.csv) or CSVs in final_success.csv format.

One row per run: ``task, method, k, m, seed, final_success`` (+ ``sampling``,
the start protocol ``init_states, hand_init, eval_starts`` where known, and
whatever per-run numbers are known: teacher usage, label quality).  A run
directory's settings are read through :meth:`TrainConfig.load`, so a
``config.json`` older than a setting reads with the meaning it had when it ran.  K is kept
only for the listwise methods and M only for methods that ask a teacher, so a
CSV that writes ``k=2`` for BT-Pairwise or ``m=4`` for Oracle means the same
configuration as one that leaves them empty.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
import pandas as pd

from rankrl.config import EVAL_STARTS, HAND_INITS, INIT_STATES, TrainConfig
from rankrl.errors import ConfigError
from rankrl.feedback.sampling import SAMPLINGS
from rankrl.methods import METHODS
from rankrl.provenance import code_label
from rankrl.report.naming import method_rows
from rankrl.report.protocol import PROTOCOL_COLUMNS, protocol_of
from rankrl.run_names import config_key
from rankrl.task_names import short_name

RESULT_COLUMNS = ["task", "method", "k", "m", "seed", "final_success"]
"""The final_success.csv format (``sampling`` may follow, default ``uniform``; the start protocol
:data:`~rankrl.report.protocol.PROTOCOL_COLUMNS` may follow, default unknown)."""
CURVE_COLUMNS = ["task", "method", "k", "m", "seed", "env_step", "success_rate"]
"""The learning_curves.csv format (``success_rate_final``, success at the episode's end, may follow)."""
PROTOCOL_CHOICES = {"init_states": INIT_STATES, "hand_init": HAND_INITS, "eval_starts": EVAL_STARTS}
METRIC_COLUMNS = [
    "teacher_requests",
    "input_tokens",
    "output_tokens",
    "estimated_cost",
    "label_kendall_tau",
    "label_pairwise_accuracy",
    "label_top1_accuracy",
    "reward_kendall_tau",
    "env_steps",
    "training_trajectories",
    "training_successes",
    "first_training_success_step",
    "training_success_streak_from_step",
]
"""Per-run numbers read from summary.json when present (a CSV may carry them as extra columns)."""
SUCCESS_KEYS = ("final_success_rate", "final_success_rate_final")


@dataclass
class Results:
    """Everything the report is built from."""

    runs: pd.DataFrame
    """One row per finished run (RESULT_COLUMNS, ``sampling``, ``key``, metric columns if known)."""
    curves: Optional[pd.DataFrame] = None
    """One row per evaluation (CURVE_COLUMNS, ``sampling``, ``key``), or None when unknown."""
    unfinished: list[str] = field(default_factory=list)
    source: str = ""
    metric: Optional[str] = None
    """The summary.json field that ``final_success`` holds (:data:`SUCCESS_KEYS`); None for a CSV."""


def normalise(frame: pd.DataFrame, where: str) -> pd.DataFrame:
    """Check methods, samplings and numbers; drop K/M where a method has none; add ``key``."""
    frame = frame.copy()
    if "sampling" not in frame:
        frame["sampling"] = "uniform"
    frame["sampling"] = frame["sampling"].fillna("uniform").astype(str)
    for column in PROTOCOL_COLUMNS:
        if column not in frame:
            frame[column] = pd.NA
    frame["task"] = frame["task"].astype(str).map(short_name)
    frame["method"] = frame["method"].astype(str)
    for column, valid in (("method", METHODS), ("sampling", SAMPLINGS), *PROTOCOL_CHOICES.items()):
        bad = sorted(set(frame[column].dropna()) - set(valid))
        if bad:
            raise ConfigError(f"{where}: column {column}", bad[0], f"one of {list(valid)}")
    for column in ("k", "m", "seed"):
        frame[column] = pd.to_numeric(frame[column], errors="raise").astype("Int64")
    listwise = method_rows(frame, lambda spec: spec.listwise)
    queryless = ~method_rows(frame, lambda spec: spec.uses_teacher)
    frame.loc[~listwise, "k"] = pd.NA
    frame.loc[queryless, "m"] = pd.NA
    frame.loc[queryless, "sampling"] = "uniform"
    missing_k = listwise & frame["k"].isna()
    if missing_k.any():
        raise ConfigError(f"{where}: column k", None, "a K for every PL and BT-Kwise row")
    if frame["seed"].isna().any():
        raise ConfigError(f"{where}: column seed", None, "a seed on every row")
    frame["key"] = [
        config_key(me, None if pd.isna(k) else int(k), None if pd.isna(m) else int(m), s)
        for me, k, m, s in zip(frame["method"], frame["k"], frame["m"], frame["sampling"])
    ]
    return frame


def _check_unique(runs: pd.DataFrame, where: str) -> None:
    dup = runs.duplicated(subset=["task", "key", "seed"], keep=False)
    if dup.any():
        first = runs[dup].iloc[0]
        origin = f" ({', '.join(runs[dup]['run_dir'].astype(str).head(2))})" if "run_dir" in runs else ""
        raise ConfigError(
            f"{where}",
            f"{first['task']}/{first['key']}/seed{first['seed']}{origin}",
            "one result per task, configuration and seed",
        )


def _read_csv(path: Path, flag: str, columns: Sequence[str]) -> pd.DataFrame:
    """Read a CSV given with ``flag``, checking that it exists and has ``columns``."""
    if not path.is_file():
        raise ConfigError(flag, str(path), "an existing CSV file")
    frame = pd.read_csv(path)
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise ConfigError(f"{path.name}: columns", list(frame.columns), f"the columns {list(columns)} (missing {missing})")
    return frame


def read_results_csv(path: str | Path) -> pd.DataFrame:
    """A CSV in final_success.csv format (success as a fraction 0-1) -> normalised runs."""
    path = Path(path)
    frame = _read_csv(path, "--from-csv", RESULT_COLUMNS)
    frame["final_success"] = pd.to_numeric(frame["final_success"], errors="raise").astype(float)
    values = frame["final_success"]
    if values.isna().any() or (values < 0).any() or (values > 1).any():
        bad = values[values.isna() | (values < 0) | (values > 1)].iloc[0]
        raise ConfigError(f"{path.name}: column final_success", bad, "a fraction in [0, 1] on every row")
    runs = normalise(frame, path.name)
    _check_unique(runs, path.name)
    return runs


def read_curves_csv(path: str | Path) -> pd.DataFrame:
    path = Path(path)
    frame = _read_csv(path, "--curves-csv", CURVE_COLUMNS)
    if "success_rate_final" not in frame:
        frame["success_rate_final"] = np.nan
    return normalise(frame, path.name)


def _run_row(run_dir: Path, success_key: str) -> tuple[dict, pd.DataFrame]:
    config = TrainConfig.load(run_dir / "config.json")
    summary = json.loads((run_dir / "summary.json").read_text())
    loop = config.loop
    success = summary.get(success_key)
    row = {
        "task": config.env.task,
        "method": loop.method,
        "k": loop.k,
        "m": loop.m,
        "seed": loop.seed,
        "final_success": np.nan if success is None else float(success),
        "sampling": loop.sampling,
        **protocol_of(config),
        "code": code_label(summary.get("provenance")),
        "run_dir": str(run_dir),
    }
    for column in METRIC_COLUMNS:
        value = summary.get(column)
        row[column] = np.nan if value is None or isinstance(value, (dict, list)) else float(value)
    curve = pd.DataFrame(columns=["env_step", "success_rate", "success_rate_final"])
    eval_path = run_dir / "eval.csv"
    if eval_path.exists():
        curve = pd.read_csv(eval_path).reindex(columns=["env_step", "success_rate", "success_rate_final"])
    for column in ("task", "method", "k", "m", "seed", "sampling"):
        curve[column] = row[column]
    return row, curve


def _is_run_config(path: Path) -> bool:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and isinstance(data.get("env"), dict) and isinstance(data.get("loop"), dict)


def find_run_dirs(root: Path) -> list[Path]:
    """Directories under ``root`` holding a run's ``config.json``; nothing inside a run directory counts again."""
    candidates = sorted({p.parent for p in Path(root).rglob("config.json") if _is_run_config(p)},
                        key=lambda p: len(p.parts))
    runs: list[Path] = []
    for candidate in candidates:
        if not any(run in candidate.parents for run in runs):
            runs.append(candidate)
    return sorted(runs)


def load_run_dirs(root: str | Path, success_key: str = "final_success_rate") -> Results:
    """Every run under ``root`` (any depth): finished ones become rows, unfinished ones are listed."""
    if success_key not in SUCCESS_KEYS:
        raise ConfigError("--metric", success_key, f"one of {list(SUCCESS_KEYS)}")
    root = Path(root)
    if not root.is_dir():
        raise ConfigError("RUNS_DIR", str(root), "an existing directory of run directories")
    rows, curves, unfinished = [], [], []
    for run_dir in find_run_dirs(root):
        try:
            finished = json.loads((run_dir / "summary.json").read_text()).get("status") == "finished"
        except (OSError, ValueError):
            finished = False
        if not finished:
            unfinished.append(str(run_dir))
            continue
        row, curve = _run_row(run_dir, success_key)
        rows.append(row)
        curves.append(curve)
    if not rows:
        raise ConfigError("RUNS_DIR", str(root), "a directory holding finished runs (config.json + summary.json)")
    runs = normalise(pd.DataFrame(rows), str(root))
    _check_unique(runs, str(root))
    no_success = runs["final_success"].isna()
    if no_success.any():
        raise ConfigError(f"{runs.loc[no_success, 'run_dir'].iloc[0]}/summary.json", None, f"a number for {success_key}")
    curve_frame = normalise(pd.concat(curves, ignore_index=True), str(root)) if curves else None
    return Results(runs=runs, curves=curve_frame, unfinished=unfinished, source=str(root), metric=success_key)


def load_csv(path: str | Path, curves_csv: Optional[str | Path] = None) -> Results:
    runs = read_results_csv(path)
    curves = read_curves_csv(curves_csv) if curves_csv is not None else None
    return Results(runs=runs, curves=curves, source=str(path))
