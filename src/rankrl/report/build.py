"""Build the whole report: report.md, machine-readable CSVs, CSV + LaTeX tables, PNG figures.

Layout of REPORT_DIR::

    report.md              every table and figure, with the methods used
    final_success.csv      task, method, k, m, seed, final_success, sampling, init_states, hand_init,
                           eval_starts (one row per run)
    stats.csv              task, k, comparison, t, df, p, p_holm, family, n, mean_a, mean_b, mean_diff, sd_diff,
                           alpha_level, mde, key_a, key_b (+ the paper's paper_n ... paper_mde)
    runs.csv               every per-run number known (teacher usage, label quality, curve statistics, run_dir)
    learning_curves.csv    task, method, k, m, seed, env_step, success_rate, sampling, success_rate_final
                           (when known)
    tables/                primary_success, teacher_agreement, per_seed_<task>,
                           curve_stats_<starts>_{any,end,across_tasks}, paired_tests, aggregates, teacher_cost,
                           teacher_calls, label_quality, paper_comparison (.csv and .tex)
    figures/               learning_curves, final_success, aggregates, performance_profile,
                           teacher_cost, label_quality, paper_comparison (.png)

Each section of report.md is one function below, in the order they appear.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
import pandas as pd

from rankrl.report import plots
from rankrl.report.compare import (
    ALPHA,
    POWER,
    Comparison,
    beside_paper,
    default_comparisons,
    parse_comparison,
    run_comparisons,
)
from rankrl.report.curve_stats import (
    IQM_STATISTICS,
    MEASURE_TITLES,
    MEASURES,
    RUN_KEYS,
    RUN_STAT_COLUMNS,
    STATISTICS,
    across_tasks_table,
    cell_table,
    column,
    run_curve_stats,
)
from rankrl.report.load import CURVE_COLUMNS, METRIC_COLUMNS, RESULT_COLUMNS, Results
from rankrl.report.naming import add_labels, base_m, ordered_labels, ordered_tasks, task_title
from rankrl.report.paper import compare_with_paper, not_comparable, paper_results
from rankrl.report.protocol import (
    PROTOCOL_COLUMNS,
    comparable_with_paper,
    describe,
    paper_protocol,
    protocol_groups,
    protocol_slug,
    single_start,
)
from rankrl.report.stats import aggregate_with_ci, performance_profile
from rankrl.report.summaries import (
    aggregates_table,
    calls_table,
    cost_table,
    has_metric,
    profile_groups,
    quality_table,
    scores_by_task,
)
from rankrl.report.tables import (
    DASH,
    fmt_interval,
    fmt_pct,
    write_frame,
    write_grid,
    write_per_seed,
    write_primary,
    write_stats,
)

PROFILE_TAUS = np.linspace(0.0, 1.0, 101)


@dataclass
class Report:
    """What :func:`build_report` wrote."""

    out: Path
    files: list[Path] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    stats: Optional[pd.DataFrame] = None
    notes: list[str] = field(default_factory=list)


@dataclass
class _Context:
    """What every section needs: the labelled runs, their order, where to write, what was written."""

    results: Results
    runs: pd.DataFrame
    base: Optional[int]
    labels: list[str]
    tasks: list[str]
    out: Path
    report: Report
    bootstrap_reps: int
    seed: int
    paper: bool = True

    @property
    def tables(self) -> Path:
        return self.out / "tables"

    def figure(self, name: str) -> Path:
        return self.out / "figures" / f"{name}.png"

    @cached_property
    def paper_table(self) -> pd.DataFrame:
        """:func:`compare_with_paper` of these runs (read once: two sections use it)."""
        return compare_with_paper(self.runs, self.paper_runs)

    @cached_property
    def left_out_of_paper(self) -> pd.DataFrame:
        """The runs of the paper's cells that start elsewhere (:func:`not_comparable`)."""
        return not_comparable(self.runs, self.paper_runs)

    @cached_property
    def paper_runs(self) -> pd.DataFrame:
        """The paper's per-seed final success (:func:`paper_results`)."""
        return paper_results()

    def missing(self, note: str) -> str:
        self.report.notes.append(note)
        return note + "\n"


def _ordered(frame: pd.DataFrame) -> pd.DataFrame:
    order = {t: i for i, t in enumerate(ordered_tasks(frame))}
    sort_cols = ["task_order", "order", "seed"] + (["env_step"] if "env_step" in frame else [])
    return (frame.assign(task_order=frame["task"].map(order)).sort_values(sort_cols)
            .drop(columns=["task_order"]).reset_index(drop=True))


def _csv_ints(frame: pd.DataFrame) -> pd.DataFrame:
    out = frame.copy()
    for column in ("k", "m", "seed"):
        if column in out:
            out[column] = out[column].astype("Int64")
    return out


# --------------------------------------------------------------------------- sections


def _header(ctx: _Context) -> str:
    n_seeds = ctx.runs.groupby(["task", "label"]).size()
    seeds = f"{n_seeds.min()}" if n_seeds.min() == n_seeds.max() else f"{n_seeds.min()}-{n_seeds.max()}"
    lines = [
        "# rankrl report\n",
        f"Source: `{ctx.results.source}`. {len(ctx.runs)} finished runs, {len(ctx.tasks)} tasks, "
        f"{len(ctx.labels)} configurations, {seeds} seeds per cell. Success is the fraction of the final "
        f"evaluation's episodes that the environment counts as successes{_measure(ctx)}, in percent.\n",
    ]
    if ctx.base is not None:
        lines.append(f"Labels omit M where it is {ctx.base} (the most common M) and sampling where it is uniform.\n")
    lines.append(_starts_line(ctx.runs))
    if "code" in ctx.runs:
        lines.append(_code_line(ctx.runs["code"].fillna("")))
    unfinished = ctx.results.unfinished
    if unfinished:
        shown = ", ".join(f"`{u}`" for u in unfinished[:10]) + (" ..." if len(unfinished) > 10 else "")
        lines.append(f"{len(unfinished)} unfinished runs are not included: {shown}\n")
    return "\n".join(lines)


def _starts_line(runs: pd.DataFrame) -> str:
    """Where the runs' episodes started (their start protocols), and which are single-start results."""
    parts = []
    for protocol, group in protocol_groups(runs):
        single = " (single-start results: each evaluation is one trajectory)" if single_start(group).all() else ""
        parts.append(f"{len(group)} {'run' if len(group) == 1 else 'runs'} with {describe(protocol)}{single}")
    return "Starts: " + "; ".join(parts) + ".\n"


def _code_line(codes: pd.Series) -> str:
    """Which commits trained the runs (``runs.csv`` names each run's), so a reader can rerun them."""
    known = codes[codes != ""]
    if known.empty:
        return "No run records the code it was trained at (they predate `summary.json`'s provenance).\n"
    counts = known.value_counts()
    shown = ", ".join(f"`{code}` ({n})" for code, n in counts.items())
    rest = len(codes) - len(known)
    older = f"; {rest} older {'run does' if rest == 1 else 'runs do'} not record it" if rest else ""
    return f"Code: the runs were trained at {shown}{older} (per run in `runs.csv`, column `code`).\n"


def _final_success(ctx: _Context) -> str:
    ctx.report.figures.append(plots.final_success_bars(ctx.runs, ctx.labels, ctx.tasks, ctx.figure("final_success")))
    return ("## Final success rate (mean ± SEM across seeds)\n\n" + write_primary(ctx.runs, ctx.tables)
            + "\nBold: the best configuration of each task that learns its reward (Oracle, trained on the true "
            "reward, is the reference).\n\n" + _teacher_agreement(ctx)
            + "![final success](figures/final_success.png)\n")


AGREEMENT_TITLE = "Teacher's agreement with the true order (pairs)"


def _teacher_agreement(ctx: _Context) -> str:
    """Beside the success table: how often the teacher ordered the pairs of frames it was shown correctly."""
    if not has_metric(ctx.runs, "label_pairwise_accuracy"):
        return ""
    quality = quality_table(ctx.runs)
    cells = {(t, lb): fmt_pct(m, e) for t, lb, m, e in zip(quality["task"], quality["label"],
                                                            quality["label_pairwise_accuracy"],
                                                            quality["label_pairwise_accuracy_sem"])}
    labels = [lb for lb in ctx.labels if lb in set(quality["label"])]
    quality[["task", "label", "n", "label_pairwise_accuracy", "label_pairwise_accuracy_sem"]].to_csv(
        ctx.tables / "teacher_agreement.csv", index=False)
    table = write_grid(labels, ordered_tasks(quality), cells, set(), ctx.tables, "teacher_agreement",
                       f"{AGREEMENT_TITLE} (%, mean ± SEM across seeds)")
    return (f"**{AGREEMENT_TITLE}** (%, mean ± SEM across seeds)\n\n{table}\nPer run, `summary.json`'s "
            "`label_pairwise_accuracy`: over the queries the teacher answered in the run, the fraction of pairs of "
            "the query's frames (frames of the run's replay buffer) that it ordered as their true progress does, "
            "pairs of equal progress left out, averaged over queries; then the mean over seeds. The section "
            "\"Label quality\" has Kendall's τ and top-1 accuracy.\n\n")


def _learning_curves(ctx: _Context) -> str:
    text = "## Learning curves\n\n"
    curves = ctx.results.curves
    if curves is None or curves.empty:
        return text + ctx.missing("No evaluation curves in this input (a final-success CSV without --curves-csv): "
                                  "no learning-curve figure.")
    curves = _ordered(add_labels(curves, ctx.base))
    _csv_ints(curves[CURVE_COLUMNS + ["sampling", "success_rate_final"]]).to_csv(ctx.out / "learning_curves.csv",
                                                                                index=False)
    ctx.report.files.append(ctx.out / "learning_curves.csv")
    marks = None
    if ctx.paper:
        table = ctx.paper_table
        marks = {(t, lb): (m, e) for t, lb, m, e in zip(table["task"], table["label"], table["paper_mean"], table["paper_sem"])}
    ctx.report.figures.append(plots.learning_curves(curves, ctx.labels, ordered_tasks(curves),
                                                    ctx.figure("learning_curves"), paper_marks=marks))
    note = (" Stars at 100,000 steps mark the paper's final success (mean ± SEM over its seeds) for the same "
            "configuration." if marks else "")
    if ctx.paper and not ctx.left_out_of_paper.empty:
        note += (" Runs not comparable with the paper (single-start results, or other starts than the `paper` "
                 "preset's) carry no star (see the comparison with the paper).")
    return text + ("Success rate of the deterministic evaluation against environment steps; lines are the mean "
                   f"across seeds, bands ± one SEM.{note}\n\n![learning curves](figures/learning_curves.png)\n")


BINARY_MARK = "†"
CURVE_STATS_METHODS = (
    "Final: success at the last evaluation (at any step: the paper's metric). Last 3: the mean of the last three "
    "evaluations. AUC: the area under the success curve from the first evaluation to the last (trapezoid rule "
    "over environment steps), divided by that step range, so 0–1 like a rate. Each is mean ± SEM over seeds. "
    "IQM: the interquartile mean over seeds (`rliable.metrics.aggregate_iqm`; with fewer than 4 seeds it is the "
    "mean), with a 95 % percentile bootstrap interval (`rliable.library.get_interval_estimates`, {reps} "
    "replicates, seed {seed}); across tasks, stratified by task. Steps: where the last evaluation was. "
    "Definitions in docs/report.md.")
SINGLE_START_NOTE = (
    "These runs were evaluated from their one training start (`env.init_states = fixed`, `eval.starts = "
    "training`): every evaluation episode starts from the same state, a deterministic policy repeats one "
    "trajectory, and each evaluation is one outcome, 0 or 100 %. A final success of 67 % over 3 seeds is 2 of 3 "
    "seeds, not 67 % of the episodes; the last-three mean and the AUC count evaluations. These runs are not "
    "compared with the paper.")


def _binary_note(cells: pd.DataFrame, measure: str) -> str:
    """What the binary mark means, when a cell carries it ('' otherwise)."""
    if not cells[f"binary_{measure}"].any():
        return ""
    return (f"\n{BINARY_MARK} Every evaluation of every seed in this cell is 0 % or 100 % ({MEASURE_TITLES[measure]}): "
            "each is one outcome, not a rate. The final success is then the fraction of seeds that succeeded, the "
            "last-three mean and the AUC fractions of evaluations, and their SEMs and intervals speak of seeds and "
            "evaluations, not of episodes.\n")


def _steps(low: int, high: int) -> str:
    return f"{low:,}" if low == high else f"{low:,}–{high:,}"


def _beside_paper(ctx: _Context, runs: pd.DataFrame) -> bool:
    """Whether these runs' curve statistics are shown beside the paper's numbers (they may be compared with it)."""
    return ctx.paper and bool(comparable_with_paper(runs).all()) and not ctx.paper_table.empty


def _paper_iqm(ctx: _Context, runs: pd.DataFrame, label: str) -> str:
    """The IQM [95 % stratified-bootstrap CI] of the paper's final success for ``label`` over the tasks these
    runs have it on (a dash where the paper lacks one of them)."""
    here = runs[runs["label"] == label]
    key, tasks = here["key"].iloc[0], sorted(set(here["task"]))
    paper = ctx.paper_runs
    theirs = [paper.loc[(paper["task"] == t) & (paper["key"] == key), "final_success"].to_numpy(float) for t in tasks]
    if any(values.size == 0 for values in theirs):
        return DASH
    interval = aggregate_with_ci(theirs, "iqm", ctx.bootstrap_reps, ctx.seed)
    return fmt_interval(interval.point, interval.low, interval.high)


def _cell_tables(ctx: _Context, runs: pd.DataFrame, slug: str) -> str:
    """One table per measure (every statistic per cell) and one across tasks, for one start protocol."""
    cells = cell_table(runs, ctx.bootstrap_reps, ctx.seed)
    paper = _beside_paper(ctx, runs)
    paper_final = {(t, lb): fmt_pct(m, e) for t, lb, m, e in zip(ctx.paper_table["task"], ctx.paper_table["label"],
                                                                 ctx.paper_table["paper_mean"],
                                                                 ctx.paper_table["paper_sem"])} if paper else {}
    parts = []
    for measure, title in MEASURE_TITLES.items():
        shown = pd.DataFrame({
            "Method": cells["label"],
            "Task": [task_title(t) + (f" {BINARY_MARK}" if b else "") for t, b in zip(cells["task"], cells[f"binary_{measure}"])],
            "n": cells["n"],
            "Steps": [_steps(int(lo), int(hi)) for lo, hi in zip(cells["last_step_min"], cells["last_step_max"])],
        })
        final = "Final (paper's metric)" if measure == "any" else "Final"
        for statistic, name in zip(STATISTICS, (final, "Last 3", "AUC")):
            col = column(statistic, measure)
            shown[name] = [fmt_pct(m, e) for m, e in zip(cells[f"{col}_mean"], cells[f"{col}_sem"])]
        for statistic, name in zip(IQM_STATISTICS, ("IQM final [95 % CI]", "IQM last 3 [95 % CI]")):
            col = column(statistic, measure)
            shown[name] = [fmt_interval(*v) for v in cells[[f"{col}_iqm", f"{col}_iqm_low", f"{col}_iqm_high"]].to_numpy()]
        if paper and measure == "any":  # the paper measured success at any step
            shown["Paper final"] = [paper_final.get((t, lb), DASH) for t, lb in zip(cells["task"], cells["label"])]
        raw = cells[["task", "label", "n", "last_step_min", "last_step_max", f"binary_{measure}"]
                    + [c for c in cells.columns if f"_{measure}_" in c]]  # final_any_mean, ..., last3_any_iqm_high
        table = write_frame(shown, ctx.tables, f"curve_stats_{slug}_{measure}", f"Success (%), {title}",
                            {c: "d" if c == "n" else "" for c in shown.columns}, raw=raw)
        parts.append(f"**{title.capitalize()}** (%)\n\n{table}{_binary_note(cells, measure)}")
    across = across_tasks_table(runs, ctx.bootstrap_reps, ctx.seed)
    shown = pd.DataFrame({"Method": across["label"], "tasks": across["tasks"], "runs": across["runs"]})
    for measure in MEASURES:
        for statistic, name in zip(IQM_STATISTICS, ("IQM final", "IQM last 3")):
            col = column(statistic, measure)
            mark = f" {BINARY_MARK}" if across[f"binary_{measure}"].all() else ""
            shown[f"{name}, {'any step' if measure == 'any' else 'end'}{mark}"] = [
                fmt_interval(*v) for v in across[[f"{col}_iqm", f"{col}_iqm_low", f"{col}_iqm_high"]].to_numpy()]
    if paper:
        shown["Paper IQM final [95 % CI]"] = [_paper_iqm(ctx, runs, label) for label in across["label"]]
    table = write_frame(shown, ctx.tables, f"curve_stats_{slug}_across_tasks", "IQM success (%) across tasks",
                        {c: "d" if c in ("tasks", "runs") else "" for c in shown.columns}, raw=across)
    parts.append("**Across tasks** (IQM over all runs of all tasks [95 % stratified-bootstrap CI], %)\n\n" + table)
    return "\n".join(parts)


def _curve_statistics(ctx: _Context, single: bool) -> str:
    """The paper's metric beside robust statistics, per start protocol: single-start groups or the others."""
    title = "## Single-start results\n\n" if single else "## The paper's metric beside robust statistics\n\n"
    groups = [(protocol, group) for protocol, group in protocol_groups(ctx.runs) if single_start(group).all() == single]
    if not groups:
        return ""
    text = title + (SINGLE_START_NOTE + "\n\n" if single else "")
    if "final_any" not in ctx.runs:
        return text + ctx.missing("No evaluation curves in this input (a final-success CSV without --curves-csv): "
                                  "no last-three mean, area under the curve or IQM of them.")
    for protocol, group in groups:
        text += f"### Starts: {describe(protocol)}\n\n" + _cell_tables(ctx, group, protocol_slug(protocol)) + "\n"
    paper = (" Paper final: the paper's final success, mean ± SEM over its seeds (`rankrl/data/paper_results.csv`), "
             "where these runs may be compared with it (section \"Comparison with the paper\"); the paper published no "
             "curves, so it has no last-three mean or AUC. Paper IQM final: the IQM of its final successes over the "
             "same tasks, with the same bootstrap." if any(_beside_paper(ctx, group) for _, group in groups) else "")
    return text + CURVE_STATS_METHODS.format(reps=ctx.bootstrap_reps, seed=ctx.seed) + paper + "\n"


def _paired_tests(ctx: _Context, stats: pd.DataFrame, comparisons: Sequence[Comparison]) -> str:
    text = "## Paired t-tests\n\n"
    if not comparisons:
        return text + ctx.missing(
            "No pair of configurations to test: the default tests compare PL with BT-Kwise at the same K, M and "
            "sampling, and this input has no such pair. The Oracle is the reference and is not tested against; "
            "`rankrl report --compare 'KEY vs KEY'` adds a test.")
    if stats.empty:
        return text + ctx.missing("No comparison had two or more matched seeds: no tests.")
    paper = ("\n\nPaper columns: the same tests, and their MDE, on the paper's per-seed final success "
             "(`rankrl/data/paper_results.csv`), with Holm's adjustment over the tests of the same family that the "
             "paper's data holds; empty where "
             "the paper lacks a side or these runs may not be compared with it (section \"Comparison with the "
             "paper\"). The paper's own Holm family was PL vs BT-Kwise at its nine K and task pairs."
             if "paper_p" in stats else "")
    return text + write_stats(stats, ctx.tables) + (
        "\nTwo-sided paired t-tests (`scipy.stats.ttest_rel`) with the seed as the unit: runs of the two "
        "configurations with the same seed form a pair, df = pairs − 1. p (Holm) is Holm's step-down adjustment "
        "(`statsmodels.stats.multitest.multipletests(method='holm')`) within each family; the default families are "
        "PL vs BT-Kwise at every K on every task, and PL and BT-Kwise vs BT-Pairwise at the same M, separately for "
        "each M and sampling. Δ mean is the first minus the second configuration.\n\n"
        f"MDE: the smallest difference in means these seeds could have detected: the difference that a two-sided "
        f"paired t-test of the n pairs detects with power {POWER} at level α / m, where α = {ALPHA} and m is the "
        f"number of defined tests in the family (a test with p below α / m is rejected by Holm's procedure whatever "
        f"the family's other tests give), given the standard deviation of the paired differences (ddof = 1). It is "
        f"the effect size d that `statsmodels.stats.power.TTestPower().solve_power` finds, times that standard "
        f"deviation. A difference smaller than the MDE is not detectable at this n."
        + paper + "\n")


def _aggregates(ctx: _Context) -> str:
    aggregates = aggregates_table(ctx.runs, ctx.bootstrap_reps, ctx.seed)
    shown = aggregates.assign(**{
        name: [fmt_interval(p, lo, hi)
               for p, lo, hi in zip(aggregates[stat], aggregates[f"{stat}_low"], aggregates[f"{stat}_high"])]
        for name, stat in (("IQM", "iqm"), ("Mean", "mean"))})
    table = write_frame(shown, ctx.tables, "aggregates", "IQM and mean final success (%), 95% stratified bootstrap CIs",
                        {"label": "", "tasks": "d", "runs": "d", "IQM": "", "Mean": ""}, raw=aggregates)
    ctx.report.figures.append(plots.aggregate_intervals(aggregates, ctx.labels, ctx.figure("aggregates")))
    profiles = {label: performance_profile(scores_by_task(ctx.runs, label), PROFILE_TAUS, ctx.bootstrap_reps, ctx.seed)
                for label in ctx.labels}
    ctx.report.figures.append(plots.performance_profiles(profiles, PROFILE_TAUS, ctx.labels,
                                                         ctx.figure("performance_profile"), profile_groups(ctx.runs)))
    return "## Aggregates across tasks\n\n" + table + (
        f"\nIQM: the mean of the middle 50 % of all runs of all tasks (25 % trimmed mean). Intervals: stratified "
        f"bootstrap with {ctx.bootstrap_reps} replicates (the rliable library: each task's runs are resampled with "
        f"replacement independently), 95 % percentile intervals, seed {ctx.seed}.\n\n"
        "![aggregates](figures/aggregates.png)\n\n![performance profile](figures/performance_profile.png)\n\n"
        "Performance profile: the fraction of runs whose final success exceeds τ, averaged over tasks, with "
        "stratified-bootstrap 95 % bands.\n")


def _teacher_cost(ctx: _Context) -> str:
    text = "## Teacher cost\n\n"
    if not has_metric(ctx.runs, "teacher_requests"):
        return text + ctx.missing("No teacher usage in this input: no cost table.")
    cost = cost_table(ctx.runs)
    shown = cost.copy()
    for name, spec in (("requests", ",.0f"), ("input_tokens", ",.0f"), ("cost", ",.2f")):
        shown[name] = [format(m, spec) if np.isnan(s) else f"{format(m, spec)} ± {format(s, spec)}"
                       for m, s in zip(cost[name], cost[f"{name}_sem"])]
    formats = {"label": "", "runs": "d", "requests": "", "input_tokens": "", "output_tokens": ",.0f", "cost": "",
               "cost_total": ",.2f", "success_per_1k_requests": ".2f"}
    table = write_frame(shown, ctx.tables, "teacher_cost", "Teacher usage per run", formats, raw=cost)
    ctx.report.figures.append(plots.teacher_cost(cost, ctx.labels, ctx.figure("teacher_cost")))
    return text + table + (
        "\nPer run (mean ± SEM over runs): teacher requests, input and output tokens, estimated cost (USD, from the "
        "price table the runs used); cost_total sums all runs; success per 1k requests is the mean final success "
        "(fraction) per 1000 teacher requests.\n\n" + _teacher_calls(ctx)
        + "![teacher cost](figures/teacher_cost.png)\n")


def _teacher_calls(ctx: _Context) -> str:
    """Teacher calls per run beside the paper's (its 182, 728 and 1,456)."""
    calls = calls_table(ctx.runs)

    def count(x: float) -> str:
        return DASH if pd.isna(x) else f"{x:,.0f}"

    shown = pd.DataFrame({
        "Method": calls["label"],
        "runs": calls["runs"],
        "calls per run": [count(lo) if lo == hi or pd.isna(lo) else f"{count(lo)}–{count(hi)}"
                          for lo, hi in zip(calls["calls_min"], calls["calls_max"])],
        "paper's protocol": [count(x) for x in calls["paper"]],
        "paper states": [count(x) for x in calls["paper_stated"]],
    })
    table = write_frame(shown, ctx.tables, "teacher_calls", "Teacher calls per run and the paper's",
                        {"Method": "", "runs": "d", "calls per run": "", "paper's protocol": "", "paper states": ""},
                        raw=calls)
    return ("**Teacher calls per run**\n\n" + table + "\nCalls per run: `summary.json`'s `teacher_requests` (a range "
            "where the runs differ; a simulated teacher counts the calls a VLM would need). Paper's protocol: one run "
            "of the configuration under the paper's schedule, 182 feedback iterations (200 of 500 steps, 18 of "
            "warm-up) × M × calls per query (2 for RL-VLM-F's analysis and label calls, else 1). Paper states: the "
            "counts the paper gives (PL with M = 1: 182 calls; BT-Pairwise: 728; RL-VLM-F: 1,456).\n\n")


def _label_quality(ctx: _Context) -> str:
    text = "## Label quality\n\n"
    if not has_metric(ctx.runs, "label_pairwise_accuracy"):
        return text + ctx.missing("No label audit in this input: no label-quality table.")
    quality = quality_table(ctx.runs)
    formats = {"label": "", "task": "", "n": "d", "label_pairwise_accuracy": ".3f",
               "label_pairwise_accuracy_sem": ".3f", "label_kendall_tau": ".3f", "label_top1_accuracy": ".3f",
               "reward_kendall_tau": ".3f"}
    table = write_frame(quality, ctx.tables, "label_quality", "Teacher agreement with ground truth", formats)
    ctx.report.figures.append(plots.label_quality(quality, ctx.labels, ordered_tasks(quality),
                                                  ctx.figure("label_quality")))
    return text + table + (
        "\nAgreement of the teacher's labels with the ground-truth progress order, averaged over a run's audited "
        "queries and then over seeds: pairwise accuracy (fraction of implied pairs ordered correctly), Kendall's τ, "
        "top-1 accuracy; reward τ is the learned reward's rank correlation with progress on held-out frames.\n\n"
        "![label quality](figures/label_quality.png)\n")


def _other_starts_note(ctx: _Context) -> str:
    """Why runs of the paper's cells are not compared with it ('' when every such run is)."""
    left_out = ctx.left_out_of_paper
    if left_out.empty:
        return ""
    parts = []
    single = left_out[left_out["reason"] == "single-start"]
    if not single.empty:
        parts.append(f"{len(single)} {'is a single-start result' if len(single) == 1 else 'are single-start results'} "
                     "(each evaluation one trajectory; section \"Single-start results\")")
    other = left_out[left_out["reason"] == "other starts"]
    if not other.empty:
        protocols = "; ".join(describe(protocol) for protocol, _ in protocol_groups(other))
        parts.append(f"{len(other)} started otherwise ({protocols}), and a difference would measure the start, "
                     "not the method")
    runs_word = "run" if len(left_out) == 1 else "runs"
    return (f"Not compared with the paper: {len(left_out)} {runs_word} of its cells: {'; '.join(parts)}. "
            f"Compared are runs with the `paper` preset's starts, {describe(paper_protocol())}.")


MEASURE_OF_METRIC = {"final_success_rate": "at any step", "final_success_rate_final": "at the episode's end"}


def _measure(ctx: _Context) -> str:
    """' (at any step)' or " (at the episode's end)" for run directories; '' for a CSV, which does not say."""
    return f" ({MEASURE_OF_METRIC[ctx.results.metric]})" if ctx.results.metric else ""


def _measure_note(ctx: _Context) -> str:
    if ctx.results.metric == "final_success_rate_final":
        return ("  Ours is success at the episode's end (`--metric final_success_rate_final`); the paper's is "
                "success at any step.")
    return ""


def _paper_comparison(ctx: _Context) -> str:
    text = "## Comparison with the paper\n\n"
    table = ctx.paper_table
    other_starts = _other_starts_note(ctx)
    if table.empty:
        return text + (other_starts or "No task and configuration of this input appears in the paper's tables.") + "\n"

    def num(x: float, spec: str) -> str:
        return DASH if pd.isna(x) else format(x, spec)

    shown = pd.DataFrame({
        "Method": table["label"],
        "Task": table["task"].map(task_title),
        "ours (n)": [f"{fmt_pct(m, e)} ({n})" for m, e, n in zip(table["ours_mean"], table["ours_sem"], table["ours_n"])],
        "paper (n)": [f"{fmt_pct(m, e)} ({n})"
                      for m, e, n in zip(table["paper_mean"], table["paper_sem"], table["paper_n"])],
        "Δ (pp)": [f"{100 * d:+.1f}" for d in table["difference"]],
        "Welch t": [num(t, ".2f") for t in table["t"]],
        "df": [num(d, ".1f") for d in table["df"]],
        "p": [num(p, ".3f") for p in table["p"]],
        "p (Holm)": [num(p, ".3f") for p in table["p_holm"]],
        "note": [f"undefined: {u}" if u else "" for u in table["undefined"]],
    })
    md = write_frame(shown, ctx.tables, "paper_comparison", "Final success (%): this report and the paper",
                     {c: "" for c in shown.columns}, raw=table)
    ctx.report.figures.append(plots.paper_comparison(table, ctx.figure("paper_comparison"), ctx.labels))
    return text + md + ("\nFinal success, mean ± SEM over seeds (n seeds); the paper's numbers are its appendix "
                        "per-seed tables (`rankrl/data/paper_results.csv`). Δ is ours minus the paper's. Welch's "
                        "two-sided t-test of our per-seed values against the paper's (`scipy.stats.ttest_ind(ours, "
                        "paper, equal_var=False)`), Welch–Satterthwaite df; p (Holm) adjusts over this table's tests. "
                        "The test is undefined (–) where a side has fewer than two seeds or neither side varies. "
                        "The configurations match by method, K and M only: the teacher is not compared (the "
                        "paper's was a VLM)." + _measure_note(ctx)
                        + (f"  {other_starts}" if other_starts else "")
                        + "\n\n![paper comparison](figures/paper_comparison.png)\n")


def _appendix(ctx: _Context) -> str:
    parts = ["## Appendix: final success by seed\n"]
    for task, table in write_per_seed(ctx.runs, ctx.tables).items():
        parts.append(f"### {task_title(task)}\n\n{table}")
    return "\n".join(parts)


# --------------------------------------------------------------------------- entry point


_TOP_LEVEL_OUTPUTS = ("report.md", "final_success.csv", "stats.csv", "runs.csv", "learning_curves.csv")


def _clear_previous_build(out: Path) -> None:
    """Remove what an earlier build wrote into ``out``, so a table or figure this build has no data for is not left stale.

    Only the report's own files go: the top-level outputs by name, and the tables
    (.csv, .tex) and figures (.png) in its ``tables/`` and ``figures/`` folders.
    """
    stale = [out / name for name in _TOP_LEVEL_OUTPUTS]
    stale += [*(out / "tables").glob("*.csv"), *(out / "tables").glob("*.tex"), *(out / "figures").glob("*.png")]
    for path in stale:
        path.unlink(missing_ok=True)


def _with_curve_stats(results: Results) -> pd.DataFrame:
    """The runs with their curve statistics (:data:`RUN_STAT_COLUMNS`) where the input has curves."""
    if results.curves is None or results.curves.empty:
        return results.runs
    runs = results.runs.merge(run_curve_stats(results.curves), on=RUN_KEYS, how="left")
    for measure in MEASURES:  # a run without evaluations has no binary evaluations
        runs[f"binary_{measure}"] = runs[f"binary_{measure}"].astype("boolean").fillna(False).astype(bool)
    return runs


def build_report(
    results: Results,
    out: str | Path,
    *,
    compare: Sequence[str] = (),
    paper: bool = True,
    bootstrap_reps: int = 2000,
    seed: int = 0,
) -> Report:
    """Write the report for ``results`` into ``out``; ``compare`` adds paired tests ("KEY vs KEY [@family]")."""
    out = Path(out)
    for directory in (out, out / "tables", out / "figures"):
        directory.mkdir(parents=True, exist_ok=True)
    _clear_previous_build(out)
    base = base_m(results.runs)
    runs = _ordered(add_labels(_with_curve_stats(results), base))
    comparisons = default_comparisons(runs, base) + [parse_comparison(text, base) for text in compare]
    report = Report(out)
    ctx = _Context(results, runs, base, ordered_labels(runs), ordered_tasks(runs), out, report, bootstrap_reps, seed,
                   paper)

    _csv_ints(runs[RESULT_COLUMNS + ["sampling", *PROTOCOL_COLUMNS]]).to_csv(out / "final_success.csv", index=False)
    extra = [c for c in METRIC_COLUMNS + RUN_STAT_COLUMNS + ["code", "run_dir"] if c in runs]
    _csv_ints(runs[RESULT_COLUMNS + ["sampling", *PROTOCOL_COLUMNS, "label"] + extra]).to_csv(out / "runs.csv",
                                                                                              index=False)
    report.stats = run_comparisons(runs, comparisons, base)
    if paper:
        left_out = set(zip(ctx.left_out_of_paper["task"], ctx.left_out_of_paper["key"]))
        report.stats = beside_paper(report.stats, run_comparisons(ctx.paper_runs, comparisons, base), left_out)
    report.stats.to_csv(out / "stats.csv", index=False)
    report.files += [out / "final_success.csv", out / "runs.csv", out / "stats.csv"]

    sections = [_header(ctx), _final_success(ctx), _learning_curves(ctx), _curve_statistics(ctx, single=False),
                _curve_statistics(ctx, single=True), _paired_tests(ctx, report.stats, comparisons),
                _aggregates(ctx), _teacher_cost(ctx), _label_quality(ctx)]
    sections = [section for section in sections if section]
    if paper:
        sections.append(_paper_comparison(ctx))
    sections.append(_appendix(ctx))
    (out / "report.md").write_text("\n".join(sections))
    report.files.append(out / "report.md")
    report.files += sorted((out / "tables").iterdir())
    return report
