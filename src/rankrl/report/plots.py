"""PNG figures (matplotlib's Agg canvas through ``Figure``; pyplot's global state is never touched)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from rankrl.report.naming import task_sort_key, task_title

DPI = 150
PAPER_STEPS = 100_000
"""Every run of the paper's tables lasted 100,000 environment steps."""


def colors_for(labels: Sequence[str]) -> dict[str, tuple]:
    """One stable colour per configuration label (tab10, then tab20 for larger sets)."""
    cmap = colormaps["tab10" if len(labels) <= 10 else "tab20"]
    return {label: cmap(i % cmap.N) for i, label in enumerate(labels)}


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    return path


def learning_curves(
    curves: pd.DataFrame,
    labels: Sequence[str],
    tasks: Sequence[str],
    path: Path,
    paper_marks: Optional[dict[tuple[str, str], tuple[float, float]]] = None,
) -> Path:
    """Success rate against environment steps: mean ± SEM band across seeds, one panel per task.

    ``paper_marks[(task, label)] = (mean, sem)`` (fractions) draws the paper's final success for
    that configuration as a star with an error bar at the paper's last step (100,000).
    """
    colors = colors_for(labels)
    fig = Figure(figsize=(4.2 * len(tasks), 3.6))
    axes = fig.subplots(1, len(tasks), squeeze=False)[0]
    stats = (curves.groupby(["task", "label", "env_step"])["success_rate"]
             .agg(["mean", "std", "count"]).reset_index())
    stats["sem"] = (stats["std"] / np.sqrt(stats["count"])).fillna(0.0)
    handles: dict[str, object] = {}
    for ax, task in zip(axes, tasks):
        for i, label in enumerate(labels):
            line = stats[(stats["task"] == task) & (stats["label"] == label)].sort_values("env_step")
            if line.empty:
                continue
            x, y, e = line["env_step"].to_numpy(), 100 * line["mean"].to_numpy(), 100 * line["sem"].to_numpy()
            (handle,) = ax.plot(x, y, color=colors[label], lw=1.6, marker="o", ms=2.5)
            ax.fill_between(x, y - e, y + e, color=colors[label], alpha=0.18, lw=0)
            handles[label] = handle
            if paper_marks and (task, label) in paper_marks:
                mean, sem = paper_marks[(task, label)]
                nudge = (i - (len(labels) - 1) / 2) * 0.02 * PAPER_STEPS  # stars of equal value stay apart
                ax.errorbar([PAPER_STEPS + nudge], [100 * mean], yerr=[0 if np.isnan(sem) else 100 * sem], color=colors[label],
                            marker="*", ms=11, mec="black", mew=0.6, capsize=3, lw=0, elinewidth=1.2, zorder=4)
                handles["paper's final success"] = Line2D([], [], marker="*", color="0.6", mec="black", ls="", ms=11)
        ax.set_title(task_title(task))
        ax.set_xlabel("environment steps")
        ax.set_ylim(-3, 103)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate (%)")
    shown = [lb for lb in [*labels, "paper's final success"] if lb in handles]
    axes[-1].legend([handles[lb] for lb in shown], shown, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                    fontsize=8, frameon=False)
    return _save(fig, path)


def final_success_bars(runs: pd.DataFrame, labels: Sequence[str], tasks: Sequence[str], path: Path) -> Path:
    """Mean ± SEM final success per configuration (bars) with each seed as a dot, one panel per task."""
    colors = colors_for(labels)
    fig = Figure(figsize=(4.2 * len(tasks), 3.8))
    axes = fig.subplots(1, len(tasks), squeeze=False)[0]
    for ax, task in zip(axes, tasks):
        here = runs[runs["task"] == task]
        present = [lb for lb in labels if lb in set(here["label"])]
        for i, label in enumerate(present):
            values = 100 * here.loc[here["label"] == label, "final_success"].to_numpy()
            sem = values.std(ddof=1) / np.sqrt(values.size) if values.size > 1 else 0.0
            ax.bar(i, values.mean(), yerr=sem, color=colors[label], alpha=0.8, capsize=3)
            ax.scatter(np.full(values.size, i) + np.linspace(-0.2, 0.2, values.size), values, s=8, color="black", zorder=3)
        ax.set_xticks(range(len(present)), present, rotation=60, ha="right", fontsize=8)
        ax.set_title(task_title(task))
        ax.set_ylim(0, 105)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("final success rate (%)")
    return _save(fig, path)


def aggregate_intervals(aggregates: pd.DataFrame, labels: Sequence[str], path: Path) -> Path:
    """IQM and mean with their stratified-bootstrap 95 % intervals, one row per configuration."""
    colors = colors_for(labels)
    fig = Figure(figsize=(8, 0.35 * len(labels) + 1.4))
    axes = fig.subplots(1, 2, sharey=True)
    rows = aggregates.set_index("label").reindex([lb for lb in labels if lb in set(aggregates["label"])])
    y = np.arange(len(rows))[::-1]
    for ax, stat, title in ((axes[0], "iqm", "IQM"), (axes[1], "mean", "Mean")):
        for yi, (label, row) in zip(y, rows.iterrows()):
            lo, hi = 100 * row[f"{stat}_low"], 100 * row[f"{stat}_high"]
            ax.barh(yi, hi - lo, left=lo, height=0.6, color=colors[label], alpha=0.75)
            ax.plot([100 * row[stat]] * 2, [yi - 0.3, yi + 0.3], color="black", lw=1.5)
        ax.set_title(f"{title} (95 % stratified bootstrap CI)", fontsize=9)
        ax.set_xlabel("final success rate (%)")
        ax.set_xlim(-2, 102)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, list(rows.index), fontsize=8)
    return _save(fig, path)


def performance_profiles(profiles: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]], taus: np.ndarray,
                         labels: Sequence[str], path: Path, groups: Optional[dict[str, list[str]]] = None) -> Path:
    """Fraction of runs above each success threshold, with bootstrap bands; one panel per group of
    configurations (default: all in one panel).  A group named ``reference`` is drawn dashed in every panel."""
    colors = colors_for(labels)
    groups = groups or {"all": [lb for lb in labels if lb in profiles]}
    reference = [lb for lb in groups.get("reference", []) if lb in profiles]
    panels = {name: members for name, members in groups.items() if name != "reference" and members}
    panels = panels or {"reference": reference}
    fig = Figure(figsize=(4.2 * len(panels), 3.8))
    axes = fig.subplots(1, len(panels), squeeze=False, sharey=True)[0]
    for ax, (name, members) in zip(axes, panels.items()):
        for label in members:
            point, low, high = profiles[label]
            ax.plot(100 * taus, point, color=colors[label], lw=1.6, label=label, drawstyle="steps-post")
            ax.fill_between(100 * taus, low, high, color=colors[label], alpha=0.15, step="post", lw=0)
        for label in reference:
            if label not in members:
                ax.plot(100 * taus, profiles[label][0], color="grey", lw=1.2, ls="--", label=label,
                        drawstyle="steps-post")
        ax.set_title(name)
        ax.set_xlabel(r"success threshold $\tau$ (%)")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, frameon=False)
    axes[0].set_ylabel(r"fraction of runs with success $> \tau$")
    return _save(fig, path)


def teacher_cost(cost: pd.DataFrame, labels: Sequence[str], path: Path) -> Path:
    """Requests, input tokens and estimated cost per run, per configuration (mean ± SEM over runs)."""
    colors = colors_for(labels)
    rows = cost.set_index("label").reindex([lb for lb in labels if lb in set(cost["label"])])
    fig = Figure(figsize=(13, 3.8))
    axes = fig.subplots(1, 3)
    panels = (("requests", "teacher requests per run"), ("input_tokens", "input tokens per run"),
              ("cost", "estimated cost per run (USD)"))
    x = np.arange(len(rows))
    for ax, (column, title) in zip(axes, panels):
        ax.bar(x, rows[column].fillna(0), yerr=rows[f"{column}_sem"].fillna(0),
               color=[colors[lb] for lb in rows.index], capsize=3)
        ax.set_xticks(x, list(rows.index), rotation=60, ha="right", fontsize=8)
        ax.set_title(title, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def label_quality(quality: pd.DataFrame, labels: Sequence[str], tasks: Sequence[str], path: Path,
                  column: str = "label_pairwise_accuracy") -> Path:
    """Teacher agreement with ground truth per configuration (grouped bars, one group per task)."""
    colors = colors_for(labels)
    present = [lb for lb in labels if lb in set(quality["label"])]
    fig = Figure(figsize=(max(6, 1.6 * len(tasks) * max(1, len(present)) / 3), 3.8))
    ax = fig.subplots()
    width = 0.8 / max(1, len(present))
    for i, label in enumerate(present):
        sub = quality[quality["label"] == label].set_index("task").reindex(tasks)
        ax.bar(np.arange(len(tasks)) + i * width - 0.4 + width / 2, sub[column].fillna(0),
               yerr=sub[f"{column}_sem"].fillna(0), width=width, color=colors[label], label=label, capsize=2)
    ax.set_xticks(range(len(tasks)), [task_title(t) for t in tasks])
    ax.set_ylabel(column.replace("label_", "").replace("_", " "))
    ax.set_ylim(0, 1.05)
    ax.axhline(0.5, color="grey", lw=0.8, ls="--")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, ncol=2, frameon=False)
    return _save(fig, path)


def paper_comparison(table: pd.DataFrame, path: Path, labels: Optional[Sequence[str]] = None) -> Path:
    """Our mean final success against the paper's, one point per task and configuration."""
    labels = list(labels or sorted(table["label"].unique()))
    colors = colors_for(labels)
    markers = {task: mk for task, mk in zip(sorted(table["task"].unique(), key=task_sort_key), "osD^vP*X")}
    fig = Figure(figsize=(5.5, 5))
    ax = fig.subplots()
    ax.plot([0, 100], [0, 100], color="grey", lw=0.8, ls="--")
    for row in table.itertuples():
        ax.errorbar(100 * row.paper_mean, 100 * row.ours_mean, xerr=100 * np.nan_to_num(row.paper_sem),
                    yerr=100 * np.nan_to_num(row.ours_sem), fmt=markers[row.task], color=colors.get(row.label, "k"),
                    ms=5, capsize=2, alpha=0.85)
    for task, mk in markers.items():
        ax.plot([], [], mk, color="black", label=task_title(task))
    ax.set_xlabel("paper: final success (%)")
    ax.set_ylabel("this report: final success (%)")
    ax.set_xlim(-3, 103)
    ax.set_ylim(-3, 103)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, frameon=False)
    return _save(fig, path)
