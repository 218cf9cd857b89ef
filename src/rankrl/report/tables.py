"""Tables: final success per configuration x task (mean ± SEM) and per seed; CSV, LaTeX and Markdown.

Numbers in the CSVs are fractions (0-1); LaTeX and Markdown show percent with one
decimal, like the paper.  The best learned-reward configuration of each task is
set in bold (Oracle is the reference, not a competitor).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import numpy as np
import pandas as pd

from rankrl.report.naming import method_rows, ordered_labels, ordered_tasks, task_title
from rankrl.report.stats import mean_sem

DASH = "–"


def fmt_pct(mean: float, sem: float) -> str:
    """``0.86, 0.0367 -> "86.0 ± 3.7"``; a lone value has no SEM."""
    if np.isnan(mean):
        return DASH
    if np.isnan(sem):
        return f"{100 * mean:.1f}"
    return f"{100 * mean:.1f} ± {100 * sem:.1f}"


def fmt_interval(point: float, low: float, high: float) -> str:
    """``0.9, 0.8, 1.0 -> "90.0 [80.0, 100.0]"``; unknown is a dash, a value without an interval stands alone."""
    if np.isnan(point):
        return DASH
    if np.isnan(low) or np.isnan(high):
        return f"{100 * point:.1f}"
    return f"{100 * point:.1f} [{100 * low:.1f}, {100 * high:.1f}]"


def summary_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Long table: one row per task and configuration with n, mean and SEM (fractions)."""
    rows = []
    for (task, label), group in runs.groupby(["task", "label"], sort=False):
        mean, sem = mean_sem(group["final_success"].to_numpy())
        first = group.iloc[0]
        rows.append({"task": task, "label": label, "method": first["method"], "k": first["k"], "m": first["m"],
                     "sampling": first["sampling"], "n": len(group), "mean": mean, "sem": sem, "order": first["order"]})
    table = pd.DataFrame(rows)
    table["task_order"] = table["task"].map({t: i for i, t in enumerate(ordered_tasks(runs))})
    return table.sort_values(["task_order", "order"]).drop(columns=["task_order", "order"]).reset_index(drop=True)


def _best(summary: pd.DataFrame) -> set[tuple[str, str]]:
    """(task, label) cells with the highest mean among the learned-reward configurations."""
    learned = summary[method_rows(summary, lambda spec: spec.learns_reward)]
    best = set()
    for task, group in learned.groupby("task"):
        top = group["mean"].max()
        best |= {(task, label) for label in group.loc[np.isclose(group["mean"], top), "label"]}
    return best


def primary_grid(runs: pd.DataFrame) -> tuple[list[str], list[str], dict[tuple[str, str], str], set]:
    """(row labels, tasks, formatted cells, bold cells) of the configuration x task table."""
    summary = summary_table(runs)
    cells = {(r.task, r.label): fmt_pct(r.mean, r.sem) for r in summary.itertuples()}
    return ordered_labels(runs), ordered_tasks(runs), cells, _best(summary)


def seed_grid(runs: pd.DataFrame, task: str) -> tuple[list[str], list[int], pd.DataFrame]:
    """(row labels, seeds, wide frame label x seed of fractions, with mean and sem columns) for one task."""
    here = runs[runs["task"] == task]
    seeds = sorted(int(s) for s in here["seed"].unique())
    wide = here.pivot(index="label", columns="seed", values="final_success")
    wide.columns = [int(c) for c in wide.columns]
    labels = [label for label in ordered_labels(runs) if label in wide.index]
    wide = wide.reindex(labels)[seeds]
    stats = [mean_sem(here.loc[here["label"] == label, "final_success"].to_numpy()) for label in labels]
    wide["mean"] = [s[0] for s in stats]
    wide["sem"] = [s[1] for s in stats]
    return labels, seeds, wide


# --------------------------------------------------------------------------- renderers


def markdown(header: Sequence[str], rows: Sequence[Sequence[str]], align: Optional[str] = None) -> str:
    align = align or "l" + "r" * (len(header) - 1)
    marks = {"l": ":---", "r": "---:", "c": ":---:"}
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(marks[a] for a in align) + " |"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


LATEX_ESCAPES = {"&": r"\&", "%": r"\%", "_": r"\_", "#": r"\#", "±": r"$\pm$", "τ": r"$\tau$", "Δ": r"$\Delta$"}


def latex_escape(text: str) -> str:
    for char, escaped in LATEX_ESCAPES.items():
        text = text.replace(char, escaped)
    return text


def _latex_label(label: str) -> str:
    """``PL (K=4)`` -> ``PL ($K=4$)``."""
    if "(" not in label:
        return latex_escape(label)
    name, inner = label.split(" (", 1)
    parts = [f"${p}$" if "=" in p else latex_escape(p) for p in inner.rstrip(")").split(", ")]
    return f"{latex_escape(name)} ({', '.join(parts)})"


def latex(header: Sequence[str], rows: Sequence[Sequence[str]], caption: str, label: str) -> str:
    """A ``table`` with a ``tabular`` (first column left, the rest centred), ``\\hline`` rules."""
    spec = "l" + "c" * (len(header) - 1)
    body = [" & ".join(row) + r" \\" for row in rows]
    return "\n".join([
        r"\begin{table}[H]",
        r"\centering",
        rf"\caption{{{latex_escape(caption)}}}",
        rf"\label{{{label}}}",
        rf"\begin{{tabular}}{{{spec}}}",
        r"\hline",
        " & ".join(rf"\textbf{{{h}}}" for h in header) + r" \\ \hline",
        *body,
        r"\hline",
        r"\end{tabular}",
        r"\end{table}",
        "",
    ])


def _latex_cell(text: str, bold: bool) -> str:
    if text == DASH:
        return "--"
    math = text.replace(" ± ", r" \pm ")
    return rf"$\mathbf{{{math}}}$" if bold else f"${math}$"


def write_grid(labels: Sequence[str], tasks: Sequence[str], cells: dict[tuple[str, str], str], bold: set, out: Path,
               name: str, caption: str) -> str:
    """``name``.tex of a configuration x task table of formatted cells (``bold``: (task, label) cells set
    in bold); returns the Markdown table."""
    header = ["Method"] + [task_title(t) for t in tasks]
    tex_rows = [[_latex_label(lb)] + [_latex_cell(cells.get((t, lb), DASH), (t, lb) in bold) for t in tasks]
                for lb in labels]
    (out / f"{name}.tex").write_text(latex(header, tex_rows, caption, f"tab:{name}"))
    md_rows = [[lb] + [(f"**{cells[(t, lb)]}**" if (t, lb) in bold else cells.get((t, lb), DASH)) for t in tasks]
               for lb in labels]
    return markdown(header, md_rows)


def write_primary(runs: pd.DataFrame, out: Path) -> str:
    """primary_success.{csv,tex}; returns the Markdown table."""
    summary_table(runs).to_csv(out / "primary_success.csv", index=False)
    labels, tasks, cells, bold = primary_grid(runs)
    return write_grid(labels, tasks, cells, bold, out, "primary_success",
                      "Final success rates (%, mean ± SEM across seeds)")


def write_per_seed(runs: pd.DataFrame, out: Path) -> dict[str, str]:
    """per_seed_<task>.{csv,tex}; returns the Markdown table per task."""
    tables = {}
    for task in ordered_tasks(runs):
        labels, seeds, wide = seed_grid(runs, task)
        wide.rename(columns={s: f"seed{s}" for s in seeds}).rename_axis("label").to_csv(out / f"per_seed_{task}.csv")
        header = ["Method"] + [f"Seed {s}" for s in seeds] + ["Mean ± SEM"]
        rows = []
        for label in labels:
            values = [DASH if np.isnan(wide.at[label, s]) else f"{100 * wide.at[label, s]:.0f}" for s in seeds]
            rows.append([label] + values + [fmt_pct(wide.at[label, "mean"], wide.at[label, "sem"])])
        tex_rows = [[_latex_label(r[0])] + [v if v != DASH else "--" for v in r[1:-1]] + [_latex_cell(r[-1], False)]
                    for r in rows]
        (out / f"per_seed_{task}.tex").write_text(
            latex(header, tex_rows, f"{task_title(task)} final success rates by seed (%)", f"tab:{task}_seed_results"))
        tables[task] = markdown(header, rows)
    return tables


def write_stats(stats: pd.DataFrame, out: Path) -> str:
    """paired_tests.tex; returns the Markdown table (stats.csv is written by the report itself).

    The paper's columns are shown when ``stats`` has them (:func:`rankrl.report.compare.beside_paper`).
    """
    paper = "paper_p" in stats
    header = ["Task", "Comparison", "n", "Δ mean (pp)", "t", "df", "p", "p (Holm)", "MDE (pp)", "Family"]
    header += ["paper Δ (pp)", "paper p", "paper p (Holm)", "paper MDE (pp)"] if paper else []

    def num(x: float, digits: int = 3) -> str:
        return DASH if pd.isna(x) else f"{x:.{digits}f}"

    rows = []
    for r in stats.itertuples():
        row = [task_title(r.task), r.comparison, str(r.n), num(100 * r.mean_diff, 1), num(r.t), str(r.df), num(r.p),
               num(r.p_holm), num(100 * r.mde, 1), r.family]
        if paper:
            row += [num(100 * r.paper_mean_diff, 1), num(r.paper_p), num(r.paper_p_holm), num(100 * r.paper_mde, 1)]
        rows.append(row)
    family = header.index("Family")
    tex_rows = [[latex_escape(c) if i in (0, family) else (_latex_vs(c) if i == 1 else c.replace(DASH, "--"))
                 for i, c in enumerate(row)] for row in rows]
    tex_header = ["Task", "Comparison", "$n$", r"$\Delta$ mean (pp)", "$t$", "df", "$p$", r"$p_{\mathrm{Holm}}$",
                  "MDE (pp)", "Family"]
    tex_header += [r"paper $\Delta$ (pp)", "paper $p$", r"paper $p_{\mathrm{Holm}}$", "paper MDE (pp)"] if paper else []
    (out / "paired_tests.tex").write_text(latex(tex_header, tex_rows, "Two-sided paired t-tests, seed as the unit",
                                                "tab:paired_tests"))
    return markdown(header, rows, "llrrrrrrrl" + "r" * (len(header) - family - 1))


def _latex_vs(text: str) -> str:
    return " vs ".join(_latex_label(side) for side in text.split(" vs "))


def write_frame(frame: pd.DataFrame, out: Path, name: str, caption: str, formats: dict[str, str],
                raw: Optional[pd.DataFrame] = None) -> str:
    """``name``.csv (``raw``, the unformatted numbers; default ``frame``) and ``name``.tex of the columns in
    ``formats`` (column -> format spec; strings pass through); returns the Markdown table."""
    (frame if raw is None else raw).to_csv(out / f"{name}.csv", index=False)
    shown = list(formats)

    def cell(value: object, spec: str) -> str:
        if isinstance(value, str):
            return value
        if value is None or pd.isna(value):  # type: ignore[arg-type]
            return DASH
        return format(value, spec) if spec else str(value)

    rows = [[cell(row[c], formats[c]) for c in shown] for _, row in frame.iterrows()]
    tex_rows = [[_latex_label(r[0])] + [latex_escape(v).replace(DASH, "--") for v in r[1:]] for r in rows]
    (out / f"{name}.tex").write_text(latex([latex_escape(c) for c in shown], tex_rows, caption, f"tab:{name}"))
    return markdown(shown, rows)
