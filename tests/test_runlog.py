"""The run directory's logs: what is written, and how a resume cuts them back."""

from __future__ import annotations

import csv
import json

from rankrl.config import LogConfig
from rankrl.runlog import RunLog, flatten, read_eval, read_metrics, training_successes


def _row(it):
    return {"env_step": (it + 1) * 100, "iteration": it, "success_rate": 0.5, "success_rate_final": 0.25,
            "mean_return": 1.0, "mean_final_progress": 0.1, "episodes": 2}


def test_logs_are_written_and_cut_back_on_resume(tmp_path):
    log = RunLog(tmp_path, LogConfig(tensorboard=False), {"a": 1})
    for it in range(6):
        log.log_iteration({"iteration": it, "env_step": (it + 1) * 100, "sac": {"q": float(it)}})
        if it % 2 == 1:
            log.log_eval(_row(it))
    log.write_summary({"status": "finished", "tau": float("nan")})
    log.close()
    assert json.loads((tmp_path / "summary.json").read_text())["tau"] is None  # NaN is not JSON
    assert json.loads((tmp_path / "config.json").read_text()) == {"a": 1}

    # a run killed after its checkpoint at iteration 3 resumes there: later lines go
    RunLog(tmp_path, LogConfig(tensorboard=False), {"a": 1}, resume_iteration=3).close()
    lines = [json.loads(x) for x in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [x["iteration"] for x in lines] == [0, 1, 2]
    assert [int(r["iteration"]) for r in read_eval(tmp_path)] == [1]
    assert not (tmp_path / "summary.json").exists()


def test_a_fresh_run_starts_clean(tmp_path):
    (tmp_path / "metrics.jsonl").write_text('{"iteration": 9}\n')
    RunLog(tmp_path, LogConfig(tensorboard=False), {}).close()
    assert not (tmp_path / "metrics.jsonl").exists()
    with (tmp_path / "eval.csv").open() as f:
        assert next(csv.reader(f))[:3] == ["env_step", "iteration", "success_rate"]


def test_flatten_keeps_numeric_leaves():
    assert flatten({"a": {"b": 1, "c": "x", "d": None}, "e": 2.5, "f": True}) == {"a/b": 1.0, "e": 2.5}


def _trajectory(it, success, phase="feedback"):
    return {"iteration": it, "phase": phase, "env_step": (it + 1) * 500, "episode_success": success}


def test_training_successes_count_after_warm_up_and_find_the_final_streak():
    lines = [_trajectory(0, 1.0, "warmup"), _trajectory(1, 0.0), _trajectory(2, 1.0), _trajectory(3, 0.0),
             _trajectory(4, 1.0), _trajectory(5, 1.0)]
    # the warm-up's lucky success is not the policy's; the streak is the last unbroken run
    assert training_successes(lines) == {"training_trajectories": 5, "training_successes": 3,
                                         "first_training_success_step": 1500,
                                         "training_success_streak_from_step": 2500}
    lines.append(_trajectory(6, 0.0))
    assert training_successes(lines)["training_success_streak_from_step"] is None
    assert training_successes([_trajectory(0, 0.0, "warmup")]) == {
        "training_trajectories": 0, "training_successes": 0,
        "first_training_success_step": None, "training_success_streak_from_step": None}


def test_read_metrics_reads_what_the_log_kept(tmp_path):
    assert read_metrics(tmp_path) == []
    log = RunLog(tmp_path, LogConfig(tensorboard=False), {"a": 1})
    for it in range(4):
        log.log_iteration(_trajectory(it, float(it % 2)))
    log.close()
    RunLog(tmp_path, LogConfig(tensorboard=False), {"a": 1}, resume_iteration=2).close()
    assert read_metrics(tmp_path) == [_trajectory(0, 0.0), _trajectory(1, 1.0)]
