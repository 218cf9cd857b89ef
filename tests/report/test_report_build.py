"""The report from fabricated run directories with known numbers: tables, tests, figures, CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import report_hand as hand
from PIL import Image
from report_runs import write_run

from rankrl.cli import main
from rankrl.errors import ConfigError
from rankrl.report import build_report, load_csv, load_run_dirs, paper_results
from rankrl.report.protocol import describe, paper_protocol

TASKS = ("drawer-open", "door-close")
SEEDS = (0, 1, 2, 3)
# (method, K) -> task -> final success per seed
FINAL = {
    ("pl", 3): {"drawer-open": [0.80, 0.60, 0.95, 0.40], "door-close": [0.10, 0.35, 0.50, 0.20]},
    ("bt-kwise", 3): {"drawer-open": [0.70, 0.65, 0.85, 0.20], "door-close": [0.05, 0.40, 0.30, 0.00]},
    ("pl", 4): {"drawer-open": [0.90, 0.85, 1.00, 0.75], "door-close": [0.60, 0.25, 0.45, 0.55]},
    ("bt-kwise", 4): {"drawer-open": [0.60, 0.90, 0.70, 0.50], "door-close": [0.55, 0.35, 0.15, 0.60]},
    ("bt-pairwise", None): {"drawer-open": [0.50, 0.75, 0.65, 0.55], "door-close": [0.20, 0.10, 0.40, 0.05]},
    ("oracle", None): {"drawer-open": [1.00, 0.95, 1.00, 0.90], "door-close": [1.00, 1.00, 0.95, 1.00]},
}
REQUESTS = {"pl": 100, "bt-kwise": 100, "bt-pairwise": 100, "oracle": 0}
FIGURES = ("final_success", "learning_curves", "aggregates", "performance_profile", "teacher_cost", "label_quality")


def label(method: str, k) -> str:
    return {"pl": f"PL (K={k})", "bt-kwise": f"BT-Kwise (K={k})", "bt-pairwise": "BT-Pairwise", "oracle": "Oracle"}[method]


def fabricate(root: Path) -> Path:
    for (method, k), per_task in FINAL.items():
        for task, values in per_task.items():
            for seed, value in zip(SEEDS, values):
                write_run(root, task, method, seed, value, k=k or 4,
                          curve=[(5000, value / 4), (10000, value / 2), (15000, value)],
                          requests=REQUESTS[method] * (k or 2), input_tokens=1000 * seed, cost=0.01 * (seed + 1),
                          pairwise_accuracy=None if method == "oracle" else 0.5 + 0.1 * seed)
    write_run(root, "drawer-open", "pl", 9, 0.0, k=3, finished=False)  # unfinished: listed, not counted
    return root


@pytest.fixture(scope="module")
def shared_runs(tmp_path_factory) -> Path:
    return fabricate(tmp_path_factory.mktemp("shared") / "runs")


@pytest.fixture
def runs_dir(tmp_path) -> Path:
    """A private copy, for tests that add runs."""
    return fabricate(tmp_path / "runs")


@pytest.fixture(scope="module")
def report(shared_runs: Path, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "report"
    return out, build_report(load_run_dirs(shared_runs), out, bootstrap_reps=300)


def test_final_success_csv_holds_every_finished_run(report):
    out, _ = report
    final = pd.read_csv(out / "final_success.csv")
    assert list(final.columns)[:6] == ["task", "method", "k", "m", "seed", "final_success"]
    got = {(r.task, r.method, None if pd.isna(r.k) else int(r.k), int(r.seed)): r.final_success
           for r in final.itertuples()}
    expected = {(task, method, k, seed): v for (method, k), per_task in FINAL.items()
                for task, values in per_task.items() for seed, v in zip(SEEDS, values)}
    assert got.keys() == expected.keys()
    for key, value in expected.items():
        assert got[key] == pytest.approx(value)
    assert final.loc[final["method"] == "oracle", "m"].isna().all()  # Oracle has no M
    assert final.loc[final["method"] == "bt-pairwise", "k"].isna().all()  # nor do pairs have a K


def test_primary_table_is_mean_and_sem_by_hand(report):
    out, _ = report
    table = pd.read_csv(out / "tables" / "primary_success.csv")
    assert len(table) == len(FINAL) * len(TASKS)
    for (method, k), per_task in FINAL.items():
        for task, values in per_task.items():
            row = table[(table["task"] == task) & (table["label"] == label(method, k))].iloc[0]
            assert row["n"] == len(values)
            assert row["mean"] == pytest.approx(hand.mean(values))
            assert row["sem"] == pytest.approx(hand.sem(values))
    tex = (out / "tables" / "primary_success.tex").read_text()
    values = FINAL[("pl", 4)]["drawer-open"]
    assert f"${100 * hand.mean(values):.1f} \\pm {100 * hand.sem(values):.1f}$" in tex or \
        f"$\\mathbf{{{100 * hand.mean(values):.1f} \\pm {100 * hand.sem(values):.1f}}}$" in tex
    md = (out / "report.md").read_text()
    assert f"{100 * hand.mean(values):.1f} ± {100 * hand.sem(values):.1f}" in md


def test_paired_tests_and_holm_by_hand(report):
    out, built = report
    stats = pd.read_csv(out / "stats.csv")
    assert list(stats.columns)[:7] == ["task", "k", "comparison", "t", "df", "p", "p_holm"]
    family = stats[stats["family"] == "PL vs BT-Kwise"]
    assert len(family) == 4  # 2 tasks x K in {3, 4}
    expected_p = []
    for row in family.itertuples():
        a, b = FINAL[("pl", row.k)][row.task], FINAL[("bt-kwise", row.k)][row.task]
        t, df, p = hand.paired_t(a, b)
        assert row.comparison == f"PL (K={row.k}) vs BT-Kwise (K={row.k})"
        assert row.t == pytest.approx(t) and row.df == df and row.p == pytest.approx(p)
        expected_p.append(p)
    np.testing.assert_allclose(family["p_holm"].to_numpy(), hand.holm(expected_p))
    assert built.stats is not None and (built.stats["family"] == "PL vs BT-Kwise").sum() == 4


def test_custom_comparison_is_its_own_holm_family(shared_runs, tmp_path):
    out = tmp_path / "custom"
    build_report(load_run_dirs(shared_runs), out, compare=["pl-k4 vs bt-pairwise", "pl-k3 vs bt-pairwise @ablation"],
                 bootstrap_reps=200)
    stats = pd.read_csv(out / "stats.csv")
    custom = stats[stats["family"] == "custom"]
    assert set(custom["comparison"]) == {"PL (K=4) vs BT-Pairwise"} and len(custom) == 2
    p = []
    for row in custom.itertuples():
        t, _, pv = hand.paired_t(FINAL[("pl", 4)][row.task], FINAL[("bt-pairwise", None)][row.task])
        assert row.t == pytest.approx(t)
        p.append(pv)
    np.testing.assert_allclose(custom["p_holm"].to_numpy(), hand.holm(p))
    assert (stats["family"] == "ablation").sum() == 2
    assert (stats[stats["family"] == "PL vs BT-Kwise"]["p_holm"].notna()).all()


def test_every_figure_is_written_and_not_blank(report):
    out, built = report
    for name in FIGURES:
        path = out / "figures" / f"{name}.png"
        assert path.exists() and path.stat().st_size > 5000, name
        pixels = np.asarray(Image.open(path).convert("RGB"))
        assert pixels.shape[0] > 200 and pixels.shape[1] > 200
        inked = (pixels < 245).any(axis=2).mean()  # fraction of pixels that are not (near) white
        assert 0.02 < inked < 0.9, f"{name} looks blank"
        assert f"figures/{name}.png" in (out / "report.md").read_text()
    assert {p.name for p in built.figures} >= {f"{n}.png" for n in FIGURES}


def test_cost_and_label_quality_tables(report):
    out, _ = report
    cost = pd.read_csv(out / "tables" / "teacher_cost.csv").set_index("label")
    for (method, k), per_task in FINAL.items():
        row = cost.loc[label(method, k)]
        assert row["runs"] == len(TASKS) * len(SEEDS)
        assert row["requests"] == pytest.approx(REQUESTS[method] * (k or 2))
        assert row["cost_total"] == pytest.approx(len(TASKS) * sum(0.01 * (s + 1) for s in SEEDS))
        success = hand.mean([v for values in per_task.values() for v in values])
        assert row["success"] == pytest.approx(success)
        if REQUESTS[method]:
            assert row["success_per_1k_requests"] == pytest.approx(1000 * success / (REQUESTS[method] * (k or 2)))
        else:
            assert np.isnan(row["success_per_1k_requests"])
    quality = pd.read_csv(out / "tables" / "label_quality.csv")
    assert "Oracle" not in set(quality["label"])
    accuracies = [0.5 + 0.1 * s for s in SEEDS]
    assert quality["label_pairwise_accuracy"].to_numpy() == pytest.approx(hand.mean(accuracies))
    assert quality["label_pairwise_accuracy_sem"].to_numpy() == pytest.approx(hand.sem(accuracies))


def test_learning_curves_csv_and_unfinished_runs(report):
    out, _ = report
    curves = pd.read_csv(out / "learning_curves.csv")
    assert len(curves) == 3 * len(FINAL) * len(TASKS) * len(SEEDS)
    last = curves[(curves["env_step"] == 15000) & (curves["method"] == "oracle") & (curves["task"] == "door-close")]
    assert sorted(last["success_rate"]) == sorted(FINAL[("oracle", None)]["door-close"])
    md = (out / "report.md").read_text()
    assert "1 unfinished runs are not included" in md and "s9" in md
    final = pd.read_csv(out / "final_success.csv")
    assert 9 not in set(final["seed"])


def test_from_csv_roundtrip_gives_the_same_statistics(report, tmp_path):
    out, _ = report
    again = tmp_path / "again"
    build_report(load_csv(out / "final_success.csv", out / "learning_curves.csv"), again, bootstrap_reps=300)
    first, second = pd.read_csv(out / "stats.csv"), pd.read_csv(again / "stats.csv")
    pd.testing.assert_frame_equal(first, second)
    assert (again / "figures" / "learning_curves.png").stat().st_size > 5000
    pd.testing.assert_frame_equal(pd.read_csv(out / "tables" / "aggregates.csv"),
                                  pd.read_csv(again / "tables" / "aggregates.csv"))


def test_cli_report_from_run_dirs(shared_runs, tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["report", str(shared_runs), "--out", str(out), "--bootstrap-reps", "200",
                 "--compare", "pl-k3 vs bt-pairwise"]) == 0
    assert (out / "report.md").exists() and (out / "stats.csv").exists()
    assert "PL (K=3) vs BT-Pairwise" in set(pd.read_csv(out / "stats.csv")["comparison"])


def test_cli_rejects_bad_input(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("task,method,seed,final_success\ndrawer-open,pl,0,0.5\n")
    assert main(["report", "--from-csv", str(bad), "--out", str(tmp_path / "r")]) == 2
    assert "missing ['k', 'm']" in capsys.readouterr().err
    percent = tmp_path / "percent.csv"
    percent.write_text("task,method,k,m,seed,final_success\ndrawer-open,pl,4,4,0,85\n")
    assert main(["report", "--from-csv", str(percent), "--out", str(tmp_path / "r")]) == 2
    assert "fraction in [0, 1]" in capsys.readouterr().err
    method = tmp_path / "method.csv"
    method.write_text("task,method,k,m,seed,final_success\ndrawer-open,plx,4,4,0,0.5\n")
    assert main(["report", "--from-csv", str(method), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "'plx'" in err and "bt-kwise" in err
    assert main(["report", "--out", str(tmp_path / "r")]) == 2  # neither RUNS_DIR nor --from-csv
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "r")]) == 2  # no finished runs
    assert "finished runs" in capsys.readouterr().err


def test_bad_comparison_and_duplicate_runs_are_refused(runs_dir, tmp_path):
    with pytest.raises(ConfigError, match="a K for pl"):
        build_report(load_run_dirs(runs_dir), tmp_path / "x", compare=["pl vs bt-pairwise"], bootstrap_reps=200)
    with pytest.raises(ConfigError, match="KEY vs KEY"):
        build_report(load_run_dirs(runs_dir), tmp_path / "y", compare=["pl-k4 bt-kwise-k4"], bootstrap_reps=200)
    duplicate = runs_dir / "again"
    duplicate.mkdir()
    write_run(duplicate, "drawer-open", "pl", 0, 0.3, k=3)
    with pytest.raises(ConfigError, match="one result per task, configuration and seed"):
        load_run_dirs(runs_dir)


def test_discovery_ignores_files_inside_runs_and_foreign_configs(runs_dir):
    before = load_run_dirs(runs_dir).runs
    some_run = sorted(runs_dir.glob("drawer-open-pl-*"))[0]
    (some_run / "checkpoints" / "ckpt-00002").mkdir(parents=True)
    (some_run / "checkpoints" / "ckpt-00002" / "config.json").write_text((some_run / "config.json").read_text())
    (runs_dir / "tool").mkdir()
    (runs_dir / "tool" / "config.json").write_text('{"editor": "vim"}')
    after = load_run_dirs(runs_dir)
    assert len(after.runs) == len(before) and len(after.unfinished) == 1


def test_each_run_names_the_commits_it_was_trained_at(tmp_path):
    def entry(commit, dirty=False):
        return {"git": {"commit": commit * 40, "dirty": dirty}, "packages": {}, "python": "3.11"}

    root = tmp_path / "runs"
    write_run(root, "drawer-open", "oracle", 0, 1.0, provenance=[entry("a")])
    write_run(root, "drawer-open", "oracle", 1, 1.0, provenance=[entry("a"), entry("b", dirty=True)])
    write_run(root, "drawer-open", "oracle", 2, 1.0, provenance=[{"git": None, "packages": {}, "python": "3.11"}])
    write_run(root, "drawer-open", "oracle", 3, 1.0)  # written before runs recorded their code
    out = tmp_path / "report"
    build_report(load_run_dirs(root), out, bootstrap_reps=100)

    runs = pd.read_csv(out / "runs.csv", keep_default_na=False).set_index("seed")
    assert runs.loc[0, "code"] == "a" * 12
    assert runs.loc[1, "code"] == f"{'a' * 12} -> {'b' * 12}+dirty"
    assert runs.loc[2, "code"] == "unknown"
    assert runs.loc[3, "code"] == ""
    header = (out / "report.md").read_text().split("## ")[0]
    assert f"`{'a' * 12}` (1)" in header and "`unknown` (1)" in header
    assert "1 older run does not record it" in header


def test_runs_csv_says_when_each_run_first_succeeded_in_training(tmp_path):
    root = tmp_path / "runs"
    training = {"training_trajectories": 182, "training_successes": 72, "first_training_success_step": 26500,
                "training_success_streak_from_step": 76000}
    write_run(root, "door-close", "pl", 0, 1.0, training=training)
    write_run(root, "door-close", "pl", 1, 0.0, training={**training, "training_successes": 0,
                                                          "first_training_success_step": None,
                                                          "training_success_streak_from_step": None})
    write_run(root, "door-close", "pl", 2, 1.0)  # written before summaries counted training successes
    out = tmp_path / "report"
    build_report(load_run_dirs(root), out, bootstrap_reps=100)

    runs = pd.read_csv(out / "runs.csv").set_index("seed")
    assert runs.loc[0, ["training_trajectories", "training_successes", "first_training_success_step",
                        "training_success_streak_from_step"]].tolist() == [182, 72, 26500, 76000]
    assert runs.loc[1, "training_successes"] == 0 and pd.isna(runs.loc[1, "first_training_success_step"])
    assert pd.isna(runs.loc[2, "training_trajectories"])


def test_paired_tests_say_why_there_are_none(tmp_path):
    def section(root: Path) -> str:
        out = tmp_path / f"report-{root.name}"
        build_report(load_run_dirs(root), out, bootstrap_reps=100)
        return (out / "report.md").read_text().split("## Paired t-tests")[1].split("## ")[0]

    reference = tmp_path / "reference"  # PL against the Oracle only: nothing is tested by default
    for seed in (0, 1):
        write_run(reference, "drawer-open", "pl", seed, 0.5)
        write_run(reference, "drawer-open", "oracle", seed, 1.0)
    text = section(reference)
    assert "No pair of configurations to test" in text and "--compare" in text

    unmatched = tmp_path / "unmatched"  # a PL vs BT-Kwise pair, but no seed in common
    write_run(unmatched, "drawer-open", "pl", 0, 0.5)
    write_run(unmatched, "drawer-open", "bt-kwise", 1, 0.4)
    text = section(unmatched)
    assert "No comparison had two or more matched seeds" in text and "No pair of configurations" not in text


def test_only_runs_from_the_paper_presets_starts_are_compared_with_it(tmp_path):
    """Single-start runs and runs from other starts get no paper row, no star, and a note that says why."""
    out = tmp_path / "report"  # every report goes here: a later one must not keep an earlier one's paper table
    paper = paper_protocol()
    starts = {"init_states": paper["init_states"], "hand_init": paper["hand_init"], "eval_starts": paper["eval_starts"]}

    def comparison(root: Path) -> str:
        build_report(load_run_dirs(root), out, bootstrap_reps=100)
        return (out / "report.md").read_text().split("## Comparison with the paper")[1].split("## ")[0]

    comparable = tmp_path / "comparable"
    for seed, value in enumerate((1.0, 0.8)):
        write_run(comparable, "drawer-open", "oracle", seed, value, **starts)
    text = comparison(comparable)
    (row,) = pd.read_csv(out / "tables" / "paper_comparison.csv").to_dict("records")
    assert (row["task"], row["key"], row["ours_n"]) == ("drawer-open", "oracle", 2)
    assert row["ours_mean"] == pytest.approx(0.9) and "Not compared" not in text
    t, df, p = hand.welch_t([1.0, 0.8], list(paper_results().query("task == 'drawer-open' and method == 'oracle'")
                                             ["final_success"]))
    assert (row["t"], row["df"], row["p"]) == pytest.approx((t, df, p))
    assert f"| {t:.2f} | {df:.1f} | {p:.3f} |" in text
    final = pd.read_csv(out / "final_success.csv")
    assert final[["init_states", "hand_init", "eval_starts"]].drop_duplicates().to_dict("records") == [starts]

    (out / "notes.md").write_text("mine")  # not the report's: a rebuild leaves it alone
    elsewhere = tmp_path / "elsewhere"
    other = "mt1" if paper["init_states"] != "mt1" else "random"
    for seed in (0, 1):
        write_run(elsewhere, "drawer-open", "oracle", seed, 0.1, **{**starts, "init_states": other})
    for seed in (0, 1, 2):
        write_run(elsewhere, "door-close", "oracle", seed, 1.0, init_states="fixed", eval_starts="training")
    write_run(elsewhere, "cartpole", "pl", 0, 1.0, m=3)  # not a paper cell: not counted as left out
    text = comparison(elsewhere)
    assert "Not compared with the paper: 5 runs of its cells: 3 are single-start results" in text
    assert f"2 started otherwise (env.init_states={other}," in text
    assert f"Compared are runs with the `paper` preset's starts, {describe(paper)}" in text
    assert not (out / "tables" / "paper_comparison.csv").exists()
    assert not (out / "figures" / "paper_comparison.png").exists() and (out / "notes.md").read_text() == "mine"
    curves = (out / "report.md").read_text().split("## Learning curves")[1].split("## ")[0]
    assert "carry no star" in curves and "Stars at 100,000 steps" not in curves

    again = tmp_path / "again"  # the report's own CSV says where the runs started, so they are still left out
    build_report(load_csv(out / "final_success.csv"), again, bootstrap_reps=100)
    assert "Not compared with the paper: 5 runs" in (again / "report.md").read_text()


def test_the_loader_reads_the_start_protocol_through_the_config_and_its_upgrade(tmp_path):
    """A config.json written before env.hand_init and eval.starts reads as it ran: a fixed start was RL-VLM-F's
    hand too, and evaluation started from the training start, so the run is a single-start result."""
    root = tmp_path / "runs"
    for seed in (0, 1):
        run = write_run(root, "drawer-open", "oracle", seed, 1.0, init_states="fixed",
                        curve=[(5000, 0.0), (10000, 1.0)])
        config = json.loads((run / "config.json").read_text())
        del config["env"]["hand_init"], config["eval"]["starts"]
        (run / "config.json").write_text(json.dumps(config))
    out = tmp_path / "report"
    build_report(load_run_dirs(root), out, bootstrap_reps=100)
    runs = pd.read_csv(out / "runs.csv")
    assert set(runs["hand_init"]) == {"rl-vlm-f"} and set(runs["eval_starts"]) == {"training"}
    md = (out / "report.md").read_text()
    assert "Starts: 2 runs with env.init_states=fixed, env.hand_init=rl-vlm-f, eval.starts=training " \
           "(single-start results" in md
    single = md.split("## Single-start results")[1].split("\n## ")[0]
    assert "each evaluation is one outcome, 0 or 100 %" in single and "| Oracle | Drawer Open † | 2 |" in single
    assert "## The paper's metric beside robust statistics" not in md
    assert "2 are single-start results" in md.split("## Comparison with the paper")[1]


@pytest.mark.parametrize("column, value, valid", [("init_states", "mt10", "'mt1'"), ("hand_init", "rlvlmf", "'rl-vlm-f'"),
                                                  ("eval_starts", "fixed", "'varied'")])
def test_a_csv_with_an_unknown_start_is_refused(tmp_path, column, value, valid):
    path = tmp_path / "final_success.csv"
    pd.DataFrame({"task": ["drawer-open"], "method": ["oracle"], "k": [None], "m": [None], "seed": [0],
                  "final_success": [1.0], column: [value]}).to_csv(path, index=False)
    with pytest.raises(ConfigError) as error:
        load_csv(path)
    assert column in str(error.value) and value in str(error.value) and valid in str(error.value)


def test_the_header_and_the_paper_comparison_name_the_measure(tmp_path):
    root = tmp_path / "runs"
    paper = paper_protocol()
    for seed, (any_step, end) in enumerate(((1.0, 0.5), (0.8, 0.2))):
        write_run(root, "drawer-open", "oracle", seed, any_step, curve=[(5000, 0.0), (10000, any_step)],
                  curve_end=[0.0, end], init_states=paper["init_states"], hand_init=paper["hand_init"],
                  eval_starts=paper["eval_starts"])
    for metric, measure in (("final_success_rate", "(at any step)"), ("final_success_rate_final", "(at the episode's end)")):
        out = tmp_path / metric
        build_report(load_run_dirs(root, metric), out, bootstrap_reps=100)
        md = (out / "report.md").read_text()
        assert f"counts as successes {measure}, in percent" in md.split("## ")[0]
        ours = pd.read_csv(out / "tables" / "paper_comparison.csv")["ours_mean"].item()
        assert ours == pytest.approx(0.9 if metric == "final_success_rate" else 0.35)
        said = "Ours is success at the episode's end" in md.split("## Comparison with the paper")[1]
        assert said == (metric == "final_success_rate_final")
