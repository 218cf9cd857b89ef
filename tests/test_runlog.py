"""The run directory's logs: what is written, and how a resume cuts them back."""

from __future__ import annotations

import csv
import json
import signal
import subprocess
import sys

import pytest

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


def _filled_log(run_dir, iterations, pad):
    log = RunLog(run_dir, LogConfig(tensorboard=False), {"a": 1})
    for it in range(iterations):
        log.log_iteration({"iteration": it, "env_step": (it + 1) * 100, "pad": "x" * pad})
        log.log_eval(_row(it))
    log.close()


@pytest.mark.parametrize("cut_in", ["metrics.jsonl", "eval.csv"])
def test_a_kill_while_a_resume_cuts_the_logs_loses_nothing(tmp_path, cut_in):
    # The kill is the kernel's SIGXFSZ at the first write past a file-size limit that the kept
    # part of `cut_in` exceeds (without metrics.jsonl, the cut of eval.csv is the first write).
    _filled_log(tmp_path, 200, pad=100)
    if cut_in == "eval.csv":
        (tmp_path / "metrics.jsonl").unlink()
    before = {p.name: p.read_text() for p in tmp_path.iterdir() if p.suffix in (".jsonl", ".csv")}
    limit = 3_000
    assert len(before[cut_in]) * 150 // 200 > limit and len(json.dumps({"a": 1})) < limit
    script = (
        "import resource, signal, sys\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_DFL)\n"  # Python ignores it; a kill is what is wanted
        f"resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))\n"
        "from rankrl.config import LogConfig\nfrom rankrl.runlog import RunLog\n"
        "RunLog(sys.argv[1], LogConfig(tensorboard=False), {'a': 1}, resume_iteration=150)\n"
    )
    killed = subprocess.run([sys.executable, "-c", script, str(tmp_path)], capture_output=True, text=True)
    assert killed.returncode == -signal.SIGXFSZ, killed.stderr
    assert {name: (tmp_path / name).read_text() for name in before} == before  # the old logs, whole

    RunLog(tmp_path, LogConfig(tensorboard=False), {"a": 1}, resume_iteration=150).close()  # the next resume
    if cut_in == "metrics.jsonl":
        assert [x["iteration"] for x in read_metrics(tmp_path)] == list(range(150))
    assert [int(r["iteration"]) for r in read_eval(tmp_path)] == list(range(150))
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize(
    "name, tail",
    [("metrics.jsonl", '{"iteration": 4, "phase": "feed'), ("eval.csv", "30"), ("eval.csv", "500,4,0.5,0.2")],
)
def test_a_last_line_cut_short_is_dropped_with_a_note(tmp_path, name, tail):
    _filled_log(tmp_path, 4, pad=0)
    with (tmp_path / name).open("a") as f:
        f.write(tail)  # what a full disk or a power cut leaves
    assert [x["iteration"] for x in read_metrics(tmp_path)] == [0, 1, 2, 3]  # readers skip it too
    assert [int(r["iteration"]) for r in read_eval(tmp_path)] == [0, 1, 2, 3]
    log = RunLog(tmp_path, LogConfig(tensorboard=False), {"a": 1}, resume_iteration=4)
    log.log_iteration({"iteration": 4, "env_step": 500})
    log.log_eval(_row(4))
    log.close()
    last = 6 if name == "eval.csv" else 5  # the header is line 1 of eval.csv
    assert log.notes == [f"{name}: dropped its last line ({last}), which could not be read (a write cut short)"]
    assert [x["iteration"] for x in read_metrics(tmp_path)] == [0, 1, 2, 3, 4]
    assert [int(r["iteration"]) for r in read_eval(tmp_path)] == [0, 1, 2, 3, 4]
    assert len((tmp_path / name).read_text().splitlines()) == (6 if name == "eval.csv" else 5)  # the tail is gone


def test_a_resume_says_when_the_log_lacks_iterations(tmp_path):
    _filled_log(tmp_path, 5, pad=0)
    lines = (tmp_path / "metrics.jsonl").read_text().splitlines()
    (tmp_path / "metrics.jsonl").write_text("\n".join(lines[3:]) + "\n")  # iterations 0-2 gone
    log = RunLog(tmp_path, LogConfig(tensorboard=False), {"a": 1}, resume_iteration=4)
    log.close()
    assert log.notes == [
        "metrics.jsonl lacks the lines of 3 of the 4 iterations before the checkpoint (first missing: 0); "
        "the summary's training counts will miss them"
    ]
