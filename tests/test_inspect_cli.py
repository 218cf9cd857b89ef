"""``rankrl inspect``: a real run's timeline, a published run's evaluations, a live run, bad paths."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import pytest

from rankrl.cli import main
from rankrl.report.timeline import timeline
from rankrl.rundir import RunLock, read_summary
from rankrl.runlog import read_metrics


@pytest.fixture
def run(finished_tiny_run) -> Path:
    """A finished tiny PL run: two warm-up iterations, two of feedback, evaluations after iterations 2 and 4."""
    return finished_tiny_run[0]


def inspect(capsys, *args: str) -> tuple[int, str, str]:
    code = main(["inspect", *map(str, args)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_a_finished_run_shows_each_evaluation_with_training_between(run, capsys, tmp_path):
    code, out, _ = inspect(capsys, run, "--csv", tmp_path / "t.csv")
    assert code == 0
    assert "reach-v3, pl K=3 M=2, seed 0, 400 steps: finished at 400 steps" in out
    assert "warm-up: 2 trajectories" in out
    for header in ("success", "trained ok", "queries", "abstained", "reward τ", "entropy", "Q"):
        assert header in out
    rows = timeline(read_metrics(run))
    assert [r.env_step for r in rows] == [200, 400]
    summary = read_summary(run)
    # every training trajectory and every teacher query falls between two evaluations
    assert sum(r.trajectories for r in rows) == summary["training_trajectories"] == 2
    assert sum(r.queries for r in rows) == summary["teacher"]["queries"] > 0
    assert rows[-1].reward_kendall_tau == pytest.approx(summary["reward_kendall_tau"], nan_ok=True)
    assert rows[-1].entropy is not None and rows[-1].alpha > 0
    with (tmp_path / "t.csv").open(newline="") as f:
        assert [int(r["env_step"]) for r in csv.DictReader(f)] == [200, 400]


def test_a_published_run_shows_its_evaluations_only(run, capsys, tmp_path):
    published = tmp_path / "published"
    published.mkdir()
    for name in ("config.json", "eval.csv", "summary.json"):
        shutil.copy(run / name, published / name)
    code, out, _ = inspect(capsys, published)
    assert code == 0 and "has no metrics.jsonl" in out and "evaluation columns only" in out
    assert "400" in out and "queries" not in out and "moved the task's object" not in out
    assert "training trajectories after warm-up: " in out  # from summary.json


def test_a_run_being_trained_says_so(run, capsys, tmp_path):
    live = tmp_path / "live"
    shutil.copytree(run, live)
    (live / "summary.json").unlink()
    with RunLock(live):
        code, out, _ = inspect(capsys, live)
    assert code == 0 and "being trained now, by pid" in out and "newest checkpoint after iteration 4" in out


@pytest.mark.parametrize("make, message", [
    (lambda d: None, "no such run directory"),
    (lambda d: d.mkdir(), "not a run directory: it has no config.json"),
])  # fmt: skip
def test_a_path_without_a_run_is_a_clear_error(make, message, capsys, tmp_path):
    make(tmp_path / "x")
    code, _, err = inspect(capsys, tmp_path / "x")
    assert code == 2 and message in err and "Traceback" not in err


def test_an_unwritable_csv_path_is_a_clear_error(run, capsys, tmp_path):
    (tmp_path / "a-file").write_text("")
    code, _, err = inspect(capsys, run, "--csv", tmp_path / "a-file" / "t.csv")
    assert code == 2 and "--csv" in err and f"a file that can be written (File exists: {tmp_path / 'a-file'})" in err
    assert "Traceback" not in err and (tmp_path / "a-file").read_text() == ""
