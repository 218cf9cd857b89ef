"""The study's PNG figures (matplotlib ``Figure`` objects, as in :mod:`rankrl.report.plots`; no pyplot state).

* ``quality_vs_budget.png``: the metric against queries, frames shown and
  estimated cost, one line per method (PL and BT-Kwise at the figure's K,
  BT-Pairwise), pooled over tasks and teachers, with 95 % bands over seeds;
  one row per reward input.
* ``quality_vs_budget_by_teacher.png``: the same against frames shown, one
  panel per teacher.
* ``gap_vs_k.png``: PL − BT-Kwise against K, one line per teacher (noise level).
* ``quality_vs_k.png``: PL's metric against K at each frames budget, one line per teacher.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, NullFormatter

from rankrl.report.naming import config_label
from rankrl.report.plots import colors_for
from rankrl.study.analysis import curves, pl_minus_kwise, quality_by_budget
from rankrl.study.grid import PAIRWISE
from rankrl.study.metrics import METRIC_NAMES, METRIC_RANGES

DPI = 110
INPUT_NAMES = {"image": "image CNN", "state": "state MLP"}
AXES = (("queries", "queries"), ("frames_shown", "frames shown"), ("cost_usd", "estimated cost (USD)"))


def _save(fig: Figure, path: Path) -> Path:
    """Save as a 256-colour PNG: line plots lose nothing visible and the files stay at tens of KB."""
    from PIL import Image

    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=DPI, bbox_inches="tight")
    buffer.seek(0)
    with Image.open(buffer) as image:
        image.convert("RGB").quantize(colors=256).save(path, optimize=True)
    return path


def _band(ax, x: np.ndarray, line: pd.DataFrame, color: tuple, label: str,
          limits: tuple[float, float] = (-np.inf, np.inf)) -> None:
    """The mean as a line and its interval as a band, drawn within ``limits`` (a metric's range)."""
    ax.plot(x, line["mean"], color=color, lw=1.5, marker="o", ms=3, label=label)
    if line["low"].notna().any():
        ax.fill_between(x, line["low"].clip(*limits), line["high"].clip(*limits), color=color, alpha=0.18, lw=0)


def _log_x(ax) -> None:
    """Log x axis with plain numbers (120, not 1.2 x 10^2)."""
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())


def _method_lines(methods: Sequence[tuple[str, int]]) -> dict[str, tuple]:
    return colors_for([config_label(m, k) for m, k in methods])


def quality_vs_budget(results: pd.DataFrame, inputs: Sequence[str], k: int, metric: str, path: Path) -> Path:
    """Rows: reward inputs; columns: the three budget axes; lines: PL K, BT-Kwise K, BT-Pairwise."""
    methods = [(m, kk) for m, kk in (("pl", k), ("bt-kwise", k), (PAIRWISE, 2))
               if ((results["method"] == m) & (results["k"] == kk)).any()]
    colors = _method_lines(methods)
    data = curves(results, metric)
    fig = Figure(figsize=(11, 3.0 * len(inputs)), layout="constrained")
    axes = fig.subplots(len(inputs), len(AXES), squeeze=False, sharey="row")
    for row, input_kind in zip(axes, inputs):
        for ax, (column, title) in zip(row, AXES):
            for method, kk in methods:
                line = data[(data["input"] == input_kind) & (data["method"] == method) & (data["k"] == kk)]
                line = line.sort_values(column)
                _band(ax, line[column].to_numpy(), line, colors[config_label(method, kk)], config_label(method, kk),
                      METRIC_RANGES[metric])
            _log_x(ax)
            ax.set_xlabel(title)
            ax.grid(alpha=0.3)
        row[0].set_ylabel(f"{METRIC_NAMES[metric]}\n({INPUT_NAMES[input_kind]})")
    axes[0][-1].legend(fontsize=8, frameon=False, loc="lower right")
    fig.suptitle(f"Held-out {METRIC_NAMES[metric]} against budget (mean over tasks and teachers, 95 % CI over seeds)",
                 fontsize=10)
    return _save(fig, path)


def quality_by_teacher(results: pd.DataFrame, inputs: Sequence[str], teachers: Sequence[str], k: int, metric: str,
                       path: Path) -> Path:
    """One panel per teacher (columns) and input (rows): the metric against frames shown, one line per method."""
    methods = [(m, kk) for m, kk in (("pl", k), ("bt-kwise", k), (PAIRWISE, 2))
               if ((results["method"] == m) & (results["k"] == kk)).any()]
    colors = _method_lines(methods)
    data = quality_by_budget(results, metric, by=("input", "teacher"))
    cols = len(teachers)
    fig = Figure(figsize=(2.3 * cols, 2.4 * len(inputs)), layout="constrained")
    axes = fig.subplots(len(inputs), cols, squeeze=False, sharex=True, sharey="row")
    for row, input_kind in zip(axes, inputs):
        for ax, teacher in zip(row, teachers):
            for method, kk in methods:
                line = data[(data["input"] == input_kind) & (data["teacher"] == teacher)
                            & (data["method"] == method) & (data["k"] == kk)].sort_values("budget_frames")
                _band(ax, line["budget_frames"].to_numpy(), line, colors[config_label(method, kk)],
                      config_label(method, kk), METRIC_RANGES[metric])
            _log_x(ax)
            ax.set_xticks(sorted(data["budget_frames"].unique()))
            ax.set_title(teacher, fontsize=9)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
        row[0].set_ylabel(f"{METRIC_NAMES[metric]} ({INPUT_NAMES[input_kind]})", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("frames shown", fontsize=8)
    axes[0][0].legend(fontsize=7, frameon=False)
    return _save(fig, path)


def gap_vs_k(results: pd.DataFrame, inputs: Sequence[str], teachers: Sequence[str], metric: str, path: Path) -> Path:
    """PL − BT-Kwise (same rankings) against K, one line per teacher, one panel per input."""
    gap, _ = pl_minus_kwise(results, metric)
    colors = colors_for(list(teachers))
    fig = Figure(figsize=(5.2 * len(inputs), 3.6), layout="constrained")
    axes = fig.subplots(1, len(inputs), squeeze=False, sharey=True)[0]
    for ax, input_kind in zip(axes, inputs):
        for teacher in teachers:
            line = gap[(gap["input"] == input_kind) & (gap["teacher"] == teacher)].sort_values("k")
            if not line.empty:
                _band(ax, line["k"].to_numpy(), line, colors[teacher], teacher)
        ax.axhline(0.0, color="grey", lw=0.8, ls="--")
        ax.set_xticks(sorted(gap["k"].unique()))
        ax.set_title(INPUT_NAMES[input_kind], fontsize=10)
        ax.set_xlabel("K (frames per ranking)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"PL − BT-Kwise, {METRIC_NAMES[metric]}")
    axes[-1].legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle("Listwise likelihood against rank breaking on the same rankings "
                 "(mean over tasks and budgets, 95 % CI over seeds)", fontsize=10)
    return _save(fig, path)


def quality_vs_k(results: pd.DataFrame, inputs: Sequence[str], teachers: Sequence[str], budgets: Sequence[int],
                 metric: str, path: Path) -> Path:
    """PL's metric against K at each frames budget (columns), one line per teacher, one row per input."""
    data = quality_by_budget(results[results["method"] == "pl"], metric, by=("input", "teacher"))
    colors = colors_for(list(teachers))
    fig = Figure(figsize=(3.0 * len(budgets) + 1.5, 2.8 * len(inputs)), layout="constrained")
    axes = fig.subplots(len(inputs), len(budgets), squeeze=False, sharey="row", sharex=True)
    for row, input_kind in zip(axes, inputs):
        for ax, budget in zip(row, budgets):
            for teacher in teachers:
                line = data[(data["input"] == input_kind) & (data["teacher"] == teacher)
                            & (data["budget_frames"] == budget)].sort_values("k")
                if not line.empty:
                    _band(ax, line["k"].to_numpy(), line, colors[teacher], teacher, METRIC_RANGES[metric])
            ax.set_xticks(sorted(data["k"].unique()))
            ax.set_title(f"{budget} frames shown", fontsize=9)
            ax.grid(alpha=0.3)
        row[0].set_ylabel(f"PL {METRIC_NAMES[metric]}\n({INPUT_NAMES[input_kind]})", fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("K")
    axes[0][-1].legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _save(fig, path)


FIGURES = {
    "quality_vs_budget": "quality_vs_budget.png",
    "quality_vs_budget_by_teacher": "quality_vs_budget_by_teacher.png",
    "gap_vs_k": "gap_vs_k.png",
    "quality_vs_k": "quality_vs_k.png",
}


def write_figures(results: pd.DataFrame, inputs: Sequence[str], teachers: Sequence[str], budgets: Sequence[int],
                  k: int, metric: str, out: Path) -> dict[str, Path]:
    """Write every figure into ``out``; returns name -> path.

    A partial study draws what it has; the PL − BT-Kwise figure needs both methods in the grid.
    """
    out.mkdir(parents=True, exist_ok=True)
    written = {
        "quality_vs_budget": quality_vs_budget(results, inputs, k, metric, out / FIGURES["quality_vs_budget"]),
        "quality_vs_budget_by_teacher": quality_by_teacher(results, inputs, teachers, k, metric,
                                                           out / FIGURES["quality_vs_budget_by_teacher"]),
        "quality_vs_k": quality_vs_k(results, inputs, teachers, budgets, metric, out / FIGURES["quality_vs_k"]),
    }
    if (results["method"] == "bt-kwise").any() and (results["method"] == "pl").any():
        written["gap_vs_k"] = gap_vs_k(results, inputs, teachers, metric, out / FIGURES["gap_vs_k"])
    return written
