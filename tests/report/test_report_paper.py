"""The paper's per-seed data file reproduces the paper's published tables and tests."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from rankrl.cli import main
from rankrl.report import paper_results

# The paper's Table "Primary Success Rates (%, Mean ± SEM across five seeds)", as printed.
PRIMARY = {
    "PL (K=3)": [(74, 10.7), (40, 16.4), (22, 5.6)],
    "PL (K=4)": [(86, 3.7), (48, 19.3), (41, 18.4)],
    "PL (K=5)": [(81, 10.2), (54, 13.2), (26, 6.2)],
    "BT-Kwise (K=3)": [(83, 3.4), (44, 18.7), (36, 13.2)],
    "BT-Kwise (K=4)": [(84, 9.1), (52, 16.0), (45, 8.2)],
    "BT-Kwise (K=5)": [(89, 7.1), (47, 22.0), (7, 4.4)],
    "BT-Pairwise": [(89, 5.1), (39, 20.5), (38, 15.9)],
    "RL-VLM-F": [(92, 4.9), (39, 16.2), (28, 12.3)],
    "Oracle": [(86, 10.4), (100, 0.0), (88, 8.0)],
}
TASKS = ("drawer-open", "door-close", "button-press")
# p-values the paper reports for PL vs BT-Kwise (Results, "Statistical Significance of Results").
PAPER_P = {("drawer-open", 3): 0.436, ("drawer-open", 4): 0.883, ("drawer-open", 5): 0.607,
           ("door-close", 3): 0.836, ("door-close", 4): 0.839, ("door-close", 5): 0.830,
           ("button-press", 3): 0.307, ("button-press", 4): 0.845, ("button-press", 5): 0.045}


@pytest.fixture(scope="module")
def paper_report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("paper") / "report"
    code = main(["report", "--from-csv", "paper", "--out", str(out), "--bootstrap-reps", "300",
                 "--compare", "pl-k3-m1 vs bt-pairwise-m4 @ablation", "--compare", "pl-k3-m1 vs rl-vlm-f-m4 @ablation"])
    assert code == 0
    return out


def test_data_file_holds_the_papers_tables():
    data = paper_results()
    assert len(data) == 3 * 9 * 5 + 10 + 3 + 6
    assert data["final_success"].between(0, 1).all()
    main_grid = data[(data["m"] == 4) | (data["method"] == "oracle")]
    assert main_grid.groupby(["task", "key"]).size().eq(5).all() and main_grid["key"].nunique() == 9
    ablation = data[(data["m"] == 1) & (data["sampling"] == "uniform")].groupby("method")["final_success"].mean()
    assert ablation["pl"] == pytest.approx(0.49) and ablation["bt-kwise"] == pytest.approx(0.55)
    diverse = data[data["sampling"] == "state-diverse"].groupby(["task", "m"])["final_success"].mean()
    assert round(100 * diverse[("drawer-open", 1)]) == 93  # "93% ± 7%"
    assert round(100 * diverse[("door-close", 1)]) == 25 and round(100 * diverse[("door-close", 5)]) == 62


def test_primary_table_reproduces_the_paper(paper_report):
    table = pd.read_csv(paper_report / "tables" / "primary_success.csv")
    for label, cells in PRIMARY.items():
        for task, (mean, sem) in zip(TASKS, cells):
            row = table[(table["task"] == task) & (table["label"] == label)].iloc[0]
            assert row["n"] == 5
            assert 100 * row["mean"] == pytest.approx(mean, abs=0.05)
            assert 100 * row["sem"] == pytest.approx(sem, abs=0.05)
    md = (paper_report / "report.md").read_text()
    assert "| PL (K=4) | 86.0 ± 3.7 |" in md
    assert r"PL ($K=4$) & $86.0 \pm 3.7$" in (paper_report / "tables" / "primary_success.tex").read_text()


def test_pl_vs_bt_kwise_tests_reproduce_the_paper(paper_report):
    stats = pd.read_csv(paper_report / "stats.csv")
    family = stats[stats["family"] == "PL vs BT-Kwise"]
    assert len(family) == 9
    for row in family.itertuples():
        assert round(row.p, 3) == PAPER_P[(row.task, row.k)], (row.task, row.k)
    button = family[(family["task"] == "button-press") & (family["k"] == 5)].iloc[0]
    assert round(button["t"], 3) == 2.881 and button["df"] == 4
    assert round(button["p"], 3) == 0.045 and round(button["p_holm"], 3) == 0.405


def test_ablation_comparisons_reproduce_the_paper(paper_report):
    stats = pd.read_csv(paper_report / "stats.csv")
    ablation = stats[stats["family"] == "ablation"].set_index("comparison")
    assert round(ablation.loc["PL (K=3, M=1) vs BT-Pairwise", "p"], 3) == 0.093
    assert round(ablation.loc["PL (K=3, M=1) vs RL-VLM-F", "p"], 3) == 0.116
    # The M = 1 PL vs BT-Kwise test is a family of its own, not part of the paper's nine.
    assert (stats["family"] == "PL vs BT-Kwise (M=1)").sum() == 1


def test_per_seed_tables_and_paper_comparison(paper_report):
    drawer = pd.read_csv(paper_report / "tables" / "per_seed_drawer-open.csv").set_index("label")
    assert list(drawer.loc["PL (K=4)", ["seed0", "seed1", "seed2", "seed3", "seed4"]]) == [0.85, 0.85, 0.80, 0.80, 1.0]
    comparison = pd.read_csv(paper_report / "tables" / "paper_comparison.csv")
    assert len(comparison) == 27 + 5 and comparison["difference"].abs().max() < 1e-12
    for name in ("final_success", "aggregates", "performance_profile", "paper_comparison"):
        assert (paper_report / "figures" / f"{name}.png").stat().st_size > 5000
