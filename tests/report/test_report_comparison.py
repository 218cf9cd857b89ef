"""Issue 45's report from fabricated runs of its grid (sweeps/compare-beta5.yaml and ablation-m1-beta5.yaml):
the paired-test families, the smallest detectable difference, the paper's numbers beside ours, the
teacher's agreement beside the success table, and the teacher calls beside the paper's, each by hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import report_hand as hand
from report_runs import write_run

from rankrl.report import build_report, load_run_dirs
from rankrl.report.paper import paper_results_path
from rankrl.report.stats import detectable_difference

D, C, B = "drawer-open", "door-close", "button-press"
TASKS = (D, C, B)
# (method, K, M) -> task -> final success per seed 0, 1, ...
FINAL = {
    ("pl", 4, 4): {D: [0.90, 0.85, 1.00, 0.75, 0.95], C: [0.60, 0.25, 0.45, 0.55, 0.70],
                   B: [0.40, 0.65, 0.20, 0.55, 0.35]},
    ("bt-kwise", 4, 4): {D: [0.80, 0.90, 0.70, 0.50, 0.85], C: [0.55, 0.35, 0.15, 0.60, 0.40],
                         B: [0.30, 0.45, 0.25, 0.60, 0.05]},
    ("bt-pairwise", None, 4): {D: [0.70, 0.75, 0.65, 0.55, 0.80], C: [0.20, 0.10, 0.40, 0.05, 0.30],
                               B: [0.10, 0.35, 0.30, 0.20, 0.15]},
    ("rl-vlm-f", None, 4): {D: [0.70, 0.75, 0.65]},
    ("pl", 3, 1): {D: [0.10, 0.60, 0.25, 0.90, 0.70]},
    ("bt-kwise", 3, 1): {D: [0.05, 0.85, 0.95, 0.20, 0.75]},
}
KEYS = {("pl", 4, 4): "pl-k4-m4", ("bt-kwise", 4, 4): "bt-kwise-k4-m4", ("bt-pairwise", None, 4): "bt-pairwise-m4",
        ("rl-vlm-f", None, 4): "rl-vlm-f-m4", ("pl", 3, 1): "pl-k3-m1", ("bt-kwise", 3, 1): "bt-kwise-k3-m1"}
SHORT_RUN = (D, "bt-kwise", 3, 1, 3)
"""One ablation run whose teacher made 180 calls, not 182 (as a spend cap would leave it)."""
PAPER_STARTS = {"init_states": "random", "hand_init": "rl-vlm-f", "eval_starts": "varied"}


def _calls(method: str, m: int) -> int:
    return 182 * m * (2 if method == "rl-vlm-f" else 1)


def _agreement(method: str, seed: int) -> float:
    return 0.70 + 0.02 * seed + (0.05 if method == "pl" else 0.0)


def fabricate(root: Path, **starts: str) -> Path:
    for (method, k, m), per_task in FINAL.items():
        for task, values in per_task.items():
            for seed, final in enumerate(values):
                calls = 180 if (task, method, k, m, seed) == SHORT_RUN else _calls(method, m)
                curve = [(70_000, max(final - 0.2, 0.0)), (80_000, max(final - 0.1, 0.0)), (90_000, final),
                         (100_000, final)]
                write_run(root, task, method, seed, final, k=k or 4, m=m, curve=curve, requests=calls,
                          pairwise_accuracy=_agreement(method, seed), overrides={"teacher.beta": 5.0},
                          **{**PAPER_STARTS, **starts})
    return root


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("issue45")
    out = base / "report"
    build_report(load_run_dirs(fabricate(base / "runs")), out, bootstrap_reps=200,
                 compare=["pl-k3-m1 vs bt-pairwise-m4 @ablation"])
    return out


def _paper(task: str, method: str, k: int | None, m: int) -> list[float]:
    raw = pd.read_csv(paper_results_path())
    rows = raw[(raw["task"] == task) & (raw["method"] == method) & (raw["m"] == m)
               & (raw["sampling"].fillna("uniform") == "uniform")]
    if k is not None:
        rows = rows[rows["k"] == k]
    return rows.sort_values("seed")["final_success"].tolist()


def _section(out: Path, heading: str) -> str:
    return (out / "report.md").read_text().split(heading, 1)[1].split("\n## ", 1)[0]


def _md_table(text: str, first_header: str) -> list[dict[str, str]]:
    """The rows of the first Markdown table in ``text`` whose header starts with ``first_header``."""
    lines = text[text.index(f"| {first_header} |"):].splitlines()
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = []
    for line in lines[2:]:
        if not line.startswith("|"):
            break
        rows.append(dict(zip(header, (c.strip() for c in line.strip("|").split("|")))))
    return rows


def _pct(values: list[float]) -> str:
    return f"{100 * hand.mean(values):.1f} ± {100 * hand.sem(values):.1f}"


def _family(stats: pd.DataFrame, name: str) -> pd.DataFrame:
    return stats[stats["family"] == name].reset_index(drop=True)


# --------------------------------------------------------------------------- the detectable difference


@pytest.mark.parametrize("n, alpha", [(5, 0.05), (5, 0.05 / 3), (5, 0.05 / 6), (3, 0.05), (10, 0.01)])
def test_the_detectable_difference_is_the_effect_of_power_08_times_the_sd(n, alpha):
    assert detectable_difference(0.2, n, alpha) == pytest.approx(0.2 * hand.detectable_effect(n, alpha, 0.8), rel=1e-5)
    assert detectable_difference(0.1, 5, 0.05) == pytest.approx(0.1 * 1.68200, rel=1e-4)  # n = 5, alpha = 0.05


def test_the_detectable_difference_is_undefined_without_spread_or_pairs():
    assert np.isnan(detectable_difference(0.0, 5, 0.05))
    assert np.isnan(detectable_difference(0.2, 1, 0.05))
    assert np.isnan(detectable_difference(float("nan"), 5, 0.05))


# --------------------------------------------------------------------------- the families


def _check_family(family: pd.DataFrame, pairs: list[tuple[str, tuple, tuple]]) -> None:
    """Each row's t, p and detectable difference by hand, and Holm over the family's tests."""
    assert len(family) == len(pairs)
    level = 0.05 / len(pairs)
    expected_p = []
    for row, (task, a, b) in zip(family.itertuples(), pairs):
        x, y = FINAL[a][task], FINAL[b][task]
        seeds = min(len(x), len(y))
        x, y = x[:seeds], y[:seeds]
        t, df, p = hand.paired_t(x, y)
        assert (row.task, row.key_a, row.key_b) == (task, KEYS[a], KEYS[b])
        assert row.t == pytest.approx(t) and row.df == df and row.p == pytest.approx(p) and row.n == seeds
        assert row.mean_diff == pytest.approx(hand.mean(x) - hand.mean(y))
        differences = [u - v for u, v in zip(x, y)]
        assert row.sd_diff == pytest.approx(hand.sd(differences))
        assert row.alpha_level == pytest.approx(level)
        assert row.mde == pytest.approx(hand.sd(differences) * hand.detectable_effect(seeds, level, 0.8), rel=1e-5)
        expected_p.append(p)
    np.testing.assert_allclose(family["p_holm"].to_numpy(), hand.holm(expected_p))


def test_pl_against_bt_kwise_per_task_with_holm_over_the_tasks(report):
    stats = pd.read_csv(report / "stats.csv")
    pl, kwise = ("pl", 4, 4), ("bt-kwise", 4, 4)
    _check_family(_family(stats, "PL vs BT-Kwise"), [(task, pl, kwise) for task in TASKS])
    _check_family(_family(stats, "PL vs BT-Kwise (M=1)"), [(D, ("pl", 3, 1), ("bt-kwise", 3, 1))])  # its own family


def test_pl_and_bt_kwise_against_bt_pairwise_form_their_own_family(report):
    stats = pd.read_csv(report / "stats.csv")
    pairwise = ("bt-pairwise", None, 4)
    _check_family(_family(stats, "vs BT-Pairwise"),
                  [(task, a, pairwise) for a in (("pl", 4, 4), ("bt-kwise", 4, 4)) for task in TASKS])
    _check_family(_family(stats, "ablation"), [(D, ("pl", 3, 1), pairwise)])
    assert set(stats["family"]) == {"PL vs BT-Kwise", "PL vs BT-Kwise (M=1)", "vs BT-Pairwise", "ablation"}
    assert not stats["comparison"].str.contains("RL-VLM-F").any()  # its labels are BT-Pairwise's here


def test_each_test_is_set_beside_the_same_test_on_the_papers_seeds(report):
    stats = pd.read_csv(report / "stats.csv")
    for name, pairs in (("PL vs BT-Kwise", [(t, ("pl", 4, 4), ("bt-kwise", 4, 4)) for t in TASKS]),
                        ("vs BT-Pairwise", [(t, a, ("bt-pairwise", None, 4)) for a in (("pl", 4, 4), ("bt-kwise", 4, 4))
                                            for t in TASKS]),
                        ("ablation", [(D, ("pl", 3, 1), ("bt-pairwise", None, 4))])):
        family = _family(stats, name)
        expected_p = []
        for row, (task, a, b) in zip(family.itertuples(), pairs):
            x, y = _paper(task, *a), _paper(task, *b)
            t, _, p = hand.paired_t(x, y)
            differences = [u - v for u, v in zip(x, y)]
            assert row.paper_n == 5 and row.paper_t == pytest.approx(t) and row.paper_p == pytest.approx(p)
            assert row.paper_mean_diff == pytest.approx(hand.mean(x) - hand.mean(y))
            assert row.paper_mde == pytest.approx(
                hand.sd(differences) * hand.detectable_effect(5, 0.05 / len(pairs), 0.8), rel=1e-5)
            expected_p.append(p)
        np.testing.assert_allclose(family["paper_p_holm"].to_numpy(), hand.holm(expected_p))
    ablation = _family(stats, "ablation").iloc[0]
    assert round(ablation.paper_p, 3) == 0.093  # the paper: "BT-Pairwise versus PL: paired t-test, p=0.093"
    shown = _md_table(_section(report, "## Paired t-tests"), "Task")
    row = next(r for r in shown if r["Comparison"] == "PL (K=4) vs BT-Pairwise" and r["Task"] == "Door Close")
    here = _family(stats, "vs BT-Pairwise").iloc[1]
    assert row["MDE (pp)"] == f"{100 * here.mde:.1f}" and row["paper p"] == f"{here.paper_p:.3f}"
    assert row["paper MDE (pp)"] == f"{100 * here.paper_mde:.1f}"


def test_a_test_without_spread_leaves_its_family_and_has_no_detectable_difference(tmp_path):
    root = tmp_path / "runs"
    finals = {(D, "pl"): [0.5, 0.6, 0.7, 0.8], (D, "bt-kwise"): [0.4, 0.5, 0.6, 0.7],  # always 0.1 apart
              (C, "pl"): [0.2, 0.9, 0.4, 0.6], (C, "bt-kwise"): [0.3, 0.5, 0.5, 0.1]}
    for (task, method), values in finals.items():
        for seed, final in enumerate(values):
            write_run(root, task, method, seed, final, overrides={"teacher.beta": 5.0}, **PAPER_STARTS)
    build_report(load_run_dirs(root), tmp_path / "report", bootstrap_reps=100, paper=False)
    stats = pd.read_csv(tmp_path / "report" / "stats.csv").set_index("task")
    assert np.isnan(stats.loc[D, "p"]) and np.isnan(stats.loc[D, "mde"]) and np.isnan(stats.loc[D, "alpha_level"])
    differences = [-0.1, 0.4, -0.1, 0.5]
    assert stats.loc[C, "alpha_level"] == 0.05  # the only defined test of its family
    assert stats.loc[C, "mde"] == pytest.approx(hand.sd(differences) * hand.detectable_effect(4, 0.05, 0.8), rel=1e-5)
    assert "paper_p" not in stats  # --no-paper


def test_runs_from_other_starts_get_no_paper_numbers(tmp_path):
    root = fabricate(tmp_path / "runs", init_states="fixed", eval_starts="training")
    build_report(load_run_dirs(root), tmp_path / "report", bootstrap_reps=100)
    stats = pd.read_csv(tmp_path / "report" / "stats.csv")
    assert stats["p"].notna().all() and stats["paper_p"].isna().all() and stats["paper_n"].isna().all()
    curves = _section(tmp_path / "report", "## Single-start results")
    assert "Paper final" not in curves and "Paper IQM" not in curves


# --------------------------------------------------------------------------- beside the success table


def test_the_teachers_agreement_is_shown_per_cell_beside_the_success_table(report):
    section = _section(report, "## Final success rate")
    assert section.index("Teacher's agreement with the true order (pairs)") > section.index("| PL (K=4) |")
    shown = {r["Method"]: r for r in _md_table(section.split("Teacher's agreement")[1], "Method")}
    table = pd.read_csv(report / "tables" / "teacher_agreement.csv")
    for (method, k, m), per_task in FINAL.items():
        label = {"pl": "PL", "bt-kwise": "BT-Kwise", "bt-pairwise": "BT-Pairwise", "rl-vlm-f": "RL-VLM-F"}[method]
        label += "" if k is None else f" (K={k}" + (", M=1)" if m == 1 else ")")
        for task in TASKS:
            title = " ".join(w.capitalize() for w in task.split("-"))
            if task not in per_task:
                assert shown[label][title] == "–"
                continue
            agreement = [_agreement(method, seed) for seed in range(len(per_task[task]))]
            assert shown[label][title] == _pct(agreement)
            row = table[(table["task"] == task) & (table["label"] == label)].iloc[0]
            assert row["label_pairwise_accuracy"] == pytest.approx(hand.mean(agreement))
            assert row["label_pairwise_accuracy_sem"] == pytest.approx(hand.sem(agreement))


def test_teacher_calls_per_run_are_set_beside_the_papers(report):
    calls = pd.read_csv(report / "tables" / "teacher_calls.csv").set_index("key")
    expected = {"pl-k4-m4": (728, 728, 728, None), "bt-kwise-k4-m4": (728, 728, 728, None),
                "bt-pairwise-m4": (728, 728, 728, 728), "rl-vlm-f-m4": (1456, 1456, 1456, 1456),
                "pl-k3-m1": (182, 182, 182, 182), "bt-kwise-k3-m1": (180, 182, 182, None)}
    for key, (low, high, protocol, stated) in expected.items():
        row = calls.loc[key]
        assert (row["calls_min"], row["calls_max"], row["paper"]) == (low, high, protocol)
        assert np.isnan(row["paper_stated"]) if stated is None else row["paper_stated"] == stated
    shown = {r["Method"]: r for r in _md_table(_section(report, "**Teacher calls per run**"), "Method")}
    assert shown["BT-Kwise (K=3, M=1)"]["calls per run"] == "180–182"
    assert (shown["PL (K=3, M=1)"]["calls per run"], shown["PL (K=3, M=1)"]["paper states"]) == ("182", "182")
    assert (shown["RL-VLM-F"]["paper's protocol"], shown["RL-VLM-F"]["paper states"]) == ("1,456", "1,456")
    assert shown["PL (K=4)"]["paper states"] == "–"


def test_the_last_three_mean_and_the_iqm_are_set_beside_the_papers_numbers(report):
    section = _section(report, "## The paper's metric beside robust statistics")
    cells = {(r["Method"], r["Task"]): r for r in _md_table(section, "Method")}
    pl = cells[("PL (K=4)", "Drawer Open")]
    values = FINAL[("pl", 4, 4)][D]
    last3 = [hand.mean([max(v - 0.1, 0.0), v, v]) for v in values]
    assert pl["Last 3"] == _pct(last3)
    assert pl["Paper final"] == _pct(_paper(D, "pl", 4, 4)) == "86.0 ± 3.7"
    assert cells[("BT-Pairwise", "Button Press")]["Paper final"] == _pct(_paper(B, "bt-pairwise", None, 4))
    end = section.split("**Success at the episode's end**")[1]
    assert "Paper final" not in end.split("**Across tasks**")[0]  # the paper measured success at any step
    across = {r["Method"]: r for r in _md_table(end.split("**Across tasks**")[1], "Method")}
    pooled = [v for task in TASKS for v in _paper(task, "pl", 4, 4)]
    assert across["PL (K=4)"]["Paper IQM final [95 % CI]"].startswith(f"{100 * hand.iqm(pooled):.1f} [")
    drawer_only = _paper(D, "rl-vlm-f", None, 4)  # RL-VLM-F ran on Drawer Open only: the paper's on it alone
    assert across["RL-VLM-F"]["Paper IQM final [95 % CI]"].startswith(f"{100 * hand.iqm(drawer_only):.1f} [")
