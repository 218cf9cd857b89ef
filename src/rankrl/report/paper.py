"""The paper's published per-seed final success rates (``rankrl/data/paper_results.csv``) and a
side-by-side comparison with ours.

The data file transcribes the paper's appendix tables: the per-seed tables of the
three tasks (M = 4), the M = 1 ablation on Drawer Open, and the state-diverse
sampling tables (PL, K = 3).  Success is a fraction of the 20 evaluation episodes.

Only runs whose start protocol is the ``paper`` preset's are compared, and never
single-start results (:mod:`rankrl.report.protocol`): a run from other starts learns
another task than the paper's, and a difference from the paper's number would
measure the start, not the method.  The comparison is Welch's t-test of our per-seed
final success against the paper's per-seed values.
"""

from __future__ import annotations

from importlib import resources
from typing import Optional

import numpy as np
import pandas as pd

from rankrl.config import apply_overrides, paper_preset
from rankrl.report.load import read_results_csv
from rankrl.report.naming import task_sort_key
from rankrl.report.protocol import comparable_with_paper, single_start
from rankrl.report.stats import holm, mean_sem, welch_ttest

COMPARISON_COLUMNS = ["task", "label", "key", "ours_n", "ours_mean", "ours_sem", "paper_n", "paper_mean", "paper_sem",
                      "difference", "t", "df", "p", "p_holm", "undefined"]
"""The paper_comparison table: ``difference`` is ours minus the paper's; t, df and p are Welch's
(``undefined`` says why where they are NaN); ``p_holm`` is Holm's adjustment over the table's tests."""


PAPER_STATED_CALLS = {"pl-k3-m1": 182, "bt-pairwise-m4": 728, "rl-vlm-f-m4": 1456}
"""The teacher calls per run that the paper states, by configuration key (Results, "Effects of Feedback
Budget": PL with M = 1 "required only 182 VLM calls, compared with 728 for BT-Pairwise and 1,456 for
RL-VLM-F"; both at M = 4)."""


def paper_calls(method: str, k: Optional[int], m: int) -> int:
    """Teacher calls of one run of a configuration under the paper's protocol: its feedback iterations
    (200 of 500 steps, 18 of them warm-up: 182) x M x calls per query, as the sweep's estimate counts them
    for the ``paper`` preset (:func:`rankrl.sweep.estimate.estimate_run`)."""
    from rankrl.sweep.estimate import estimate_run

    overrides: dict[str, object] = {"loop.method": method, "loop.m": m, **({"loop.k": k} if k is not None else {})}
    return estimate_run(apply_overrides(paper_preset(), overrides)).requests


def paper_results_path() -> str:
    return str(resources.files("rankrl") / "data" / "paper_results.csv")


def paper_results() -> pd.DataFrame:
    """The paper's runs in the normalised form of :func:`rankrl.report.load.read_results_csv`."""
    return read_results_csv(paper_results_path())


def _paper_cells(paper: pd.DataFrame) -> dict[tuple[str, str], np.ndarray]:
    return {key: group["final_success"].to_numpy() for key, group in paper.groupby(["task", "key"])}


def not_comparable(runs: pd.DataFrame, paper: pd.DataFrame | None = None) -> pd.DataFrame:
    """The runs of a (task, configuration) the paper has that :func:`compare_with_paper` leaves out.

    ``reason`` says why: ``single-start`` (evaluated from its one training start) or
    ``other starts`` (a start protocol other than the ``paper`` preset's).
    """
    theirs = _paper_cells(paper_results() if paper is None else paper)
    in_paper = pd.Series([(t, k) in theirs for t, k in zip(runs["task"], runs["key"])], index=runs.index, dtype=bool)
    left_out = runs[in_paper & ~comparable_with_paper(runs)].copy()
    left_out["reason"] = np.where(single_start(left_out), "single-start", "other starts")
    return left_out


def compare_with_paper(runs: pd.DataFrame, paper: pd.DataFrame | None = None) -> pd.DataFrame:
    """Ours against the paper's for every (task, configuration) both have (:data:`COMPARISON_COLUMNS`); empty if none.

    Ours are the comparable runs only (see the module docstring and :func:`not_comparable`).
    Per cell: both sides' n and mean ± SEM over seeds, and Welch's two-sided t-test of our
    per-seed final success against the paper's (:func:`rankrl.report.stats.welch_ttest`).
    """
    theirs = _paper_cells(paper_results() if paper is None else paper)
    rows = []
    for (task, key), group in runs[comparable_with_paper(runs)].groupby(["task", "key"], sort=False):
        if (task, key) not in theirs:
            continue
        ours, paper_values = group["final_success"].to_numpy(dtype=float), theirs[(task, key)]
        test = welch_ttest(ours, paper_values)
        ours_mean, ours_sem = mean_sem(ours)
        paper_mean, paper_sem = mean_sem(paper_values)
        rows.append({"task": task, "label": group["label"].iloc[0], "key": key, "order": group["order"].iloc[0],
                     "ours_n": test.n_a, "ours_mean": ours_mean, "ours_sem": ours_sem,
                     "paper_n": test.n_b, "paper_mean": paper_mean, "paper_sem": paper_sem,
                     "difference": test.mean_diff, "t": test.t, "df": test.df, "p": test.p, "undefined": test.undefined})
    if not rows:
        return pd.DataFrame(columns=COMPARISON_COLUMNS)
    table = pd.DataFrame(rows)
    table["p_holm"] = holm(table["p"].to_numpy())
    table["task_order"] = table["task"].map(task_sort_key)
    return table.sort_values(["task_order", "order"]).reset_index(drop=True)[COMPARISON_COLUMNS]
