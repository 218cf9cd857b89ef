"""report.md of a study: its three questions (docs/study.md) answered from results.csv, then the tables.

Every number and every verdict in the text comes from the rows; nothing is
written in advance.  A verdict is "better" only when the 95 % interval over
seeds excludes 0.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Optional

import pandas as pd

from rankrl.report.naming import config_label, task_title
from rankrl.report.tables import markdown
from rankrl.study.analysis import (
    BestConfig,
    best_configs,
    first_k_ahead,
    gap_slope,
    pl_minus_kwise,
    pl_minus_pairwise,
    quality_by_budget,
    summarise,
    teacher_noise,
)
from rankrl.study.figures import INPUT_NAMES, write_figures
from rankrl.study.grid import StudyGrid
from rankrl.study.metrics import METRIC_NAMES, METRICS
from rankrl.study.settings import StudySettings

REPORT_FILE = "report.md"


def num(value: float, signed: bool = False) -> str:
    """Three decimals (a sign when ``signed``); ``n/a`` for NaN."""
    if value is None or not math.isfinite(value):
        return "n/a"
    return f"{value:+.3f}" if signed else f"{value:.3f}"


def interval(row: Any, signed: bool = False) -> str:
    """``0.912 [0.885, 0.939]`` from a row with mean, low and high."""
    if not math.isfinite(row["low"]):
        return num(row["mean"], signed)
    return f"{num(row['mean'], signed)} [{num(row['low'], signed)}, {num(row['high'], signed)}]"


def verdict(row: Any) -> str:
    """``better``, ``worse`` or ``no detectable difference``, from the interval of a difference."""
    if row["low"] > 0:
        return "better"
    if row["high"] < 0:
        return "worse"
    return "no detectable difference"


class StudyReport:
    """Builds report.md and the figures from a study's rows.

    Args:
        results: results.csv rows of this grid.
        grid: the study's axes.
        settings: its settings.
        meta: study.json (runs, pools).
        command: the command line that made the study.
        metric: the headline metric (Kendall tau by default).
        figure_k: the K of PL and BT-Kwise in the budget figures.
    """

    def __init__(self, results: pd.DataFrame, grid: StudyGrid, settings: StudySettings, meta: dict[str, Any],
                 command: str, metric: str = "kendall_tau", figure_k: int = 4):
        self.results = results
        self.grid = grid
        self.settings = settings
        self.meta = meta
        self.command = command
        self.metric = metric
        self.inputs = [i for i in ("image", "state") if i in grid.inputs]
        self.teachers = [t.name for t in grid.teachers]
        ks = sorted(k for k in grid.ks if k >= 3) or sorted(grid.ks)
        self.figure_k = figure_k if figure_k in grid.ks else ks[len(ks) // 2]

    # ------------------------------------------------------------------ sections

    def header(self) -> str:
        g, s = self.grid, self.settings
        runs = self.meta.get("runs", [])
        total = sum(r["seconds"] for r in runs)
        lines = [
            "# Label efficiency of PL, BT-Kwise and BT-Pairwise",
            "",
            "How well does a reward learned from a simulated teacher's labels order held-out frames, "
            "per query, per frame shown and per dollar?",
            "",
            f"Command: `{self.command}`",
            "",
            f"* Tasks: {', '.join(g.tasks)}; reward inputs: {', '.join(INPUT_NAMES[i] for i in self.inputs)}.",
            f"* Methods: {', '.join(config_label(m, k) for m, k in g.method_configs())}.",
            f"* Teachers: {', '.join(self.teachers)}.",
            f"* Frames-shown budgets: {', '.join(str(b) for b in g.budgets)}; BT-Pairwise is also fitted at every "
            "query count a listwise method reaches.",
            f"* Seeds: {len(g.seeds)}; cells (rows of results.csv): {len(self.results)} of {len(g.cell_keys())}"
            + ("." if len(self.results) == len(g.cell_keys()) else
               f" (a partial study: rerun the command to continue; seeds complete: {self._complete_seeds()})."),
            f"* Fit: the project's RewardModel, ensemble of {s.fit.ensemble_size}, up to {s.fit.epochs} epochs "
            f"(patience {s.fit.patience}), lr {s.fit.lr:g}, batches of {s.fit.batch_size} queries; "
            f"CNN input {s.fit.image_size} px; state MLP {list(s.fit.mlp_hidden)}.",
            f"* Cost: ${s.prices.per_query:.2e} per query + ${s.prices.per_image:.2e} per image.",
            f"* Metric in the text: held-out {METRIC_NAMES[self.metric]}; intervals are 95 % t intervals over seeds "
            "(each seed's cells averaged first).",
            f"* Wall time: {total / 60:.1f} min over {len(runs)} invocation(s), CPU time "
            f"{sum(r.get('cpu_seconds', 0.0) for r in runs) / 60:.1f} min"
            + (f"; load average at the start of the last {runs[-1]['load_average_start'][0]:.1f} "
               f"on {runs[-1]['cpus']} CPUs" if runs else "") + ".",
            "",
        ]
        return "\n".join(lines)

    def _complete_seeds(self) -> str:
        keys = pd.DataFrame(self.grid.cell_keys(), columns=["task", "input", "method", "k", "teacher", "seed", "queries"])
        done = keys.merge(self.results[list(keys.columns)], how="left", indicator=True)
        complete = [int(seed) for seed, group in done.groupby("seed") if (group["_merge"] == "both").all()]
        return ", ".join(map(str, complete)) or "none"

    def answers(self) -> str:
        parts = ["## Answers", ""]
        parts += ["### 1. Does PL beat BT-Pairwise at an equal number of queries, and of frames shown?", ""]
        parts += [self._answer_pl_vs_pairwise(i) for i in self.inputs]
        parts += ["", "### 2. PL against BT-Kwise at the same K: does the gap grow with K, and with noise?", ""]
        parts += [self._answer_gap(i) for i in self.inputs]
        parts += ["", "### 3. Which K is best for a fixed budget of frames, per noise level?", ""]
        parts += [self._answer_best_k(i) for i in self.inputs]
        return "\n".join(parts) + "\n"

    def _answer_pl_vs_pairwise(self, input_kind: str) -> str:
        if "pl" not in self.grid.methods or "bt-pairwise" not in self.grid.methods:
            return f"* {INPUT_NAMES[input_kind]}: needs both PL and BT-Pairwise in the grid."
        out = []
        for at, what in (("queries", "an equal number of queries"), ("frames", "an equal number of frames shown")):
            table = pl_minus_pairwise(self._rows(input_kind), self.metric, at)
            table = table[table["k"] >= 3].sort_values("k")
            if table.empty:
                continue
            k0 = first_k_ahead(table)
            best = table.loc[table["mean"].idxmax()]
            worst = table.loc[table["mean"].idxmin()]
            spread = (f"The difference is {interval(best, True)} (K = {int(best['k'])})" if len(table) == 1 else
                      f"The difference ranges from {interval(worst, True)} (K = {int(worst['k'])}) to "
                      f"{interval(best, True)} (K = {int(best['k'])})")
            if k0 is not None:
                claim = f"PL beats BT-Pairwise from K = {k0} on"
            elif (table["low"] > 0).any():
                claim = "PL beats BT-Pairwise at K = " + ", ".join(str(int(k)) for k in table[table["low"] > 0]["k"])
            else:
                claim = "PL does not detectably beat BT-Pairwise at any K"
            worse = table[table["high"] < 0]
            tail = (f"; it is worse at K = {', '.join(str(int(k)) for k in worse['k'])}" if len(worse) else "")
            out.append(f"* {INPUT_NAMES[input_kind]}, at {what}: {claim}{tail}. {spread}.")
        return "\n".join(out)

    def _answer_gap(self, input_kind: str) -> str:
        if "bt-kwise" not in self.grid.methods or "pl" not in self.grid.methods:
            return f"* {INPUT_NAMES[input_kind]}: needs both PL and BT-Kwise in the grid."
        rows = self._rows(input_kind)
        pooled, paired = pl_minus_kwise(rows, self.metric, by=("input",))
        if pooled.empty:
            return f"* {INPUT_NAMES[input_kind]}: no K >= 3 in the grid."
        pooled = pooled.sort_values("k")
        slopes = gap_slope(paired, by=("input",))
        slope = slopes.iloc[0] if len(slopes) else None
        first, last = pooled.iloc[0], pooled.iloc[-1]
        trend = "no detectable trend"
        if slope is not None and slope["low"] > 0:
            trend = "the gap grows with K"
        elif slope is not None and slope["high"] < 0:
            trend = "the gap shrinks with K"
        slope_text = f"slope {interval(slope, True)} per unit of K: {trend}" if slope is not None else trend
        per_teacher = summarise(paired, ["teacher"], "diff").set_index("teacher")
        noise = teacher_noise(rows).groupby("teacher")["label_accuracy"].mean()
        ordered = sorted(per_teacher.index, key=lambda t: -noise.get(t, math.nan))
        largest, smallest = per_teacher["mean"].idxmax(), per_teacher["mean"].idxmin()
        cleanest, noisiest = ordered[0], ordered[-1]
        at_k = (f"{interval(first, True)} at K = {int(first['k'])}" if len(pooled) == 1 else
                f"{interval(first, True)} at K = {int(first['k'])} and {interval(last, True)} at K = {int(last['k'])}")
        return (
            f"* {INPUT_NAMES[input_kind]}: PL − BT-Kwise is {at_k} (pooled over teachers; {slope_text}). "
            f"Over all K it is largest for {largest} ({interval(per_teacher.loc[largest], True)}) and smallest for "
            f"{smallest} ({interval(per_teacher.loc[smallest], True)}); for the most accurate teacher "
            f"({cleanest}, label agreement {noise.get(cleanest, math.nan):.2f}) it is "
            f"{interval(per_teacher.loc[cleanest], True)}, for the least accurate ({noisiest}, "
            f"{noise.get(noisiest, math.nan):.2f}) {interval(per_teacher.loc[noisiest], True)}."
        )

    def _answer_best_k(self, input_kind: str) -> str:
        if "pl" not in self.grid.methods:
            return f"* {INPUT_NAMES[input_kind]}: needs PL in the grid."
        best = [b for b in best_configs(self._rows(input_kind), self.metric) if b.input == input_kind]
        parts = []
        for teacher in self.teachers:
            mine = sorted((b for b in best if b.teacher == teacher), key=lambda b: b.budget_frames)
            if not mine:
                continue
            ks = ", ".join(f"{b.budget_frames}: K = {b.best_pl_k}" for b in mine)
            parts.append(f"{teacher} ({ks})")
        counts = pd.Series([b.best_pl_k for b in best]).value_counts()
        top = ", ".join(f"K = {int(k)} ({int(n)} of {len(best)})" for k, n in counts.items())
        overall = pd.Series([b.best for b in best]).value_counts()
        return (
            f"* {INPUT_NAMES[input_kind]}: best PL K per teacher (frames budget: K): " + "; ".join(parts) + ". "
            f"Most often best: {top}. The best configuration of any method was "
            + ", ".join(f"{c} ({int(n)}x)" for c, n in overall.items()) + " (table 3 lists those not distinguishable from it)."
        )

    # ------------------------------------------------------------------ tables

    def table_pl_vs_pairwise(self) -> str:
        header = ["input", "K", "PL − BT-Pairwise, equal queries", "", "PL − BT-Pairwise, equal frames", ""]
        rows = []
        for input_kind in self.inputs:
            sub = self._rows(input_kind)
            q = pl_minus_pairwise(sub, self.metric, "queries").set_index("k")
            f = pl_minus_pairwise(sub, self.metric, "frames").set_index("k")
            for k in sorted(q.index):
                rows.append([INPUT_NAMES[input_kind], str(int(k)), interval(q.loc[k], True), verdict(q.loc[k]),
                             interval(f.loc[k], True) if k in f.index else "n/a",
                             verdict(f.loc[k]) if k in f.index else ""])
        return (f"### Table 1. PL − BT-Pairwise ({METRIC_NAMES[self.metric]}), pooled over tasks, teachers and budgets\n\n"
                "K = 2 is a check: PL on 2-rankings is BT on the same pairs (they differ only where the "
                "equal-threshold teacher abstains on a ranking but calls a pair a tie).\n\n"
                + markdown(header, rows, "lrrlrl"))

    def table_gap(self) -> str:
        header = ["input", "teacher", *[f"K={k}" for k in self.grid.ks if k >= 3], "slope per K"]
        rows = []
        for input_kind in self.inputs:
            sub = self._rows(input_kind)
            gap, paired = pl_minus_kwise(sub, self.metric)
            slopes = gap_slope(paired, by=("input", "teacher")).set_index("teacher")
            for teacher in self.teachers:
                g = gap[gap["teacher"] == teacher].set_index("k")
                cells = [interval(g.loc[k], True) if k in g.index else "n/a" for k in self.grid.ks if k >= 3]
                slope = interval(slopes.loc[teacher], True) if teacher in slopes.index else "n/a"
                rows.append([INPUT_NAMES[input_kind], teacher, *cells, slope])
        return (f"### Table 2. PL − BT-Kwise ({METRIC_NAMES[self.metric]}) on the same rankings, pooled over tasks "
                "and budgets; the slope is the least-squares change of the gap per unit of K\n\n"
                + markdown(header, rows, "ll" + "r" * (len(header) - 2)))

    def table_best_k(self) -> str:
        header = ["input", "teacher", *[f"{b} frames" for b in self.grid.budgets]]
        rows = []
        for input_kind in self.inputs:
            best = {(b.teacher, b.budget_frames): b for b in best_configs(self._rows(input_kind), self.metric)}
            for teacher in self.teachers:
                cells = []
                for budget in self.grid.budgets:
                    b: Optional[BestConfig] = best.get((teacher, budget))
                    if b is None:
                        cells.append("n/a")
                        continue
                    tied = f"; tied: {', '.join(b.tied)}" if b.tied else ""
                    cells.append(f"PL K={b.best_pl_k} ({num(b.best_pl_mean)}); best {b.best} ({num(b.best_mean)}){tied}")
                rows.append([INPUT_NAMES[input_kind], teacher, *cells])
        return (f"### Table 3. Best K for PL, and best configuration overall, per frames budget "
                f"({METRIC_NAMES[self.metric]}, mean over tasks and seeds)\n\n"
                "\"tied\": configurations whose paired difference to the best has a 95 % interval reaching 0.\n\n"
                + markdown(header, rows, "l" * (2 + len(self.grid.budgets))))

    def table_quality(self, metric: str, by_task: bool = False) -> str:
        by = ("input", "task") if by_task else ("input",)
        data = quality_by_budget(self.results, metric, by=by)
        header = [*(["task"] if by_task else []), "input", "method", *[f"{b} frames" for b in self.grid.budgets]]
        rows = []
        groups = [(t, i) for t in self.grid.tasks for i in self.inputs] if by_task else [(None, i) for i in self.inputs]
        for task, input_kind in groups:
            sub = data[data["input"] == input_kind]
            if task is not None:
                sub = sub[sub["task"] == task]
            for method, k in self.grid.method_configs():
                line = sub[(sub["method"] == method) & (sub["k"] == k)].set_index("budget_frames")
                cells = [interval(line.loc[b]) if b in line.index else "n/a" for b in self.grid.budgets]
                rows.append([*([task_title(task)] if task else []), INPUT_NAMES[input_kind], config_label(method, k),
                             *cells])
        scope = "per task, pooled over teachers" if by_task else "pooled over tasks and teachers"
        return (f"#### Held-out {METRIC_NAMES[metric]}, {scope}\n\n"
                + markdown(header, rows, "l" * (len(header) - len(self.grid.budgets)) + "r" * len(self.grid.budgets)))

    def table_teachers(self) -> str:
        noise = teacher_noise(self.results)
        ks = sorted(noise["k"].unique())
        header = ["teacher", *[f"K={k}: answered, agreement" for k in ks]]
        rows = []
        for teacher in self.teachers:
            sub = noise[noise["teacher"] == teacher].set_index("k")
            rows.append([teacher, *[f"{sub.loc[k, 'answered']:.2f}, {sub.loc[k, 'label_accuracy']:.2f}"
                                    if k in sub.index else "n/a" for k in ks]])
        return ("### Teachers\n\nShare of queries answered (the rest abstained) and pairwise agreement of the answers "
                "with the true order, at each query size (K = 2: pairs; ties count as answered).\n\n"
                + markdown(header, rows))

    def table_pools(self) -> str:
        pools = self.meta.get("pools", {})
        header = ["task", "train frames (episodes)", "held-out frames (episodes)", "train frames per progress bin",
                  "held-out frames per progress bin"]
        rows = [[task_title(t), f"{p['train_frames']} ({p['train_episodes']})",
                 f"{p['heldout_frames']} ({p['heldout_episodes']})", " ".join(map(str, p["train_bins"])),
                 " ".join(map(str, p["heldout_bins"]))] for t, p in pools.items() if t in self.grid.tasks]
        c = self.settings.pool
        return (f"### Frame pools\n\n{c.scripted_episodes} scripted, {c.noisy_episodes} noisy (action noise "
                f"{', '.join(map(str, c.noise_levels))}, random from a random step on) and {c.random_episodes} random "
                f"episodes of {c.max_steps} steps per task, rendered at {c.render_size} px; every {c.heldout_every}th "
                f"episode of each kind is held out; each split is balanced over {c.bins} progress bins.\n\n"
                + markdown(header, rows, "lrrll"))

    def figures_section(self, figures: dict[str, Path]) -> str:
        captions = {
            "quality_vs_budget": "Quality against the three budget axes",
            "quality_vs_budget_by_teacher": "Quality against frames shown, per teacher",
            "gap_vs_k": "PL − BT-Kwise against K, per teacher",
            "quality_vs_k": "PL's quality against K at each frames budget",
        }
        return "## Figures\n\n" + "\n".join(f"![{captions[n]}]({p.name})\n" for n, p in figures.items()) + "\n"

    # ------------------------------------------------------------------ whole report

    def _rows(self, input_kind: str) -> pd.DataFrame:
        return self.results[self.results["input"] == input_kind]

    def build(self, out: Path) -> tuple[Path, dict[str, Path]]:
        """Write report.md and the figures into ``out``; returns (report path, figures)."""
        figures = write_figures(self.results, self.inputs, self.teachers, self.grid.budgets, self.figure_k,
                                self.metric, out)
        sections = [
            self.header(),
            self.answers(),
            self.figures_section(figures),
            "## Tables\n",
            self.table_pl_vs_pairwise(),
            self.table_gap(),
            self.table_best_k(),
            "### Quality against frames budget\n",
            *[self.table_quality(m) for m in METRICS],
            self.table_teachers(),
            self.table_pools(),
            "## Appendix: per task\n",
            self.table_quality(self.metric, by_task=True),
        ]
        path = out / REPORT_FILE
        path.write_text("\n".join(sections))
        return path, figures


def write_report(results: pd.DataFrame, grid: StudyGrid, settings: StudySettings, meta: dict[str, Any],
                 out: Path, command: str, metric: str = "kendall_tau") -> tuple[Path, dict[str, Path]]:
    """Build the report of ``grid``'s rows of ``results`` into ``out`` (see :class:`StudyReport`).

    Args:
        results: the study's rows (results.csv).
        grid: the grid whose rows are reported.
        settings: the study's settings.
        meta: study.json's content.
        out: the report directory.
        command: the command that made the study, quoted in the report.
        metric: the quality measure the text is about.
    """
    return StudyReport(results, grid, settings, meta, command, metric=metric).build(out)
