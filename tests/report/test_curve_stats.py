"""Statistics of each run's learning curve (final, last three, area under the curve) and their summaries,
against hand computations on fabricated runs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import report_hand as hand
from report_runs import write_run

from rankrl.report import build_report, load_csv, load_run_dirs
from rankrl.report.curve_stats import is_binary, last_mean, normalised_auc, run_curve_stats
from rankrl.report.protocol import protocol_slug

STEPS = [10_000, 20_000, 30_000, 40_000]
# Drawer Open, Oracle, five seeds: success at any step and at the episode's end per evaluation
ANY = [[0.0, 0.5, 0.9, 1.0], [0.0, 0.1, 0.3, 0.2], [0.2, 0.6, 0.6, 0.8], [0.0, 0.0, 0.0, 0.05], [0.4, 0.9, 1.0, 0.95]]
END = [[0.0, 0.2, 0.5, 0.6], [0.0, 0.0, 0.1, 0.1], [0.1, 0.3, 0.2, 0.4], [0.0, 0.0, 0.0, 0.0], [0.2, 0.6, 0.9, 0.7]]
# Door Close, Oracle, three seeds, every evaluation 0 or 1 (like one trajectory per evaluation)
BINARY = [[0.0, 1.0, 1.0, 1.0], [0.0, 0.0, 1.0, 1.0], [0.0, 0.0, 0.0, 1.0]]
STARTS = {"init_states": "random", "hand_init": "metaworld", "eval_starts": "varied"}


def test_area_under_the_curve_is_the_trapezoid_over_the_step_range():
    assert normalised_auc([10_000, 20_000, 30_000], [0.0, 0.5, 1.0]) == pytest.approx(0.5)
    # uneven steps: (0 + 1) / 2 * 10k + (1 + 1) / 2 * 30k = 35k over 40k
    assert normalised_auc([0, 10_000, 40_000], [0.0, 1.0, 1.0]) == pytest.approx(35 / 40)
    assert normalised_auc(STEPS, ANY[0]) == pytest.approx(hand.trapezoid_area(STEPS, ANY[0]))
    assert math.isnan(normalised_auc([10_000], [1.0]))  # one evaluation spans no steps


def test_last_mean_and_binary():
    assert last_mean([0.0, 0.2, 0.4, 0.9]) == pytest.approx(0.5)
    assert math.isnan(last_mean([1.0, 1.0]))  # fewer than three evaluations
    assert is_binary([0.0, 1.0, 1.0]) and is_binary([0.0, 0.0])
    assert not is_binary([0.0, 0.95, 1.0]) and not is_binary([])


def test_run_curve_stats_sorts_by_step_and_reads_both_measures():
    curve = pd.DataFrame({"task": "drawer-open", "key": "oracle", "seed": 0, "env_step": [30_000, 10_000, 20_000],
                          "success_rate": [1.0, 0.0, 0.5], "success_rate_final": [0.5, 0.0, np.nan]})
    (row,) = run_curve_stats(curve).to_dict("records")
    assert (row["evaluations"], row["last_step"], row["final_any"], row["auc_any"]) == (3, 30_000, 1.0, 0.5)
    assert row["last3_any"] == pytest.approx(0.5)
    assert math.isnan(row["final_end"]) and not row["binary_end"]  # one unknown evaluation: nothing at the end


def fabricate(root: Path) -> Path:
    for seed, (any_step, end) in enumerate(zip(ANY, END)):
        write_run(root, "drawer-open", "oracle", seed, any_step[-1], curve=list(zip(STEPS, any_step)), curve_end=end,
                  **STARTS)
    for seed, curve in enumerate(BINARY):
        write_run(root, "door-close", "oracle", seed, curve[-1], curve=list(zip(STEPS, curve)), **STARTS)
    return root


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("curves")
    out = base / "report"
    build_report(load_run_dirs(fabricate(base / "runs")), out, bootstrap_reps=300)
    return out


def table(out: Path, part: str) -> pd.DataFrame:
    return pd.read_csv(out / "tables" / f"curve_stats_{protocol_slug(STARTS)}_{part}.csv")


@pytest.mark.parametrize("measure, curves", [("any", ANY), ("end", END)])
def test_each_cell_is_mean_sem_and_iqm_by_hand(report, measure, curves):
    row = table(report, measure).set_index("task").loc["drawer-open"]
    finals = [c[-1] for c in curves]
    last3 = [hand.mean(c[-3:]) for c in curves]
    auc = [hand.trapezoid_area(STEPS, c) for c in curves]
    for name, values in (("final", finals), ("last3", last3), ("auc", auc)):
        assert row[f"{name}_{measure}_mean"] == pytest.approx(hand.mean(values)), name
        assert row[f"{name}_{measure}_sem"] == pytest.approx(hand.sem(values)), name
    for name, values in (("final", finals), ("last3", last3)):
        # five seeds: the IQM drops the lowest and the highest, unlike the mean
        assert row[f"{name}_{measure}_iqm"] == pytest.approx(hand.iqm(values))
        assert hand.iqm(values) != pytest.approx(hand.mean(values))
        low, high = row[f"{name}_{measure}_iqm_low"], row[f"{name}_{measure}_iqm_high"]
        assert min(values) <= low < row[f"{name}_{measure}_iqm"] < high <= max(values)
    assert (row["n"], row["last_step_min"], row["last_step_max"]) == (5, 40_000, 40_000)
    assert not row[f"binary_{measure}"]


def test_the_across_tasks_iqm_pools_every_run_and_resamples_within_tasks(report):
    row = table(report, "across_tasks").set_index("label").loc["Oracle"]
    finals = [c[-1] for c in ANY] + [c[-1] for c in BINARY]
    assert (row["tasks"], row["runs"]) == (2, 8)
    assert row["final_any_iqm"] == pytest.approx(hand.iqm(finals))  # 8 runs: drop 2 at each end
    last3 = [hand.mean(c[-3:]) for c in END] + [hand.mean(c[-3:]) for c in BINARY]
    assert row["last3_end_iqm"] == pytest.approx(hand.iqm(last3))
    assert row["final_any_iqm_low"] <= row["final_any_iqm"] <= row["final_any_iqm_high"]


def test_binary_cells_are_marked_and_say_what_their_numbers_count(report):
    cells = table(report, "any").set_index("task")
    assert cells.loc["door-close", "binary_any"] and not cells.loc["drawer-open", "binary_any"]
    md = (report / "report.md").read_text()
    section = md.split("## The paper's metric beside robust statistics")[1].split("\n## ")[0]
    assert "| Oracle | Door Close † | 3 | 40,000 |" in section and "| Oracle | Drawer Open | 5 | 40,000 |" in section
    assert "† Every evaluation of every seed in this cell is 0 % or 100 %" in section
    # Door Close by hand: finals 1, 1, 1; last three 1, 2/3, 1/3 (66.7 ± 19.2); areas (2.5, 1.5, 0.5) / 3 intervals
    auc = [hand.trapezoid_area(STEPS, c) for c in BINARY]
    assert auc == pytest.approx([2.5 / 3, 1.5 / 3, 0.5 / 3])
    assert 100 * hand.sem([1, 2 / 3, 1 / 3]) == pytest.approx(19.245, abs=1e-3)
    assert f"| 100.0 ± 0.0 | 66.7 ± 19.2 | {100 * hand.mean(auc):.1f} ± {100 * hand.sem(auc):.1f} |" in section
    assert "## Single-start results" not in md  # varied evaluation starts: graded evaluations are possible


def test_runs_csv_carries_each_runs_curve_statistics(report):
    runs = pd.read_csv(report / "runs.csv").set_index(["task", "seed"])
    seed4 = runs.loc[("drawer-open", 4)]
    assert (seed4["final_any"], seed4["final_end"]) == (0.95, 0.7)
    assert seed4["last3_end"] == pytest.approx(hand.mean(END[4][-3:]))
    assert seed4["auc_any"] == pytest.approx(hand.trapezoid_area(STEPS, ANY[4]))
    assert (seed4["evaluations"], seed4["last_step"]) == (4, 40_000)


def test_the_csv_roundtrip_keeps_the_curve_statistics(report, tmp_path):
    again = tmp_path / "again"
    build_report(load_csv(report / "final_success.csv", report / "learning_curves.csv"), again, bootstrap_reps=300)
    for part in ("any", "end", "across_tasks"):
        pd.testing.assert_frame_equal(table(report, part), table(again, part))


def test_statistics_a_run_cannot_give_are_left_empty_for_its_cell(tmp_path):
    root = tmp_path / "runs"
    write_run(root, "drawer-open", "oracle", 0, 0.5, curve=[(10_000, 0.2), (20_000, 0.5)], **STARTS)  # two evaluations
    write_run(root, "drawer-open", "oracle", 1, 0.7, curve=[(10_000, 0.1), (20_000, 0.3), (30_000, 0.7)], **STARTS)
    write_run(root, "door-close", "oracle", 0, 0.4, curve=[(10_000, 0.4)], **STARTS)  # one evaluation
    out = tmp_path / "report"
    build_report(load_run_dirs(root), out, bootstrap_reps=100)
    cells = table(out, "any").set_index("task")
    assert cells.loc["drawer-open", "final_any_mean"] == pytest.approx(0.6)
    assert np.isnan(cells.loc["drawer-open", "last3_any_mean"]) and np.isnan(cells.loc["drawer-open", "last3_any_iqm"])
    assert cells.loc["drawer-open", "auc_any_mean"] == pytest.approx(
        hand.mean([0.35, hand.trapezoid_area([10_000, 20_000, 30_000], [0.1, 0.3, 0.7])]))
    assert np.isnan(cells.loc["door-close", "auc_any_mean"]) and cells.loc["door-close", "final_any_mean"] == 0.4
    assert (cells.loc["drawer-open", "last_step_min"], cells.loc["drawer-open", "last_step_max"]) == (20_000, 30_000)
    md = (out / "report.md").read_text()
    assert "| Oracle | Drawer Open | 2 | 20,000–30,000 | 60.0 ± 10.0 | – |" in md


def test_without_curves_the_section_says_what_is_missing(tmp_path):
    path = tmp_path / "final_success.csv"
    pd.DataFrame({"task": ["drawer-open"] * 2, "method": ["oracle"] * 2, "k": [None] * 2, "m": [None] * 2,
                  "seed": [0, 1], "final_success": [1.0, 0.5]}).to_csv(path, index=False)
    out = tmp_path / "report"
    built = build_report(load_csv(path), out, bootstrap_reps=100)
    section = (out / "report.md").read_text().split("## The paper's metric beside robust statistics")[1]
    assert section.split("\n## ")[0].strip().startswith("No evaluation curves in this input")
    assert any("no last-three mean" in note for note in built.notes)
    assert not list((out / "tables").glob("curve_stats_*"))
