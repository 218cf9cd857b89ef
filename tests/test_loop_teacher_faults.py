"""A teacher that never answers: training fails at once or stops resumable; the summary counts the iterations without labels."""

from __future__ import annotations

import json
import socket
import sys
from pathlib import Path

import pytest

from loop_configs import tiny_config
from rankrl.cli import main

sys.path.insert(0, str(Path(__file__).parent / "teachers"))
from fake_server import FakeVLMServer  # noqa: E402

KEY_ENV = "RANKRL_TEACHER_FAULT_KEY"


def _config(tmp_path: Path, base_url: str, **overrides) -> Path:
    cfg = tiny_config(**{
        "teacher.kind": "openai", "teacher.base_url": base_url, "teacher.model": "gpt-4o",
        "teacher.api_key_env": KEY_ENV, "teacher.timeout_s": 5.0, "teacher.max_retries": 1,
        "teacher.requests_per_minute": 1e6, "log.video_every": 0, **overrides,
    })
    path = tmp_path / "config.json"
    cfg.save(path)
    return path


def _train(*args: str) -> int:
    return main(["train", *args, "--no-progress"])


def test_a_teacher_that_is_not_there_stops_training_before_it_starts(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(KEY_ENV, "k")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        url = f"http://127.0.0.1:{s.getsockname()[1]}/v1"
    run = tmp_path / "run"
    assert _train("--config", str(_config(tmp_path, url)), "--out", str(run)) == 1
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        f"rankrl train: error: the teacher at {url} cannot be reached ([Errno 111] Connection refused): start its "
        f"server, or check teacher.base_url (--base-url); {run} kept no checkpoint to resume from: the same command "
        "starts it again"
    ]
    assert not (run / "metrics.jsonl").exists()  # not one iteration was run (the warm-up either)


@pytest.mark.slow  # two short runs: about 20 s alone, a minute on a busy machine
def test_a_teacher_that_answers_nothing_stops_the_run_resumable(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(KEY_ENV, "k")
    run = tmp_path / "run"
    with FakeVLMServer() as server:
        config = _config(tmp_path, server.base_url, **{"teacher.max_unanswered_iterations": 2, "loop.total_steps": 500})
        server.default_fault = "invalid_perm"  # every reply is unusable: every query is discarded
        assert _train("--config", str(config), "--out", str(run)) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert err[-1] == (
            "rankrl train: error: the teacher answered none of the queries of the last 2 feedback iterations "
            "(invalid_permutation 4): training stopped after iteration 4, with a checkpoint "
            f"(teacher.max_unanswered_iterations = 2); continue from ckpt-00004 with `rankrl train --resume {run}`"
        )
        assert not (run / "summary.json").exists()  # not a result
        assert [json.loads(x)["iteration"] for x in (run / "metrics.jsonl").read_text().splitlines()] == [0, 1, 2, 3]

        server.default_fault = None  # the teacher is back
        assert _train("--resume", str(run)) == 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "finished" and summary["iterations"] == 5
    assert summary["feedback_iterations"] == 3 and summary["iterations_without_labels"] == 2
    assert summary["labels"] == 2  # M = 2 labels from the last iteration
    assert "2 of 3 feedback iterations stored no label" in capsys.readouterr().out
