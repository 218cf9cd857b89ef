"""Run-directory state: new -> resumable (checkpoint) -> finished (summary); configuration guard."""

from __future__ import annotations

import json

import pytest
from sweep_fakes import tiny_sweep

from rankrl.checkpoint import save_checkpoint
from rankrl.config import TrainConfig, apply_overrides
from rankrl.errors import ConfigError
from rankrl.sweep import prepare_run_dir, run_state
from rankrl.sweep.execute import RunFailed, execute_run, train_command


@pytest.fixture
def run(tmp_path):
    spec = tiny_sweep()
    return spec.runs[0], tmp_path / "sweep"


def test_states_follow_checkpoint_and_summary(run):
    spec_run, out = run
    run_dir = spec_run.run_dir(out)
    assert prepare_run_dir(run_dir, spec_run.config_for(out)) == "new"
    stored = TrainConfig.load(run_dir / "config.json")
    assert stored.loop.method == "pl" and stored.log.out == str(run_dir.resolve())
    save_checkpoint(run_dir, 2, {"iteration": 2})
    assert run_state(run_dir) == "resumable"
    (run_dir / "summary.json").write_text('{"status": "finis')  # killed while writing: not finished
    assert run_state(run_dir) == "resumable"
    (run_dir / "summary.json").write_text(json.dumps({"status": "finished"}))
    assert prepare_run_dir(run_dir, spec_run.config_for(out)) == "finished"


def test_a_changed_configuration_is_refused_but_a_moved_directory_is_not(run, tmp_path):
    spec_run, out = run
    run_dir = spec_run.run_dir(out)
    prepare_run_dir(run_dir, spec_run.config_for(out))
    moved = spec_run.config_for(tmp_path / "elsewhere")  # only log.out differs
    moved.log.progress_bar = True  # and the progress switch rankrl train may store
    assert prepare_run_dir(run_dir, moved) == "new"
    changed = apply_overrides(spec_run.config_for(out), {"loop.total_steps": 2000})
    with pytest.raises(ConfigError, match=r"loop.total_steps: 1000 -> 2000"):
        prepare_run_dir(run_dir, changed)


def test_execute_run_resumes_from_a_checkpoint(run):
    spec_run, out = run
    run_dir = spec_run.run_dir(out)
    prepare_run_dir(run_dir, spec_run.config_for(out))
    calls = []

    def runner(cfg, path, resume):
        calls.append((cfg.loop.method, path, resume))
        if resume:
            (path / "summary.json").write_text(json.dumps({"status": "finished"}))

    with pytest.raises(RunFailed, match="without a finished summary.json"):
        execute_run(run_dir, runner)
    save_checkpoint(run_dir, 2, {"iteration": 2})
    assert execute_run(run_dir, runner) == {"status": "finished"}
    assert calls == [("pl", run_dir, False), ("pl", run_dir, True)]
    execute_run(run_dir, runner)  # finished: the runner is not called again
    assert len(calls) == 2
    log = (run_dir / "sweep.log").read_text()
    assert "resume=False" in log and "resume=True" in log


def test_train_command_matches_the_cli(tmp_path):
    fresh = train_command(tmp_path, resume=False)
    assert fresh[1:4] == ["-m", "rankrl", "train"]
    assert fresh[4:] == ["--config", str(tmp_path / "config.json"), "--out", str(tmp_path)]
    assert train_command(tmp_path, resume=True)[4:] == ["--resume", str(tmp_path)]
