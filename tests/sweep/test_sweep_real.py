"""The tiny CI sweep with the real ``rankrl train`` on both backends (Ray started locally)."""

from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path

import pandas as pd
import pytest
from rich.console import Console

from rankrl.cli import main
from rankrl.sweep import load_sweep, run_sweep

CI_TINY = Path(__file__).resolve().parents[2] / "sweeps" / "ci-tiny.yaml"


def finished_summary(run_dir: Path) -> dict:
    data = json.loads((run_dir / "summary.json").read_text())
    assert data["status"] == "finished"
    return data


def statuses(out: Path) -> dict[str, str]:
    with (out / "sweep_status.csv").open() as f:
        return {row["run_id"]: row["status"] for row in csv.DictReader(f)}


@pytest.mark.slow
def test_tiny_sweep_local_backend_then_rerun_then_report(tmp_path):
    spec = load_sweep(CI_TINY)
    out = tmp_path / "local"
    assert main(["sweep", str(CI_TINY), "--backend", "local", "--workers", "2", "--out", str(out)]) == 0
    for run in spec.runs:
        summary = finished_summary(out / run.run_id)
        assert summary["env_steps"] == run.config.loop.total_steps
        assert summary["teacher_requests"] == 3 * run.config.loop.m  # 4 iterations, 1 of warm-up
        eval_rows = pd.read_csv(out / run.run_id / "eval.csv")
        assert list(eval_rows["env_step"]) == [500, 1000]
        log = (out / run.run_id / "sweep.log").read_text()  # progress lines, not a bar that never drew
        assert "train: iteration 4/4, step 1,000/1,000 | success" in log and "\x1b[" not in log
    assert set(statuses(out).values()) == {"finished"}

    assert main(["sweep", str(CI_TINY), "--backend", "local", "--out", str(out)]) == 0  # idempotent
    assert set(statuses(out).values()) == {"skipped"}

    # a longer sweep is refused with the way on, then --extend continues every run
    assert main(["sweep", str(CI_TINY), "--backend", "local", "--out", str(out), "--steps", "1500"]) == 2
    assert main(["sweep", str(CI_TINY), "--backend", "local", "--workers", "2", "--out", str(out),
                 "--steps", "1500", "--extend"]) == 0
    for run in spec.runs:
        summary = finished_summary(out / run.run_id)
        assert summary["env_steps"] == 1500 and summary["extensions"][0]["from_steps"] == 1000
        assert summary["teacher_requests"] == 5 * run.config.loop.m
        assert list(pd.read_csv(out / run.run_id / "eval.csv")["env_step"]) == [500, 1000, 1500]

    report = tmp_path / "report"
    assert main(["report", str(out), "--out", str(report), "--bootstrap-reps", "200"]) == 0
    final = pd.read_csv(report / "final_success.csv")
    assert sorted(final["method"]) == ["bt-pairwise", "pl"] and final["final_success"].between(0, 1).all()
    assert (report / "figures" / "learning_curves.png").stat().st_size > 5000
    assert (report / "figures" / "teacher_cost.png").stat().st_size > 5000


def crash_once_runner(cfg, run_dir, resume):
    """The real training loop, made to crash at iteration 3 (after the checkpoint at 2) on a fresh start."""
    from rankrl import loop

    if resume:
        return loop.train(cfg, run_dir, resume=True)
    original = loop.Trainer.step_iteration

    def step(self):
        if self.iteration == 3:
            raise RuntimeError("injected crash after the checkpoint")
        return original(self)

    loop.Trainer.step_iteration = step
    try:
        return loop.train(cfg, run_dir, resume=False)
    finally:
        loop.Trainer.step_iteration = original


@pytest.mark.slow
def test_tiny_sweep_on_local_ray_retry_resumes_the_real_run(tmp_path):
    import ray
    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    assert not ray.is_initialized()
    spec = load_sweep(CI_TINY)
    out = tmp_path / "ray"
    outcomes = run_sweep(spec, out, backend="ray", runner=crash_once_runner, console=Console(file=io.StringIO()))
    assert not ray.is_initialized()  # the local instance it started is shut down again
    for outcome, run in zip(outcomes, spec.runs):
        assert (outcome.status, outcome.attempts, outcome.resumed) == ("finished", 2, True), outcome
        summary = finished_summary(out / run.run_id)
        assert summary["iterations"] == 4 and summary["env_steps"] == 1000
        eval_rows = pd.read_csv(out / run.run_id / "eval.csv")
        assert list(eval_rows["iteration"]) == [1, 3]  # each evaluation once, across the crash
    assert main(["sweep", str(CI_TINY), "--backend", "ray", "--out", str(out)]) == 0
    assert set(statuses(out).values()) == {"skipped"}
