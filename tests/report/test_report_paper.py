"""The paper's per-seed data file reproduces the paper's published tables and tests, and a report built
from it with one seed changed moves by exactly the amounts computed here by hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from report_hand import holm as hand_holm
from report_hand import mean as hand_mean
from report_hand import paired_t as hand_paired_t
from report_hand import sem as hand_sem
from report_hand import welch_t as hand_welch_t

from rankrl.cli import main
from rankrl.report import paper_results
from rankrl.report.paper import paper_results_path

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


# One known change to the input: Drawer Open, PL (K=4), seed 0 from 0.85 to 0.60. Every number the
# report prints for that cell must move by a hand-computable amount; every other cell must stay the paper's.
PERTURBED = ("drawer-open", "pl", 4, 0)
PERTURBED_SEEDS = [0.60, 0.85, 0.80, 0.80, 1.00]


def _raw() -> pd.DataFrame:
    return pd.read_csv(Path(paper_results_path()))


def _is_perturbed(raw: pd.DataFrame) -> pd.Series:
    task, method, k, seed = PERTURBED
    return ((raw["task"] == task) & (raw["method"] == method) & (raw["k"] == k) & (raw["m"] == 4)
            & (raw["seed"] == seed))


@pytest.fixture(scope="module")
def paper_report(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("paper")
    raw = _raw()
    assert _is_perturbed(raw).sum() == 1 and raw.loc[_is_perturbed(raw), "final_success"].item() == 0.85
    raw.loc[_is_perturbed(raw), "final_success"] = 0.60
    raw.to_csv(base / "perturbed.csv", index=False)
    out = base / "report"
    code = main(["report", "--from-csv", str(base / "perturbed.csv"), "--out", str(out), "--bootstrap-reps", "100",
                 "--compare", "pl-k3-m1 vs bt-pairwise-m4 @ablation", "--compare", "pl-k3-m1 vs rl-vlm-f-m4 @ablation"])
    assert code == 0
    return out


def _seeds(task: str, method: str, k: int | None) -> list[float]:
    """The unperturbed per-seed success of one cell of the main grid (``k=None``: Oracle)."""
    raw = _raw()
    if k is None:
        rows = raw[(raw["task"] == task) & (raw["method"] == method)]
    else:
        rows = raw[(raw["task"] == task) & (raw["method"] == method) & (raw["k"] == k) & (raw["m"] == 4)]
    return rows.sort_values("seed")["final_success"].tolist()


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
            if (task, label) == ("drawer-open", "PL (K=4)"):  # the perturbed cell: 86.0 ± 3.7 -> 81.0 ± SEM by hand
                mean, sem = 100 * hand_mean(PERTURBED_SEEDS), 100 * hand_sem(PERTURBED_SEEDS)
                assert mean == pytest.approx(81.0)
            assert 100 * row["mean"] == pytest.approx(mean, abs=0.05)
            assert 100 * row["sem"] == pytest.approx(sem, abs=0.05)
    md = (paper_report / "report.md").read_text()
    assert 100 * hand_sem(PERTURBED_SEEDS) == pytest.approx(6.40, abs=0.005)
    assert "| PL (K=4) | 81.0 ± 6.4 |" in md
    assert r"PL ($K=4$) & $81.0 \pm 6.4$" in (paper_report / "tables" / "primary_success.tex").read_text()


def test_pl_vs_bt_kwise_tests_reproduce_the_paper(paper_report):
    stats = pd.read_csv(paper_report / "stats.csv")
    family = stats[stats["family"] == "PL vs BT-Kwise"]
    assert len(family) == 9
    # The perturbed pair by hand; the other eight are the paper's.
    t, df, p = hand_paired_t(PERTURBED_SEEDS, _seeds("drawer-open", "bt-kwise", 4))
    expected_p = {**PAPER_P, ("drawer-open", 4): p}
    for row in family.itertuples():
        assert row.p == pytest.approx(expected_p[(row.task, row.k)], abs=5e-4), (row.task, row.k)
    drawer = family[(family["task"] == "drawer-open") & (family["k"] == 4)].iloc[0]
    assert drawer["t"] == pytest.approx(t, rel=1e-9) and drawer["df"] == df == 4
    assert drawer["p"] == pytest.approx(p, rel=1e-9) and round(p, 3) != PAPER_P[("drawer-open", 4)]
    exact_p = [hand_paired_t(_seeds(r.task, "pl", r.k) if (r.task, r.k) != ("drawer-open", 4) else PERTURBED_SEEDS,
                             _seeds(r.task, "bt-kwise", r.k))[2] for r in family.itertuples()]
    np.testing.assert_allclose(family["p_holm"], hand_holm(exact_p), rtol=1e-9)
    button = family[(family["task"] == "button-press") & (family["k"] == 5)].iloc[0]
    assert round(button["t"], 3) == 2.881 and button["df"] == 4 and round(button["p"], 3) == 0.045


def test_ablation_comparisons_reproduce_the_paper(paper_report):
    stats = pd.read_csv(paper_report / "stats.csv")
    ablation = stats[stats["family"] == "ablation"].set_index("comparison")
    assert round(ablation.loc["PL (K=3, M=1) vs BT-Pairwise", "p"], 3) == 0.093
    assert round(ablation.loc["PL (K=3, M=1) vs RL-VLM-F", "p"], 3) == 0.116
    # The M = 1 PL vs BT-Kwise test is a family of its own, not part of the paper's nine.
    assert (stats["family"] == "PL vs BT-Kwise (M=1)").sum() == 1


def test_per_seed_tables_and_paper_comparison(paper_report):
    drawer = pd.read_csv(paper_report / "tables" / "per_seed_drawer-open.csv").set_index("label")
    assert list(drawer.loc["PL (K=4)", ["seed0", "seed1", "seed2", "seed3", "seed4"]]) == PERTURBED_SEEDS
    comparison = pd.read_csv(paper_report / "tables" / "paper_comparison.csv")
    assert len(comparison) == 27 + 5
    changed = (comparison["task"] == "drawer-open") & (comparison["label"] == "PL (K=4)")
    assert changed.sum() == 1
    row = comparison[changed].iloc[0]
    # ours - paper = (0.60 - 0.85) / 5, and Welch's test of the five perturbed seeds against the paper's five
    assert row["difference"] == pytest.approx(-0.05, abs=1e-12)
    paper_seeds = [0.85, 0.85, 0.80, 0.80, 1.00]
    assert row["paper_mean"] == pytest.approx(0.86) and row["paper_sem"] == pytest.approx(hand_sem(paper_seeds))
    assert (row["t"], row["df"], row["p"]) == pytest.approx(hand_welch_t(PERTURBED_SEEDS, paper_seeds))
    # every other cell is the paper against itself: no difference, t = 0 and p = 1, or no test where no seed varies
    same = comparison[~changed]
    assert same["difference"].abs().max() < 1e-12
    constant = same["undefined"].fillna("") != ""
    assert set(same.loc[constant, "undefined"]) == {"no variation on either side"}
    assert set(zip(same.loc[constant, "task"], same.loc[constant, "label"])) == {("door-close", "Oracle")}
    assert same.loc[~constant, "t"].abs().max() < 1e-9 and np.allclose(same.loc[~constant, "p"], 1.0)
    for name in ("final_success", "aggregates", "performance_profile", "paper_comparison"):
        assert (paper_report / "figures" / f"{name}.png").stat().st_size > 5000


def test_aggregates_are_the_iqm_and_mean_by_hand(paper_report):
    aggregates = pd.read_csv(paper_report / "tables" / "aggregates.csv").set_index("label")
    runs = PERTURBED_SEEDS + _seeds("door-close", "pl", 4) + _seeds("button-press", "pl", 4)
    middle = sorted(runs)[3:12]  # 15 runs: drop int(0.25 * 15) = 3 at each end
    pl4 = aggregates.loc["PL (K=4)"]
    assert pl4["runs"] == 15 and pl4["tasks"] == 3
    assert pl4["iqm"] == pytest.approx(sum(middle) / 9, abs=1e-12)
    assert pl4["mean"] == pytest.approx(sum(runs) / 15, abs=1e-12)
    assert pl4["iqm_low"] <= pl4["iqm"] <= pl4["iqm_high"] and pl4["iqm_high"] > pl4["iqm_low"]
    oracle = sum((_seeds(task, "oracle", None) for task in TASKS), [])
    assert aggregates.loc["Oracle", "mean"] == pytest.approx(sum(oracle) / 15, abs=1e-12)
