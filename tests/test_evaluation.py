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


# ----------------------------------------------------------------------------- eval.starts


def _eval_env(init_states: str, starts: str, seed: int = 0):
    from rankrl.evaluation import evaluation_env_config
    from rankrl.loop import EVAL_SEED_OFFSET

    train = EnvConfig(task="drawer-open", image_size=48, max_episode_steps=150, init_states=init_states,
                      hand_init="rl-vlm-f")
    return make_env("drawer-open", seed + EVAL_SEED_OFFSET, evaluation_env_config(train, starts), pool_seed=seed)


def _object_starts(env, seed: int = 0, episodes: int = 20) -> np.ndarray:
    """The object's start in each evaluation episode of a run with this seed (the loop's episode seeds)."""
    from rankrl.loop import EVAL_SEED_OFFSET

    return np.array([env.reset(seed=seed + EVAL_SEED_OFFSET + i)[0][4:7] for i in range(episodes)])


def test_varied_evaluation_starts_are_distinct_even_when_training_starts_are_fixed():
    env = _eval_env("fixed", "varied")
    try:
        starts = _object_starts(env)
        assert len({tuple(np.round(s, 6)) for s in starts}) == 20
        assert np.ptp(starts[:, 0]) > 0.1  # the drawer's x spans most of Meta-World's [-0.1, 0.1]
        assert np.all(np.abs(starts[:, 0]) <= 0.1 + 1e-9)
        hand = env.reset(seed=0)[0][:3]
        assert np.abs(hand - [0.0, 0.75, 0.15]).max() < 0.01  # the hand starts as in training
    finally:
        env.close()
    single = _eval_env("fixed", "training")
    try:
        assert np.ptp(_object_starts(single), axis=0).max() < 1e-9  # one start, 20 times
    finally:
        single.close()


def test_the_same_seed_gives_the_same_starts_and_another_seed_others():
    a, b, c = _eval_env("fixed", "varied", 3), _eval_env("mt1", "varied", 3), _eval_env("fixed", "varied", 4)
    try:
        first = _object_starts(a, 3)
        assert np.array_equal(first, _object_starts(a, 3))  # every evaluation of a run
        assert np.array_equal(first, _object_starts(b, 3))  # whatever the training start mode
        assert not np.allclose(first, _object_starts(c, 4))
    finally:
        for env in (a, b, c):
            env.close()


def test_a_policy_that_memorised_one_start_scores_below_100_percent():
    from rankrl.loop import EVAL_SEED_OFFSET

    single = _eval_env("fixed", "training")
    varied = _eval_env("fixed", "varied")
    try:
        obs, _ = single.reset(seed=EVAL_SEED_OFFSET)
        actions = []
        for _ in range(single.max_episode_steps):
            actions.append(single.scripted_action(obs))
            obs, *_ = single.step(actions[-1])
        replay = _OpenLoop(actions)
        assert evaluate(single, replay, episodes=20, eval_seed=EVAL_SEED_OFFSET).success_rate == 1.0
        rate = evaluate(varied, replay, episodes=20, eval_seed=EVAL_SEED_OFFSET).success_rate
        assert rate < 0.8
        assert evaluate(varied, varied.scripted_action, episodes=20, eval_seed=EVAL_SEED_OFFSET).success_rate == 1.0
    finally:
        single.close()
        varied.close()


class _OpenLoop:
    """Replays one recorded action sequence, ignoring the observation (it restarts at each reset)."""

    def __init__(self, actions: list[np.ndarray]):
        self.actions, self.t = actions, 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if np.allclose(obs[18:36], obs[0:18]) and self.t > 0:  # a reset: the first observation repeats itself
            self.t = 0
        action = self.actions[min(self.t, len(self.actions) - 1)]
        self.t += 1
        return action
