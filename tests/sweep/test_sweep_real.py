"""The tiny CI sweep with the real ``rankrl train`` on the local backend (the Ray one: test_sweep_ray.py)."""

from __future__ import annotations

import pandas as pd
import pytest
from sweep_fakes import CI_TINY, finished_summary, statuses

from rankrl.cli import main
from rankrl.sweep import load_sweep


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
