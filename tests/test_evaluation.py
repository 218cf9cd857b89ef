"""Evaluation: success at any step vs at the end, fixed episode seeds, videos."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from rankrl.config import EnvConfig
from rankrl.envs import make_env
from rankrl.evaluation import evaluate, write_video


@pytest.fixture(scope="module")
def env():
    e = make_env("drawer-open", 0, EnvConfig(task="drawer-open", image_size=48, max_episode_steps=150))
    yield e
    e.close()


def test_scripted_policy_succeeds_and_idle_policy_does_not(env):
    good = evaluate(env, env.scripted_action, episodes=2, eval_seed=5)
    assert good.success_rate == 1.0 and good.success_rate_final == 1.0
    assert good.mean_final_progress > 0.5
    idle = evaluate(env, lambda obs: np.zeros(4, np.float32), episodes=2, eval_seed=5)
    assert idle.success_rate == 0.0 and idle.mean_final_progress < 0.05


def test_same_seeds_give_the_same_numbers(env):
    a = evaluate(env, env.scripted_action, episodes=2, eval_seed=11)
    b = evaluate(env, env.scripted_action, episodes=2, eval_seed=11)
    assert a.row(0, 0) == b.row(0, 0)


def test_video_of_the_first_episode(env, tmp_path):
    result = evaluate(env, env.scripted_action, episodes=1, eval_seed=3, video_stride=10)
    assert len(result.frames) == 15 and result.frames[0].shape == (48, 48, 3)
    path = write_video(result.frames, tmp_path / "v.gif")
    with Image.open(path) as gif:
        # Pillow merges identical consecutive frames (the drawer at rest after success)
        assert 2 <= gif.n_frames <= 15 and gif.size == (48, 48)
    assert write_video([], tmp_path / "none.gif") is None
