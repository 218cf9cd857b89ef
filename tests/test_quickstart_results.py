"""results/quickstart/ is what the quickstart preset makes today, and the README quotes it.

Issue 48: the README's quickstart curve and time come from committed files.  A change to the
quickstart preset that is not followed by new runs under results/quickstart/ fails the first
test; a README number that the files do not hold fails the others.
"""

from __future__ import annotations

import csv
import gzip
import json
import re
from pathlib import Path

import pytest

from rankrl.config import quickstart_preset
from rankrl.task_names import resolve_task
from test_published_results import as_saved, recorded_differences

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "quickstart"
RUN_NAME = re.compile(r"seed(\d+)-threads(\d+)")
README_ROW = re.compile(r"^\| (\d+) \| (\d+) \|((?: \d+ \|)+)", re.M)
README_TIME = re.compile(r"took (\d+) min (\d+) s of training")


def _runs() -> dict[tuple[int, int], Path]:
    runs = {}
    for run in sorted(p for p in RESULTS.iterdir() if p.is_dir()):
        match = RUN_NAME.fullmatch(run.name)
        assert match, f"results/quickstart/{run.name} is not named seedS-threadsT"
        runs[int(match[1]), int(match[2])] = run
    return runs


def _success_percent(run: Path) -> list[int]:
    with (run / "eval.csv").open() as f:
        return [round(100 * float(row["success_rate"])) for row in csv.DictReader(f)]


def _training_seconds(run: Path) -> float:
    """The iterations' wall time, summed over the run's log (startup excluded)."""
    lines = gzip.decompress((run / "metrics.jsonl.gz").read_bytes()).decode().splitlines()
    return sum(json.loads(line)["wall_seconds"] for line in lines if line.strip())


def _readme_quickstart() -> str:
    text = (ROOT / "README.md").read_text()
    start = text.index("The quickstart uses the simulated teacher")
    return text[start : text.index("\n## ", start)]


def test_every_published_quickstart_run_is_the_preset_of_today_at_its_seed():
    runs = _runs()
    assert {seed for seed, _ in runs} >= {0, 1, 2} and {threads for _, threads in runs} >= {1, 2}
    for (seed, _), run in runs.items():
        made = quickstart_preset()
        made.loop.seed = seed
        made.env.task = resolve_task(made.env.task)  # as validation writes it into config.json
        summary = json.loads((run / "summary.json").read_text())
        assert summary["status"] == "finished" and summary["env_steps"] == made.loop.total_steps, run.name
        differences = list(recorded_differences(as_saved(made), json.loads((run / "config.json").read_text())))
        assert not differences, f"{run.name}: (field, preset, published) {differences}: rerun it (docs/learning.md, section 10)"


def test_the_readme_curve_is_each_runs_eval_csv():
    rows = README_ROW.findall(_readme_quickstart())
    assert len(rows) == len(_runs()), "the README's quickstart table should have one row per published run"
    for seed, threads, cells in rows:
        quoted = [int(cell) for cell in cells.strip(" |").split(" | ")]
        assert quoted == _success_percent(_runs()[int(seed), int(threads)]), f"seed {seed}, {threads} threads"


def test_the_quickstart_ends_at_60_percent_or_more_on_every_published_seed_and_thread_count():
    for (seed, threads), run in _runs().items():
        assert _success_percent(run)[-1] >= 60, f"seed {seed}, {threads} threads: {_success_percent(run)}"


def test_the_readme_time_is_the_readme_commands_run():
    minutes, seconds = map(int, README_TIME.search(_readme_quickstart()).groups())
    measured = _training_seconds(_runs()[0, 2])
    assert abs(60 * minutes + seconds - measured) <= 1, f"the README says {minutes} min {seconds} s, the run took {measured:.0f} s"
