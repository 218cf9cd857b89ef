"""Resume: SIGKILL a run after a checkpoint, resume it, and compare with an uninterrupted run.

The teacher is a VLM behind a real local OpenAI-compatible server (the test
server of tests/teachers), so "no query paid twice" is counted where it is paid:
at the server.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from loop_configs import tiny_config

sys.path.insert(0, str(Path(__file__).parent / "teachers"))
from fake_server import FakeVLMServer  # noqa: E402

KEY_ENV = "RANKRL_RESUME_TEST_KEY"
ITERATIONS = 8


def _config(server: FakeVLMServer, tmp_path: Path, async_feedback: bool = False) -> Path:
    cfg = tiny_config(
        **{
            "loop.async_feedback": async_feedback,
            "loop.total_steps": ITERATIONS * 100,
            "teacher.kind": "openai",
            "teacher.base_url": server.base_url,
            "teacher.model": "gpt-4o",
            "teacher.api_key_env": KEY_ENV,
            "teacher.timeout_s": 5.0,
            "teacher.max_retries": 1,
            "teacher.requests_per_minute": 1e6,
            "eval.every_iterations": 4,
        }
    )
    path = tmp_path / "config.json"
    cfg.save(path)
    return path


def _env() -> dict[str, str]:
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", PYTHONHASHSEED="0")
    env[KEY_ENV] = "resume-test-key"
    return env


def _train(*args: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "rankrl", "train", *args, "--no-progress"]
    return subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _lines(run_dir: Path) -> list[dict]:
    path = run_dir / "metrics.jsonl"
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _comparable(line: dict) -> dict:
    """What must match between the runs: everything but timings and cache bookkeeping."""
    out = {k: v for k, v in line.items() if k not in ("timings", "wall_seconds", "teacher")}
    if "reward" in out:
        out["reward"] = {k: v for k, v in out["reward"].items() if "seconds" not in k}
    if "feedback" in out:
        out["feedback"] = {k: v for k, v in out["feedback"].items() if k not in ("requests", "input_tokens", "output_tokens", "cost", "retries")}
    return out


@pytest.mark.slow
@pytest.mark.parametrize("async_feedback", [False, True], ids=["sync", "async"])
def test_sigkilled_run_resumes_exactly_without_paying_twice(tmp_path, async_feedback):
    with FakeVLMServer() as server:
        config = _config(server, tmp_path, async_feedback)

        reference = _train("--config", str(config), "--out", str(tmp_path / "ref"))
        out, _ = reference.communicate(timeout=600)
        assert reference.returncode == 0, out
        paid_uninterrupted = server.completions
        server.reset()

        run_dir = tmp_path / "killed"
        victim = _train("--config", str(config), "--out", str(run_dir))
        deadline = time.time() + 600
        # kill once the checkpoint after iteration 4 exists and iteration 4 has been
        # logged, so the teacher has been paid for queries the checkpoint does not hold
        while time.time() < deadline:
            pointer = run_dir / "checkpoints" / "LATEST"
            if pointer.exists() and pointer.read_text().strip() == "ckpt-00004" and len(_lines(run_dir)) >= 5:
                break
            assert victim.poll() is None, "the run ended before it could be killed"
            time.sleep(0.05)
        victim.send_signal(signal.SIGKILL)
        victim.wait(timeout=60)
        assert victim.returncode == -signal.SIGKILL
        assert not (run_dir / "summary.json").exists()
        paid_before_kill = server.completions
        assert paid_before_kill > 0

        resumed = _train("--resume", str(run_dir))
        out, _ = resumed.communicate(timeout=600)
        assert resumed.returncode == 0, out
        paid_total = server.completions

    ref = json.loads((tmp_path / "ref" / "summary.json").read_text())
    res = json.loads((run_dir / "summary.json").read_text())
    # no label lost, no query paid twice
    # async: the last feedback iteration draws no queries (no fit could use their labels)
    feedback_iterations = ITERATIONS - 2 - int(async_feedback)
    assert res["labels"] == ref["labels"] == feedback_iterations * 2
    assert res["training_trajectories"] == ref["training_trajectories"] == ITERATIONS - 2  # nothing lost from the log
    assert paid_total == paid_uninterrupted
    assert res["teacher_requests"] == ref["teacher_requests"]
    # a query asked twice in one run (identical frames) is paid once, its usage booked twice
    assert ref["teacher_requests"] - paid_uninterrupted == ref["teacher"]["cached_queries"]
    # the resumed run is the uninterrupted run
    for key in ("final_success_rate", "final_mean_return", "final_mean_progress", "env_steps", "reward_kendall_tau",
                "label_kendall_tau", "training_trajectories", "training_successes", "first_training_success_step"):
        assert res[key] == ref[key], key
    ref_lines, res_lines = _lines(tmp_path / "ref"), _lines(run_dir)
    assert [line["iteration"] for line in res_lines] == list(range(ITERATIONS))
    assert [_comparable(x) for x in res_lines] == [_comparable(x) for x in ref_lines]
    assert (run_dir / "eval.csv").read_text() == (tmp_path / "ref" / "eval.csv").read_text()
