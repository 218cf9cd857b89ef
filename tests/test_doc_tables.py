"""The success tables in the docs say what the published runs' eval.csv say.

A table is checked where its header has step columns (``10k``, ``2.5k``) and a row links one
published run directory (``results/.../seedN/`` relative to the doc, holding an ``eval.csv``): each step cell of
that row must read ``A / B``, the run's success at any step and at the episode's end at that
step, in whole percent.  Rows that link a folder of several runs are not checked.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN_LINK = re.compile(r"\]\(((?:\.\./)*)(results/[^)]+?)/?\)")
"""A link into results/ from the doc's own folder: (the ``../`` that climb to the root, the path from there)."""
STEP_HEADER = re.compile(r"^(\d+(?:\.\d+)?)k$")


def markdown_tables(text: str) -> list[list[list[str]]]:
    """Every table of ``text``, as rows of stripped cells (the separator row left out)."""
    tables, rows = [], []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not all(set(c) <= set("-: ") for c in cells):
                rows.append(cells)
        elif rows:
            tables.append(rows)
            rows = []
    return tables


def success_cell(row: dict[str, str]) -> str:
    return f"{round(100 * float(row['success_rate']))} / {round(100 * float(row['success_rate_final']))}"


def checked_rows(doc: Path) -> list[tuple[str, Path, dict[int, str]]]:
    """``(link, run directory, {env step: cell})`` for every row of ``doc`` that the module checks."""
    found = []
    for header, *rows in markdown_tables(doc.read_text()):
        steps = {i: round(float(m.group(1)) * 1000) for i, h in enumerate(header) if (m := STEP_HEADER.match(h))}
        for row in rows:
            link = RUN_LINK.search(" | ".join(row))
            run = (doc.parent / link.group(1) / link.group(2)).resolve() if link else None
            if steps and run and (run / "eval.csv").is_file():
                found.append((link.group(2), run, {step: row[i] for i, step in steps.items()}))
    return found


def mismatches(doc: Path) -> list[str]:
    """One line per checked row whose cells differ from its run's eval.csv."""
    lines = []
    for link, run, cells in checked_rows(doc):
        evals = {int(r["env_step"]): r for r in csv.DictReader((run / "eval.csv").open())}
        wrong = {step: (cell, success_cell(evals[step]) if step in evals else "no evaluation")
                 for step, cell in cells.items()
                 if step not in evals or cell != success_cell(evals[step])}
        if wrong:
            lines.append(f"{doc.name}, {link}: (doc, eval.csv) by step {wrong}")
    return lines


DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def test_the_varied_start_table_is_checked():
    runs = [link for link, _, _ in checked_rows(ROOT / "docs" / "learning.md")]
    assert "results/varied/drawer-open/oracle/seed0" in runs


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_every_linked_run_row_matches_its_eval_csv(doc):
    assert mismatches(doc) == []


def test_a_wrong_or_missing_cell_is_found(tmp_path):
    run = tmp_path / "results" / "x" / "seed0"
    run.mkdir(parents=True)
    (run / "eval.csv").write_text("env_step,success_rate,success_rate_final\n10000,0.35,0.1\n")
    (tmp_path / "docs").mkdir()
    doc = tmp_path / "docs" / "a.md"
    row = "| a | {} | {} | [x](../results/x/seed0/) |"
    doc.write_text("| run | 10k | 20k | files |\n|---|---|---|---|\n" + row.format("35 / 10", "") + "\n")
    assert mismatches(doc) == ["a.md, results/x/seed0: (doc, eval.csv) by step {20000: ('', 'no evaluation')}"]
    doc.write_text("| run | 10k | files |\n|---|---|---|\n| a | 35 / 0 | [x](../results/x/seed0/) |\n")
    assert mismatches(doc) == ["a.md, results/x/seed0: (doc, eval.csv) by step {10000: ('35 / 0', '35 / 10')}"]
    doc.write_text("| run | 10k | files |\n|---|---|---|\n| a | 35 / 10 | [x](../results/x/seed0/) |\n")
    assert mismatches(doc) == []
