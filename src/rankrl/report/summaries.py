"""Per-configuration summaries behind the report's tables: aggregates, teacher cost, label quality."""

from __future__ import annotations

import numpy as np
import pandas as pd

from rankrl.report.naming import METHOD_NAMES, method_rows, ordered_labels, ordered_tasks
from rankrl.report.paper import PAPER_STATED_CALLS, paper_calls
from rankrl.report.stats import aggregate_with_ci, mean_sem


def scores_by_task(runs: pd.DataFrame, label: str, column: str = "final_success") -> list[np.ndarray]:
    """``column`` (default: final success) of one configuration's runs, one array per task (the strata of the bootstrap)."""
    here = runs[runs["label"] == label]
    return [group[column].to_numpy(dtype=float) for _, group in here.groupby("task")]


def aggregates_table(runs: pd.DataFrame, reps: int, seed: int) -> pd.DataFrame:
    """IQM and mean over all runs of all tasks per configuration, with stratified-bootstrap 95 % CIs."""
    rows = []
    for label in ordered_labels(runs):
        scores = scores_by_task(runs, label)
        iqm = aggregate_with_ci(scores, "iqm", reps, seed)
        mean = aggregate_with_ci(scores, "mean", reps, seed)
        rows.append({"label": label, "tasks": len(scores), "runs": int(sum(s.size for s in scores)),
                     "iqm": iqm.point, "iqm_low": iqm.low, "iqm_high": iqm.high,
                     "mean": mean.point, "mean_low": mean.low, "mean_high": mean.high})
    return pd.DataFrame(rows)


def profile_groups(runs: pd.DataFrame) -> dict[str, list[str]]:
    """Performance-profile panels: PL, BT-Kwise, the pairwise baselines; Oracle as the dashed reference."""
    by_method = {m: [lb for lb in ordered_labels(runs) if lb in set(runs.loc[runs["method"] == m, "label"])]
                 for m in METHOD_NAMES}
    return {"PL": by_method["pl"], "BT-Kwise": by_method["bt-kwise"],
            "pairwise baselines": by_method["bt-pairwise"] + by_method["rl-vlm-f"], "reference": by_method["oracle"]}


def has_metric(runs: pd.DataFrame, column: str) -> bool:
    """Whether any run that asks a teacher has a value for ``column``."""
    return column in runs and runs.loc[method_rows(runs, lambda spec: spec.uses_teacher), column].notna().any()


def cost_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Teacher usage per configuration over all its runs: mean ± SEM per run, totals, success per call."""
    rows = []
    for label in ordered_labels(runs):
        here = runs[runs["label"] == label]
        row: dict[str, object] = {"label": label, "runs": len(here)}
        for column, name in (("teacher_requests", "requests"), ("input_tokens", "input_tokens"),
                             ("output_tokens", "output_tokens"), ("estimated_cost", "cost")):
            values = here[column].fillna(0.0).to_numpy() if column in here else np.zeros(len(here))
            row[name], row[f"{name}_sem"] = mean_sem(values)
            row[f"{name}_total"] = float(values.sum())
        row["success"] = float(here["final_success"].mean())
        row["success_per_1k_requests"] = 1000 * row["success"] / row["requests"] if row["requests"] else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


def calls_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Teacher calls per run of each configuration that asks a teacher, beside the paper's.

    ``calls_min``, ``calls_max``: the fewest and most ``teacher_requests`` of its runs; ``paper``: the
    calls of one run under the paper's protocol (:func:`rankrl.report.paper.paper_calls`);
    ``paper_stated``: the count the paper states for the configuration, where it states one.
    """
    rows = []
    asked = runs[method_rows(runs, lambda spec: spec.uses_teacher)]
    for label in ordered_labels(asked):
        here = asked[asked["label"] == label]
        first = here.iloc[0]
        k = None if pd.isna(first["k"]) else int(first["k"])
        calls = here["teacher_requests"].dropna() if "teacher_requests" in here else pd.Series(dtype=float)
        rows.append({"label": label, "key": first["key"], "runs": len(here),
                     "calls_min": calls.min() if len(calls) else np.nan,
                     "calls_max": calls.max() if len(calls) else np.nan,
                     "paper": paper_calls(first["method"], k, int(first["m"])),
                     "paper_stated": PAPER_STATED_CALLS.get(first["key"], np.nan)})
    return pd.DataFrame(rows, columns=["label", "key", "runs", "calls_min", "calls_max", "paper", "paper_stated"])


def quality_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Teacher agreement with ground truth per task and configuration (mean ± SEM across seeds)."""
    rows = []
    asked = runs[method_rows(runs, lambda spec: spec.uses_teacher)]
    for task in ordered_tasks(asked):
        for label in ordered_labels(asked):
            here = asked[(asked["task"] == task) & (asked["label"] == label)]
            if here.empty:
                continue
            first = here.iloc[0]
            row: dict[str, object] = {"task": task, "label": label, "method": first["method"], "k": first["k"],
                                      "m": first["m"], "n": len(here)}
            for column in ("label_pairwise_accuracy", "label_kendall_tau", "label_top1_accuracy", "reward_kendall_tau"):
                values = here[column].dropna().to_numpy() if column in here else np.array([])
                row[column], row[f"{column}_sem"] = mean_sem(values)
            rows.append(row)
    return pd.DataFrame(rows)
