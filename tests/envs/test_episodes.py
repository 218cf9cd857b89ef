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
