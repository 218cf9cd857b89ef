"""The study's statistics: per-seed means, t intervals over seeds, and the numbers behind the three questions.

Seeds are the unit of replication.  Each seed's cells are independent draws
of labels and initial weights, so a quantity pooled over tasks, teachers or
budgets is first averaged within each seed, and its 95 % interval is the t
interval of those per-seed values (``mean ± t(0.975, n - 1) · SEM``, with
:func:`rankrl.report.stats.mean_sem`).  Differences between methods are
paired by seed: PL and BT-Kwise at the same K learn from the same rankings,
and every method of a seed sees the same frames per query size.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import pandas as pd
from scipy.stats import t as student_t

from rankrl.report.naming import config_label
from rankrl.report.stats import Interval, mean_sem
from rankrl.study.grid import PAIRWISE, StudyGrid

CONFIDENCE = 0.95
CELL_AXES = ("task", "input", "teacher", "seed")


def seed_interval(values: Sequence[float] | np.ndarray, confidence: float = CONFIDENCE) -> Interval:
    """Mean of per-seed values with its t interval (bounds NaN for fewer than 2 finite values)."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    mean, sem = mean_sem(x)
    if x.size < 2 or not np.isfinite(sem):
        return Interval(mean, float("nan"), float("nan"))
    half = float(student_t.ppf(0.5 + confidence / 2, x.size - 1)) * sem
    return Interval(mean, mean - half, mean + half)


def grid_rows(results: pd.DataFrame, grid: StudyGrid) -> pd.DataFrame:
    """The rows of ``results`` that belong to ``grid`` (a study directory may hold cells of other grids)."""
    keys = pd.DataFrame(grid.cell_keys(), columns=["task", "input", "method", "k", "teacher", "seed", "queries"])
    return results.merge(keys, on=list(keys.columns), how="inner")


def summarise(frame: pd.DataFrame, by: Sequence[str], value: str) -> pd.DataFrame:
    """Average ``value`` within each (``by``, seed), then one interval per ``by`` group: columns by + mean, low, high, seeds.

    Args:
        frame: result rows with a ``seed`` column.
        by: the columns that define a group.
        value: the column to average.
    """
    per_seed = frame.groupby([*by, "seed"], dropna=False)[value].mean().reset_index()
    rows = []
    for key, group in per_seed.groupby(list(by), dropna=False, sort=False):
        interval = seed_interval(group[value].to_numpy())
        key = key if isinstance(key, tuple) else (key,)
        rows.append({**dict(zip(by, key)), "mean": interval.point, "low": interval.low, "high": interval.high,
                     "seeds": int(group[value].notna().sum())})
    return pd.DataFrame(rows, columns=[*by, "mean", "low", "high", "seeds"])


def quality_by_budget(results: pd.DataFrame, metric: str, by: Sequence[str] = ("input",)) -> pd.DataFrame:
    """``metric`` per configuration and frames budget (ladder cells only), pooled over what ``by`` leaves out.

    Args:
        results: the study's rows.
        metric: the column to summarise.
        by: further grouping columns.
    """
    ladder = results[results["budget_frames"].notna()]
    out = summarise(ladder, [*by, "method", "k", "budget_frames"], metric)
    out["budget_frames"] = out["budget_frames"].astype(int)
    return out


def curves(results: pd.DataFrame, metric: str, by: Sequence[str] = ("input",)) -> pd.DataFrame:
    """``metric`` per configuration and query count (every cell), with that cell's frames and cost.

    Args:
        results: the study's rows.
        metric: the column to summarise.
        by: further grouping columns.
    """
    out = summarise(results, [*by, "method", "k", "queries"], metric)
    axes = results.groupby([*by, "method", "k", "queries"])[["frames_shown", "cost_usd"]].mean().reset_index()
    return out.merge(axes, on=[*by, "method", "k", "queries"])


# --------------------------------------------------------------------------- question 1


def pl_minus_pairwise(results: pd.DataFrame, metric: str, at: str, by: Sequence[str] = ("input",)) -> pd.DataFrame:
    """PL(K) − BT-Pairwise per K, at an equal number of ``queries`` or of ``frames`` shown.

    Each PL cell is paired with the BT-Pairwise cell of the same task, input,
    teacher and seed that has as many queries (``at="queries"``) or the same
    frames budget (``at="frames"``); differences are pooled as in :func:`summarise`.

    Args:
        results: the study's rows.
        metric: the column compared.
        at: pair cells with equal ``"queries"`` or equal ``"frames"``.
        by: further grouping columns.
    """
    match = {"queries": "queries", "frames": "budget_frames"}[at]
    pl = results[results["method"] == "pl"]
    pairwise = results[results["method"] == PAIRWISE]
    if at == "frames":
        pl, pairwise = pl[pl["budget_frames"].notna()], pairwise[pairwise["budget_frames"].notna()]
    paired = pl.merge(pairwise[[*CELL_AXES, match, metric]], on=[*CELL_AXES, match], suffixes=("", "_pairwise"))
    paired["diff"] = paired[metric] - paired[f"{metric}_pairwise"]
    return summarise(paired, [*by, "k"], "diff")


def first_k_ahead(table: pd.DataFrame) -> Optional[int]:
    """The smallest K >= 3 from which every larger K's interval lies above 0 (None when there is none)."""
    rows = table[table["k"] >= 3].sort_values("k")
    ahead = list((rows["low"] > 0).to_numpy())
    ks = list(rows["k"].astype(int))
    for i in range(len(ks)):
        if all(ahead[i:]):
            return ks[i]
    return None


# --------------------------------------------------------------------------- question 2


def pl_minus_kwise(
    results: pd.DataFrame, metric: str, by: Sequence[str] = ("input", "teacher")
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """PL(K) − BT-Kwise(K) at the same K and budget (so on the same rankings).

    Args:
        results: the study's rows.
        metric: the column compared.
        by: further grouping columns.

    Returns:
        ``(summary, paired)``: the gap per ``by`` and K with its interval, and
        every paired cell with its ``diff`` (for :func:`gap_slope`).
    """
    pl = results[results["method"] == "pl"]
    kwise = results[results["method"] == "bt-kwise"]
    paired = pl.merge(kwise[[*CELL_AXES, "k", "queries", metric]], on=[*CELL_AXES, "k", "queries"],
                      suffixes=("", "_kwise"))
    paired["diff"] = paired[metric] - paired[f"{metric}_kwise"]
    return summarise(paired, [*by, "k"], "diff"), paired


def gap_slope(paired: pd.DataFrame, by: Sequence[str]) -> pd.DataFrame:
    """Least-squares slope of the PL − BT-Kwise gap against K, per seed, then its interval per ``by`` group."""
    per_seed = paired.groupby([*by, "seed", "k"], dropna=False)["diff"].mean().reset_index()
    slopes = []
    for key, group in per_seed.groupby([*by, "seed"], dropna=False):
        if group["k"].nunique() >= 2:
            slope = float(np.polyfit(group["k"].to_numpy(float), group["diff"].to_numpy(float), 1)[0])
            slopes.append({**dict(zip([*by, "seed"], key if isinstance(key, tuple) else (key,))), "slope": slope})
    return summarise(pd.DataFrame(slopes, columns=[*by, "seed", "slope"]), list(by), "slope")


def teacher_noise(results: pd.DataFrame) -> pd.DataFrame:
    """Per teacher: the answered share of queries and the agreement of its answers with the true order, per K."""
    frame = results.assign(answered=results["labels"] / results["queries"])
    top = frame.loc[frame.groupby(["task", "input", "method", "k", "teacher", "seed"])["queries"].idxmax()]
    return top.groupby(["teacher", "k"])[["answered", "label_accuracy"]].mean().reset_index()


# --------------------------------------------------------------------------- question 3


@dataclass
class BestConfig:
    """The best configuration of one (input, teacher, frames budget) and those not distinguishable from it."""

    input: str
    teacher: str
    budget_frames: int
    best: str
    best_mean: float
    best_pl_k: int
    best_pl_mean: float
    tied: list[str]


def best_configs(results: pd.DataFrame, metric: str) -> list[BestConfig]:
    """For each input, teacher and frames budget: the configuration with the highest mean ``metric``.

    ``tied`` lists the other configurations whose paired per-seed difference
    to the best has a 95 % interval that reaches 0.
    """
    ladder = results[results["budget_frames"].notna()].copy()
    ladder["config"] = [config_label(m, k) for m, k in zip(ladder["method"], ladder["k"])]
    per_seed = ladder.groupby(["input", "teacher", "budget_frames", "config", "method", "k", "seed"])[metric].mean()
    per_seed = per_seed.reset_index()
    out = []
    for (input_kind, teacher, budget), group in per_seed.groupby(["input", "teacher", "budget_frames"], sort=False):
        means = group.groupby("config")[metric].mean()
        best = str(means.idxmax())
        table = group.pivot_table(index="seed", columns="config", values=metric)
        tied = []
        for config in means.index:
            if config == best:
                continue
            interval = seed_interval((table[best] - table[config]).to_numpy())
            if not interval.low > 0:
                tied.append(str(config))
        pl = group[group["method"] == "pl"].groupby("k")[metric].mean()
        out.append(BestConfig(str(input_kind), str(teacher), int(budget), best, float(means[best]),
                              int(pl.idxmax()) if len(pl) else 0, float(pl.max()) if len(pl) else float("nan"),
                              sorted(tied, key=lambda c: -means[c])))
    return out
