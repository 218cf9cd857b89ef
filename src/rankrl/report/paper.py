"""The paper's published per-seed final success rates (``rankrl/data/paper_results.csv``) and a
side-by-side comparison with ours.

The data file transcribes the paper's appendix tables: the per-seed tables of the
three tasks (M = 4), the M = 1 ablation on Drawer Open, and the state-diverse
sampling tables (PL, K = 3).  Success is a fraction of the 20 evaluation episodes.

Only runs that start where the paper's episodes start are compared: the
``paper`` preset's ``env.init_states`` (``fixed``; docs/learning.md, section 1).
A run from Meta-World's ``mt1`` starts, or from fresh ``random`` ones, learns a
harder task than the paper's, and a difference from the paper's number would
measure the start, not the method.  An input that does not say where its runs
start (a CSV without ``init_states``) is compared as given.
"""

from __future__ import annotations

from importlib import resources

import numpy as np
import pandas as pd

from rankrl.config import paper_preset
from rankrl.report.load import read_results_csv
from rankrl.report.naming import task_sort_key
from rankrl.report.stats import mean_sem


PAPER_INIT_STATES = paper_preset().env.init_states
"""Where the paper's episodes start, as the ``paper`` preset reads the paper."""


def paper_results_path() -> str:
    return str(resources.files("rankrl") / "data" / "paper_results.csv")


def paper_results() -> pd.DataFrame:
    """The paper's runs in the normalised form of :func:`rankrl.report.load.read_results_csv`."""
    return read_results_csv(paper_results_path())


def sem_units(difference: float, sem_a: float, sem_b: float) -> float:
    """``difference`` over the SEM of a difference of two independent means, sqrt(sem_a² + sem_b²).

    A side with one seed has no SEM (NaN) and contributes 0; NaN when both are 0 or unknown.
    """
    a = 0.0 if np.isnan(sem_a) else float(sem_a)
    b = 0.0 if np.isnan(sem_b) else float(sem_b)
    combined = float(np.hypot(a, b))
    return difference / combined if combined > 0 else float("nan")


def _starts_elsewhere(runs: pd.DataFrame) -> pd.Series:
    """True for the runs known to start elsewhere than the paper's episodes."""
    if "init_states" not in runs:
        return pd.Series(False, index=runs.index)
    return runs["init_states"].notna() & (runs["init_states"] != PAPER_INIT_STATES)


def _paper_cells(paper: pd.DataFrame) -> dict[tuple[str, str], np.ndarray]:
    return {key: group["final_success"].to_numpy() for key, group in paper.groupby(["task", "key"])}


def not_comparable(runs: pd.DataFrame, paper: pd.DataFrame | None = None) -> pd.DataFrame:
    """The runs of a (task, configuration) the paper has that :func:`compare_with_paper` leaves out: they start elsewhere."""
    theirs = _paper_cells(paper_results() if paper is None else paper)
    in_paper = pd.Series([(t, k) in theirs for t, k in zip(runs["task"], runs["key"])], index=runs.index, dtype=bool)
    return runs[in_paper & _starts_elsewhere(runs)]


def compare_with_paper(runs: pd.DataFrame, paper: pd.DataFrame | None = None) -> pd.DataFrame:
    """Mean ± SEM of ours and the paper's for every (task, configuration) both have; empty if none.

    Runs that start elsewhere than the paper's episodes are left out (see the module
    docstring and :func:`not_comparable`).  ``difference`` is ours minus the paper's;
    ``difference_sem`` the same in SEM units (:func:`sem_units`): how many standard
    errors of the difference it spans.
    """
    theirs = _paper_cells(paper_results() if paper is None else paper)
    rows = []
    ours_groups = runs[~_starts_elsewhere(runs)].groupby(["task", "key"], sort=False)
    for (task, key), group in ours_groups:
        if (task, key) not in theirs:
            continue
        ours_mean, ours_sem = mean_sem(group["final_success"].to_numpy())
        paper_mean, paper_sem = mean_sem(theirs[(task, key)])
        rows.append({"task": task, "label": group["label"].iloc[0], "key": key, "order": group["order"].iloc[0],
                     "ours_n": len(group), "ours_mean": ours_mean, "ours_sem": ours_sem,
                     "paper_n": len(theirs[(task, key)]), "paper_mean": paper_mean, "paper_sem": paper_sem,
                     "difference": ours_mean - paper_mean,
                     "difference_sem": sem_units(ours_mean - paper_mean, ours_sem, paper_sem)})
    columns = ["task", "label", "key", "ours_n", "ours_mean", "ours_sem", "paper_n", "paper_mean", "paper_sem",
               "difference", "difference_sem"]
    if not rows:
        return pd.DataFrame(columns=columns)
    table = pd.DataFrame(rows)
    table["task_order"] = table["task"].map(task_sort_key)
    return table.sort_values(["task_order", "order"]).reset_index(drop=True)[columns]
