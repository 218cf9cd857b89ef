"""The Ray backend: the tiny CI sweep with the real training loop on a Ray instance the sweep starts
(first, before any other test here starts one), then its mechanics with injected runners on one
small local instance: retries resume from the run's checkpoint, failures are reported, finished
runs are skipped.  Every Ray test is in this file, so that test workers never start two at once."""

from __future__ import annotations

import io
import sys

import pandas as pd
import pytest
import ray
from rich.console import Console
from sweep_fakes import CI_TINY, attempts, finished_summary, statuses, summary, tiny_sweep

from rankrl.cli import main
from rankrl.errors import ConfigError
from rankrl.sweep import Resources, load_sweep, run_sweep
from rankrl.sweep.ray_backend import init_ray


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


@pytest.fixture(scope="module")
def local_ray():
    """One small local Ray instance for the module, started the way the backend starts one."""
    assert init_ray(None, local_cpus=2) is True
    yield
    ray.shutdown()


def fake_runner(cfg, run_dir, resume):
    """Seed 1 always fails; BT-Pairwise crashes after its first checkpoint; the rest succeed."""
    import json as _json

    from rankrl.checkpoint import save_checkpoint as _save

    with open(run_dir / "attempts.txt", "a") as f:
        f.write(f"{int(resume)} 0\n")
    if cfg.loop.seed == 1:
        raise RuntimeError("boom: this run always fails")
    if cfg.loop.method == "bt-pairwise" and not resume:
        _save(run_dir, 1, {"iteration": 1})
        raise RuntimeError("crash after the first checkpoint")
    (run_dir / "summary.json").write_text(_json.dumps({"status": "finished", "resumed": resume}))
    return {"status": "finished"}


def test_ray_retries_resume_failures_are_listed_and_reruns_skip(local_ray, tmp_path):
    import sys

    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers cannot import this test module
    spec = tiny_sweep(seeds=(0, 1))
    out = tmp_path / "sweep"
    console = Console(file=io.StringIO(), width=200)
    outcomes = {o.run_id: o for o in run_sweep(spec, out, backend="ray", runner=fake_runner,
                                               resources=Resources(num_cpus=1, num_gpus=0), console=console)}
    pair = outcomes["cartpole/bt-pairwise-m2/seed0"]
    assert (pair.status, pair.attempts, pair.resumed) == ("finished", 2, True)
    assert attempts(out / pair.run_id) == [False, True] and summary(out / pair.run_id)["resumed"] is True
    assert outcomes["cartpole/pl-k3-m2/seed0"].status == "finished"
    for run_id in ("cartpole/pl-k3-m2/seed1", "cartpole/bt-pairwise-m2/seed1"):
        failed = outcomes[run_id]
        assert failed.status == "failed" and "boom" in failed.error
        assert len(attempts(out / run_id)) == 2  # one try + max_retries = 1 retry
    assert "2 finished, 0 skipped (already finished), 2 failed" in console.file.getvalue()

    again = {o.run_id: o.status for o in run_sweep(spec, out, backend="ray", runner=fake_runner, max_retries=0,
                                                   console=Console(file=io.StringIO()))}
    assert again["cartpole/pl-k3-m2/seed0"] == again["cartpole/bt-pairwise-m2/seed0"] == "skipped"
    assert attempts(out / "cartpole/pl-k3-m2/seed0") == [False]
    assert len(attempts(out / "cartpole/pl-k3-m2/seed1")) == 3


def test_gpu_request_without_gpus_is_refused(local_ray, tmp_path):
    if ray.cluster_resources().get("GPU", 0):
        pytest.skip("this machine has a GPU")  # the refusal only applies to GPU-less local instances
    with pytest.raises(ConfigError, match="--num-gpus 0"):
        run_sweep(tiny_sweep(), tmp_path / "g", backend="ray", runner=fake_runner,
                  resources=Resources(num_cpus=1, num_gpus=0.5), console=Console(file=io.StringIO()))
