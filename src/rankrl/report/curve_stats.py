"""Statistics of each run's learning curve, and their summaries per cell and across tasks.

Per run, from its evaluations (``eval.csv``, or ``--curves-csv``), for each measure of
:data:`MEASURES`:

* ``final``: success at the last evaluation (the paper's metric);
* ``last3``: the mean of the last three evaluations (NaN for a run with fewer);
* ``auc``: the area under the success curve, normalised to [0, 1]: the trapezoid
  integral of success over ``env_step`` from the first evaluation to the last,
  divided by (last step - first step) (NaN for a run with one evaluation).

Per (task, configuration) cell: mean ± SEM over seeds of each, and the IQM over seeds
of ``final`` and ``last3`` with a 95 % bootstrap interval (rliable; one stratum).
Across tasks, per configuration: the IQM of all runs of all tasks, with rliable's
stratified bootstrap (each task a stratum).  A statistic that one run of a cell (or of a
configuration) lacks is left empty for the cell (or the configuration) rather than
computed on the others.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd

from rankrl.report.naming import ordered_labels, ordered_tasks
from rankrl.report.stats import aggregate_with_ci, mean_sem
from rankrl.report.summaries import scores_by_task

MEASURES = {"any": "success_rate", "end": "success_rate_final"}
"""Success at any step of an episode (Meta-World's flag; the paper's measure) and at its last step."""
MEASURE_TITLES = {"any": "success at any step", "end": "success at the episode's end"}
STATISTICS = ("final", "last3", "auc")
IQM_STATISTICS = ("final", "last3")
"""The statistics that also get an IQM with a bootstrap interval."""
LAST_N = 3
RUN_KEYS = ["task", "key", "seed"]


def normalised_auc(steps: Sequence[float], values: Sequence[float]) -> float:
    """Trapezoid area under ``values`` over ``steps`` (ascending), divided by the step range; NaN below 2 points."""
    x, y = np.asarray(steps, dtype=float), np.asarray(values, dtype=float)
    if x.size < 2:
        return float("nan")
    return float(np.sum((y[1:] + y[:-1]) / 2 * np.diff(x)) / (x[-1] - x[0]))


def last_mean(values: Sequence[float], n: int = LAST_N) -> float:
    """Mean of the last ``n`` values; NaN when there are fewer."""
    y = np.asarray(values, dtype=float)
    return float(y[-n:].mean()) if y.size >= n else float("nan")


def is_binary(values: Sequence[float]) -> bool:
    """Whether every value is exactly 0 or 1 (an evaluation that is one outcome, not a rate); False if none."""
    y = np.asarray(values, dtype=float)
    return bool(y.size) and bool(np.isin(y, (0.0, 1.0)).all())


def column(statistic: str, measure: str) -> str:
    """The per-run column of ``statistic`` under ``measure``: ``final_any``, ``auc_end``, ..."""
    return f"{statistic}_{measure}"


RUN_STAT_COLUMNS = ["evaluations", "last_step"] + [column(s, m) for m in MEASURES for s in STATISTICS] + [
    f"binary_{m}" for m in MEASURES]
"""The columns :func:`run_curve_stats` adds to each run."""


def _one_run(curve: pd.DataFrame) -> dict[str, object]:
    curve = curve.sort_values("env_step")
    steps = curve["env_step"].to_numpy(dtype=float)
    row: dict[str, object] = {"evaluations": len(curve), "last_step": int(steps[-1])}
    for measure, source in MEASURES.items():
        values = curve[source].to_numpy(dtype=float)
        known = not np.isnan(values).any()
        row[column("final", measure)] = float(values[-1]) if known else np.nan
        row[column("last3", measure)] = last_mean(values) if known else np.nan
        row[column("auc", measure)] = normalised_auc(steps, values) if known else np.nan
        row[f"binary_{measure}"] = known and is_binary(values)
    return row


def run_curve_stats(curves: pd.DataFrame) -> pd.DataFrame:
    """One row per run (``task, key, seed``) with :data:`RUN_STAT_COLUMNS`; runs without evaluations are absent."""
    curves = curves.dropna(subset=["env_step"])
    rows = [{**dict(zip(RUN_KEYS, keys)), **_one_run(group)} for keys, group in curves.groupby(RUN_KEYS, sort=False)]
    return pd.DataFrame(rows, columns=RUN_KEYS + RUN_STAT_COLUMNS)


def _interval(strata: list[np.ndarray], reps: int, seed: int) -> tuple[float, float, float]:
    """IQM and its bootstrap interval over ``strata`` (NaN if any value is unknown)."""
    if any(np.isnan(values).any() for values in strata):
        return np.nan, np.nan, np.nan
    interval = aggregate_with_ci(strata, "iqm", reps, seed)
    return interval.point, interval.low, interval.high


def cell_table(runs: pd.DataFrame, reps: int, seed: int) -> pd.DataFrame:
    """Per (task, configuration): n, the last evaluation's steps, mean ± SEM of every statistic, IQM [CI] of some.

    ``runs`` carries ``label``/``order`` and :data:`RUN_STAT_COLUMNS`.
    """
    rows = []
    for task in ordered_tasks(runs):
        for label in ordered_labels(runs):
            here = runs[(runs["task"] == task) & (runs["label"] == label)]
            if here.empty:
                continue
            row: dict[str, object] = {"task": task, "label": label, "n": len(here),
                                      "last_step_min": here["last_step"].min(), "last_step_max": here["last_step"].max()}
            for measure in MEASURES:
                row[f"binary_{measure}"] = bool(here[f"binary_{measure}"].all())
                for statistic in STATISTICS:
                    name = column(statistic, measure)
                    row[f"{name}_mean"], row[f"{name}_sem"] = mean_sem(here[name].to_numpy(dtype=float))
                for statistic in IQM_STATISTICS:
                    name = column(statistic, measure)
                    values = [here[name].to_numpy(dtype=float)]
                    row[f"{name}_iqm"], row[f"{name}_iqm_low"], row[f"{name}_iqm_high"] = _interval(values, reps, seed)
            rows.append(row)
    return pd.DataFrame(rows)


def across_tasks_table(runs: pd.DataFrame, reps: int, seed: int) -> pd.DataFrame:
    """Per configuration: tasks, runs, and the IQM [stratified-bootstrap CI] over all runs of all tasks."""
    rows = []
    for label in ordered_labels(runs):
        here = runs[runs["label"] == label]
        row: dict[str, object] = {"label": label, "tasks": here["task"].nunique(), "runs": len(here)}
        for measure in MEASURES:
            row[f"binary_{measure}"] = bool(here[f"binary_{measure}"].all())
            for statistic in IQM_STATISTICS:
                name = column(statistic, measure)
                strata = scores_by_task(runs, label, name)
                row[f"{name}_iqm"], row[f"{name}_iqm_low"], row[f"{name}_iqm_high"] = _interval(strata, reps, seed)
        rows.append(row)
    return pd.DataFrame(rows)
