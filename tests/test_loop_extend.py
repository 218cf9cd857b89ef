"""Extending a finished run to more steps: it continues from its last checkpoint and
becomes the run that had been asked for the longer length from the start."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest

from loop_configs import tiny_config
from rankrl.cli import main
from rankrl.config import TrainConfig
from rankrl.errors import ConfigError
from rankrl.loop import Trainer, train
from rankrl.rundir import RunDirError, extension_of, prepare_run_dir, read_summary, run_state
from rankrl.sweep.orchestrate import CONFLICT, EXTEND, SHORTER, _dry_state
from rankrl.validation import validate

SHORT, LONG = 600, 900  # six and nine 100-step iterations of the tiny config


def _config(steps: int) -> TrainConfig:
    """A validated tiny configuration of ``steps`` steps, as every edge passes one on."""
    return validate(tiny_config(**{"loop.total_steps": steps, "log.video_every": 0}))


def _lines(run_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]


def _comparable(value):
    """A metrics line without what the clock measures (timings, latencies)."""
    if isinstance(value, dict):
        return {k: _comparable(v) for k, v in value.items() if k != "timings" and "seconds" not in k and "latency" not in k}
    return value


def _eval_rows(run_dir: Path) -> list[dict]:
    with open(run_dir / "eval.csv") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The long run, trained in one go."""
    run_dir = tmp_path_factory.mktemp("long")
    train(_config(LONG), run_dir)
    return run_dir


@pytest.fixture(scope="module")
def finished_short_run(tmp_path_factory) -> Path:
    run_dir = tmp_path_factory.mktemp("short") / "run"
    train(_config(SHORT), run_dir)
    return run_dir


@pytest.fixture
def short_run(finished_short_run, tmp_path) -> Path:
    """A fresh copy of the finished short run, for one test to change."""
    run_dir = tmp_path / "run"
    shutil.copytree(finished_short_run, run_dir, ignore=shutil.ignore_patterns(".lock"))
    return run_dir


def test_a_finished_run_keeps_a_checkpoint_of_its_last_iteration(short_run):
    assert (short_run / "checkpoints" / "LATEST").read_text().strip() == "ckpt-00006"
    assert read_summary(short_run)["extensions"] == []


def test_an_extended_run_is_the_run_asked_for_the_longer_length(short_run, reference):
    summary = train(_config(LONG), short_run, resume=True)
    assert summary["status"] == "finished"
    assert summary["iterations"] == 9 and summary["env_steps"] == LONG
    assert summary["extensions"] == [{"from_steps": SHORT, "to_steps": LONG, "at_iteration": 6}]
    assert [line["iteration"] for line in _lines(short_run)] == list(range(9))
    assert [_comparable(x) for x in _lines(short_run)] == [_comparable(x) for x in _lines(reference)]
    assert _eval_rows(short_run) == _eval_rows(reference)
    ref = read_summary(reference)
    for key in ("final_success_rate", "final_mean_return", "labels", "reward_kendall_tau", "training_trajectories"):
        assert summary[key] == ref[key], key
    assert TrainConfig.load(short_run / "config.json").loop.total_steps == LONG
    assert run_state(short_run) == "finished"


def test_an_extension_cut_short_is_not_finished_and_resumes(short_run, reference, monkeypatch):
    calls = {"n": 0}
    step = Trainer.step_iteration

    def step_then_die(self):
        if calls["n"] == 2:
            raise KeyboardInterrupt  # a kill after two of the three new iterations
        calls["n"] += 1
        return step(self)

    monkeypatch.setattr(Trainer, "step_iteration", step_then_die)
    with pytest.raises(KeyboardInterrupt):
        train(_config(LONG), short_run, resume=True)
    monkeypatch.undo()
    assert read_summary(short_run)["status"] == "extending"  # a report must not read it as done
    assert run_state(short_run) == "resumable"
    # a plain resume, from the run's own (now longer) config.json, finishes the extension
    summary = train(TrainConfig.load(short_run / "config.json"), short_run, resume=True)
    assert summary["iterations"] == 9
    assert _eval_rows(short_run) == _eval_rows(reference)


def test_a_run_whose_newest_checkpoint_is_older_than_its_end_extends_from_it(short_run, reference):
    """Runs trained before every run checkpointed its last iteration end at an older checkpoint:
    the extension retrains the iterations after it, exactly as the first time, then goes on."""
    shutil.rmtree(short_run / "checkpoints" / "ckpt-00006")
    (short_run / "checkpoints" / "LATEST").write_text("ckpt-00004\n")
    summary = train(_config(LONG), short_run, resume=True)
    assert summary["iterations"] == 9
    assert summary["extensions"] == [{"from_steps": SHORT, "to_steps": LONG, "at_iteration": 4}]
    assert [_comparable(x) for x in _lines(short_run)] == [_comparable(x) for x in _lines(reference)]
    assert _eval_rows(short_run) == _eval_rows(reference)


def test_a_run_cannot_be_shortened_and_nothing_is_touched(short_run):
    before = {p.name: p.read_bytes() for p in short_run.iterdir() if p.is_file() and p.name != ".lock"}
    with pytest.raises(RunDirError, match="cannot be shortened"):
        train(_config(300), short_run, resume=True)
    after = {p.name: p.read_bytes() for p in short_run.iterdir() if p.is_file() and p.name != ".lock"}
    assert after == before


def test_a_run_without_checkpoints_cannot_be_extended(short_run):
    shutil.rmtree(short_run / "checkpoints")  # as in results/, which keeps no checkpoints
    summary_before = (short_run / "summary.json").read_text()
    with pytest.raises(RunDirError, match="kept no checkpoint"):
        train(_config(LONG), short_run, resume=True)
    assert (short_run / "summary.json").read_text() == summary_before


def test_a_config_that_asks_for_more_steps_makes_a_finished_run_resumable(short_run):
    assert run_state(short_run) == "finished"
    _config(LONG).save(short_run / "config.json")
    assert run_state(short_run) == "resumable"


def test_extension_of_accepts_only_a_longer_total():
    base = _config(SHORT)
    assert extension_of(base, _config(LONG)) == (SHORT, LONG)
    assert extension_of(base, _config(SHORT)) is None
    assert extension_of(base, _config(300)) is None
    other = _config(LONG)
    other.loop.seed = 7
    assert extension_of(base, other) is None  # more than the length differs


def test_sweep_extends_only_when_asked(short_run):
    cfg = _config(LONG)
    cfg.log.out = str(short_run)
    assert _dry_state(short_run, cfg) == SHORTER
    assert _dry_state(short_run, cfg, extend=True) == EXTEND
    with pytest.raises(ConfigError, match="pass --extend"):
        prepare_run_dir(short_run, cfg)
    assert TrainConfig.load(short_run / "config.json").loop.total_steps == SHORT
    assert prepare_run_dir(short_run, cfg, extend=True) == "resumable"
    assert TrainConfig.load(short_run / "config.json").loop.total_steps == LONG
    seeded = _config(LONG)
    seeded.loop.seed = 7
    assert _dry_state(short_run, seeded, extend=True) == CONFLICT
    with pytest.raises(ConfigError) as err:
        prepare_run_dir(short_run, seeded, extend=True)
    assert "--extend" not in str(err.value)


def test_cli_resume_with_more_steps_extends_and_other_options_are_refused(short_run, capsys):
    assert main(["train", "--resume", str(short_run), "--seed", "7"]) == 2
    err = capsys.readouterr().err
    assert "loop.seed" in err and "only --steps may grow" in err
    assert main(["train", "--resume", str(short_run), "--steps", "300"]) == 2
    assert "loop.total_steps: 600 -> 300" in capsys.readouterr().err
    assert main(["train", "--resume", str(short_run)]) == 0
    assert "nothing to do" in capsys.readouterr().out
    assert main(["train", "--resume", str(short_run), "--steps", str(LONG), "--no-progress"]) == 0
    summary = read_summary(short_run)
    assert summary["iterations"] == 9 and summary["extensions"][0]["to_steps"] == LONG
