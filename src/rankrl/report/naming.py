"""Display names and the paper's ordering of methods, configurations and tasks."""

from __future__ import annotations

from typing import Callable, Optional

import pandas as pd

from rankrl.methods import METHOD_SPECS, METHODS, MethodSpec, method_spec

METHOD_NAMES = {method: spec.title for method, spec in METHOD_SPECS.items()}
METHOD_ORDER = METHODS
TASK_ORDER = ("drawer-open", "door-close", "button-press")
"""The paper's tasks first, in the paper's order; other tasks follow alphabetically."""


def method_rows(frame: pd.DataFrame, fact: Callable[[MethodSpec], bool]) -> pd.Series:
    """Which rows of ``frame`` hold a method with ``fact``: ``method_rows(runs, lambda spec: spec.listwise)``."""
    return frame["method"].map(lambda method: bool(fact(method_spec(method)))).astype(bool)


def task_title(task: str) -> str:
    """``drawer-open`` -> ``Drawer Open``."""
    return " ".join(word.capitalize() for word in task.split("-"))


def task_sort_key(task: str) -> tuple[int, str]:
    return (TASK_ORDER.index(task) if task in TASK_ORDER else len(TASK_ORDER), task)


def config_label(
    method: str, k: Optional[int] = None, m: Optional[int] = None, sampling: str = "uniform", base_m: Optional[int] = None
) -> str:
    """The display name of a configuration: ``PL (K=4)``, ``BT-Pairwise``, ``Oracle``, ``PL (K=3, M=1)``.

    Reports and the study both name configurations with it.

    Args:
        method: the method (its title and axes come from its table row).
        k: K, shown for the listwise methods.
        m: M, shown where it differs from ``base_m``.
        sampling: shown unless ``uniform``.
        base_m: the report's most common M (None: show any M given).
    """
    parts = []
    spec = method_spec(method)
    if spec.listwise and k is not None:
        parts.append(f"K={int(k)}")
    if spec.uses_teacher:
        if m is not None and m != base_m:
            parts.append(f"M={m}")
        if sampling != "uniform":
            parts.append(sampling)
    name = METHOD_NAMES[method]
    return f"{name} ({', '.join(parts)})" if parts else name


def config_sort_key(method: str, k: Optional[int], m: Optional[int], sampling: str, base: Optional[int]) -> tuple:
    """Paper order: the main configurations (base M, uniform sampling) first -- PL by K, BT-Kwise by K,
    BT-Pairwise, RL-VLM-F, Oracle -- then the variants (other M or sampling) in the same order."""
    variant = method_spec(method).uses_teacher and (m != base or sampling != "uniform")
    return (variant, METHOD_ORDER.index(method), k or 0, m or 0, sampling != "uniform", sampling)


def base_m(results: pd.DataFrame) -> Optional[int]:
    """The most common M among runs that ask a teacher (ties: the larger M)."""
    ms = results.loc[method_rows(results, lambda spec: spec.uses_teacher), "m"].dropna()
    if ms.empty:
        return None
    counts = ms.astype(int).value_counts()
    best = counts.max()
    return int(max(m for m, c in counts.items() if c == best))


def add_labels(results: pd.DataFrame, base: Optional[int] = None) -> pd.DataFrame:
    """Add ``label`` and ``order`` columns (one label per configuration, sortable in paper order)."""
    base = base_m(results) if base is None else base
    out = results.copy()
    rows = list(zip(out["method"], out["k"], out["m"], out["sampling"]))
    out["label"] = [config_label(me, _int(k), _int(m), s, base) for me, k, m, s in rows]
    out["order"] = [config_sort_key(me, _int(k), _int(m), s, base) for me, k, m, s in rows]
    return out


def _int(value: object) -> Optional[int]:
    return None if value is None or pd.isna(value) else int(value)  # type: ignore[arg-type]


def ordered_labels(results: pd.DataFrame) -> list[str]:
    """Labels of ``results`` (with ``label``/``order`` columns) in paper order."""
    pairs = {label: order for label, order in zip(results["label"], results["order"])}
    return sorted(pairs, key=lambda label: pairs[label])


def ordered_tasks(results: pd.DataFrame) -> list[str]:
    return sorted(results["task"].unique(), key=task_sort_key)
