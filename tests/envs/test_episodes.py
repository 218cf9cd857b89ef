"""Frames from scripted and random episodes (used by `rankrl label`, tests and benchmarks)."""

from __future__ import annotations

import numpy as np

from rankrl.config import EnvConfig
from rankrl.envs.episodes import collect_frames


def test_collect_frames_mixes_scripted_and_random_episodes():
    pool = collect_frames("drawer-open", 0, EnvConfig(task="drawer-open", image_size=32), episodes=2, stride=25, max_steps=150)
    assert pool.frames.shape == (12, 32, 32, 3) and pool.frames.dtype == np.uint8
    assert pool.policy == ["scripted"] * 6 + ["random"] * 6
    assert list(pool.step[:6]) == [25, 50, 75, 100, 125, 150]
    assert list(pool.episode) == [0] * 6 + [1] * 6
    # the scripted policy opens the drawer; random actions barely move it
    assert pool.progress[:6].max() > 0.5 > pool.progress[6:].max()


def test_noisy_episodes_give_up_at_partial_progress_and_keep_states():
    from rankrl.envs.episodes import EpisodePlan, run_episodes

    plans = [EpisodePlan("scripted"), EpisodePlan("noisy", noise=0.1, give_up=80)]
    pool = run_episodes("drawer-open", 0, EnvConfig(task="drawer-open", image_size=32), plans, stride=20, max_steps=140)
    assert pool.policy == ["scripted"] * 7 + ["noisy"] * 7
    assert pool.states.shape == (14, 39) and pool.states.dtype == np.float32
    scripted, noisy = pool.progress[:7], pool.progress[7:]
    assert scripted.max() > 0.9 and noisy.max() < scripted.max()  # it stopped pulling before the drawer was open


def test_unknown_policy_is_a_config_error():
    import pytest

    from rankrl.errors import ConfigError
    from rankrl.envs.episodes import EpisodePlan

    with pytest.raises(ConfigError, match="expected one of"):
        EpisodePlan("greedy")
