"""scripts/warmup_exploration.py: which observation dimensions make warm-up states novel, and whether warm-up moved the object."""

import re
from pathlib import Path

import numpy as np
import pytest

from loop_configs import tiny_config
from script_loader import load_script
from rankrl.loop import train


def _load():
    return load_script("warmup_exploration")


def test_novelty_goes_to_the_dimensions_that_vary_between_neighbours():
    module = _load()
    rng = np.random.default_rng(0)
    states = np.zeros((400, 39))
    states[:, 0:3] = rng.normal(size=(400, 3))  # the hand moves
    states[:, 36:39] = np.repeat(rng.normal(size=(4, 3)), 100, axis=0) * 1e-3  # four nearly equal goals
    shares = module.novelty_shares(states, k=5)
    assert list(shares) == list(module.METAWORLD_GROUPS)
    assert sum(shares.values()) == pytest.approx(1.0)
    assert shares["hand"] > 0.99 and shares["goal"] < 0.01 and shares["object"] == 0.0
    assert list(module.novelty_shares(rng.normal(size=(50, 4)), k=3)) == [f"dim {i}" for i in range(4)]
    with pytest.raises(SystemExit, match="the same"):
        module.novelty_shares(np.ones((10, 39)), k=3)


def test_episode_progress_is_each_episodes_highest():
    module = _load()
    progress = np.array([0.0, 0.3, 0.1, 0.0, 0.0, 0.0, 0.9, 0.2, 0.5])
    np.testing.assert_array_equal(module.episode_progress(progress, 3), [0.3, 0.0, 0.9])


def test_a_run_and_a_simulation_are_both_reported(tmp_path, capsys):
    module = _load()
    run = tmp_path / "run"
    train(tiny_config(**{"loop.method": "oracle", "loop.total_steps": 300, "log.video_every": 0}), run)  # 2 warm-up iterations of 100 steps
    assert module.main([str(run), "--simulate", "reach", "--init-states", "fixed", "--hand-init", "metaworld", "--episodes", "1"]) == 0
    out = capsys.readouterr().out
    assert re.search(rf"{re.escape(str(run))} \(reach-v3, random starts, the run's warm-up policy\): 200 states", out)
    assert "reach, fixed starts, metaworld hand, uniform random actions, 1 episodes: 500 states" in out
    shares = [float(s) for s in re.findall(r"^\s+(?:hand|gripper|object|object quat|2nd object|previous frame|goal)\s+([\d.]+)%$",
                                           out, re.M)]
    assert len(shares) == 14 and sum(shares) == pytest.approx(200.0, abs=0.2)
    assert re.search(r"episodes that moved the object \(progress > 0.02\): \d+ of 2; highest progress", out)


def test_it_refuses_a_run_without_a_checkpoint(tmp_path):
    run = tmp_path / "new"
    run.mkdir()
    tiny_config().save(run / "config.json")
    with pytest.raises(SystemExit, match="no complete checkpoint"):
        _load().main([str(run)])


def test_episodes_that_end_early_are_each_counted(capsys):
    """CartPole's random episodes fall over after a few dozen steps; each is still one episode."""
    module = _load()
    assert module.main(["--simulate", "cartpole", "--init-states", "random", "--episodes", "3"]) == 0
    out = capsys.readouterr().out
    n_states = int(re.search(r"uniform random actions, 3 episodes: ([\d,]+) states", out).group(1).replace(",", ""))
    assert 3 <= n_states < 3 * 500  # every episode ended before the step limit
    assert re.search(r"episodes that moved the object \(progress > 0.02\): \d of 3; highest progress", out)


@pytest.mark.parametrize(("argv", "named"), [
    (["--simulate", "cartpole", "--init-states", "fixed"], "env.init_states"),
    (["--simulate", "drawr-open"], "env.task"),
])
def test_a_bad_setting_is_one_line_and_exit_status_2(argv, named, capsys):
    assert _load().main([*argv, "--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: invalid value for {named}") and "\n" not in err
