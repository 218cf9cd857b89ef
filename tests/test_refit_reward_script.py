"""scripts/refit_reward.py: it reads a run's checkpoint, prints the reward's order, refits, and leaves the run as it was."""

import hashlib
import re
from pathlib import Path

import pytest

from loop_configs import tiny_config
from script_loader import load_script
from rankrl.loop import train


def _load():
    return load_script("refit_reward")


def _digests(run_dir: Path) -> dict[str, str]:
    return {str(p.relative_to(run_dir)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(run_dir.rglob("*")) if p.is_file()}


def test_refit_reward_reports_each_scale_and_leaves_the_run_untouched(tmp_path, capsys):
    run = tmp_path / "run"
    config = tiny_config(**{"loop.method": "pl"})
    train(config, run)
    before = _digests(run)
    assert _load().main([str(run), "--logit-scale", "1", "10", "--replay", "resample", "fixed", "--frames", "200"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert re.match(rf"{re.escape(str(run))}: iteration [1-9]\d*, \d+ frames in the buffer, [1-9]\d* labels, ", out[0]), out[0]
    assert out[1].startswith(f"checkpoint (logit_scale {config.reward.logit_scale:g}): tau "), out[1]
    assert [line.split(" (")[0].split(":")[0] for line in out[2:]] == [
        "refit, logit_scale 1", "refit, logit_scale 10", "replay, val_split resample", "replay, val_split fixed"]
    assert all("[0.8,1] " in line for line in out[1:])
    assert _digests(run) == before


def test_refit_reward_refuses_an_oracle_run_and_a_directory_without_a_run(tmp_path, capsys):
    module = _load()
    with pytest.raises(SystemExit):
        module.main([str(tmp_path)])
    assert "not a run directory" in capsys.readouterr().err
    run = tmp_path / "oracle"
    run.mkdir()
    tiny_config(**{"loop.method": "oracle"}).save(run / "config.json")
    with pytest.raises(SystemExit):
        module.main([str(run)])
    assert "learns no reward" in capsys.readouterr().err
