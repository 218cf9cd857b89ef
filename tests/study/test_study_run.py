"""A tiny study end to end: every cell in results.csv, the report and figures, and a resumed study's rows.

The grid has both reward inputs (the 48-px CNN and the state MLP), all three
methods and two teachers; fits run 4 epochs on a pool of a few dozen frames.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rankrl.cli import main
from rankrl.study.execute import RESULTS_FILE, STUDY_FILE, run_study
from rankrl.study.figures import FIGURES
from rankrl.study.grid import StudyGrid
from rankrl.study.results import ResultsFile, read_results, row_key
from study_tiny import tiny_settings

pytestmark = pytest.mark.slow

AXES = dict(tasks=["drawer-open"], inputs=["state", "image"], methods=["pl", "bt-kwise", "bt-pairwise"],
            ks=[2, 3], teachers=["rational", "mistake=0.2"], budgets=[6, 12], seeds=2)
CLI_AXES = ["--tasks", "drawer-open", "--inputs", "state", "image", "--k", "2", "3",
            "--teachers", "rational", "mistake=0.2", "--budgets", "6", "12", "--seeds", "2"]


@pytest.fixture(scope="module")
def grid():
    return StudyGrid.create(**AXES)


@pytest.fixture(scope="module")
def finished(grid, cache_dir, tmp_path_factory):
    """A study that ran through in one go."""
    settings = tiny_settings()
    out = tmp_path_factory.mktemp("finished")
    run_study(grid, settings, out, cache_dir, progress=False, note=lambda _: None)
    return out, settings


def test_results_csv_has_every_cell_once(grid, finished):
    out, _ = finished
    rows = ResultsFile(out / RESULTS_FILE).rows()
    keys = [row_key(r) for r in rows]
    assert keys == grid.cell_keys()  # complete, no duplicates, in the grid's order
    frame = read_results(out / RESULTS_FILE)
    assert np.all(frame["frames_shown"] == frame["queries"] * frame["k"])
    assert frame["kendall_tau"].between(-1, 1).all() and frame["top1_accuracy"].between(0, 1).all()
    assert (frame.loc[frame["teacher"] == "rational", "label_accuracy"] == 1.0).all()
    pairwise = frame[frame["method"] == "bt-pairwise"]
    assert pairwise["budget_frames"].isna().any() and pairwise["budget_frames"].notna().any()


def test_report_and_figures_are_written(finished):
    out, _ = finished
    assert main(["study", "label-efficiency", *CLI_AXES, "--out", str(out), "--report-only"]) == 0
    for name in FIGURES.values():
        assert (out / name).stat().st_size > 5_000, name
    report = (out / "report.md").read_text()
    for heading in ("### 1.", "### 2.", "### 3.", "Table 1.", "Table 2.", "Table 3."):
        assert heading in report
    assert "PL − BT-Pairwise" in report and "n/a [" not in report


def test_an_interrupted_study_continues_to_the_same_rows(grid, finished, cache_dir, tmp_path):
    out, settings = finished
    seen = []

    def stop_after_three_series(rows):
        seen.append(rows)
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(grid, settings, tmp_path, cache_dir, progress=False, on_rows=stop_after_three_series)
    partial = ResultsFile(tmp_path / RESULTS_FILE).rows()
    assert len(partial) == sum(len(r) for r in seen) < len(grid.cell_keys())
    with open(tmp_path / RESULTS_FILE, "a") as f:
        f.write("drawer-open,image,pl,3,rational,0,")  # a row cut off by a kill

    run = run_study(grid, settings, tmp_path, cache_dir, progress=False)
    assert run.cells_before == len(partial) and run.cells_computed == len(grid.cell_keys()) - len(partial)
    assert (tmp_path / RESULTS_FILE).read_text() == (out / RESULTS_FILE).read_text()
    runs = json.loads((tmp_path / STUDY_FILE).read_text())["runs"]
    assert [r["completed"] for r in runs] == [False, True]


def test_a_study_directory_keeps_its_settings(grid, finished, cache_dir):
    import dataclasses

    from rankrl.errors import ConfigError

    out, settings = finished
    changed = dataclasses.replace(settings, fit=dataclasses.replace(settings.fit, epochs=5))
    with pytest.raises(ConfigError, match="fit.epochs: 4 -> 5"):
        run_study(grid, changed, out, cache_dir, progress=False)


def test_two_studies_never_write_one_directory(grid, finished, cache_dir):
    from rankrl.errors import ConfigError
    from rankrl.study.execute import _exclusive

    out, settings = finished
    with _exclusive(out):  # as if another study were running there
        with pytest.raises(ConfigError, match="no other running study"):
            run_study(grid, settings, out, cache_dir, progress=False)
