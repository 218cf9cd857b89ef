"""Continuous CartPole: interface, termination, success, progress, frames and the scripted balancer."""

import numpy as np
import pytest

from rankrl.config import EnvConfig
from rankrl.envs import make_env
from rankrl.envs.cartpole import ANGLE_LIMIT, X_LIMIT, CartPoleEnv, draw_cartpole


def _env(seed=0, **kw):
    return make_env("cartpole", seed, EnvConfig(task="cartpole", **{"image_size": 96, **kw}))


def test_interface():
    env = _env()
    assert isinstance(env, CartPoleEnv) and env.task == env.short_name == "cartpole"
    assert env.action_space.shape == (1,) and env.action_space.low[0] == -1 and env.action_space.high[0] == 1
    obs, info = env.reset()
    assert obs.shape == env.observation_space.shape == (4,) and obs.dtype == np.float32
    assert info == {"success": 0.0, "progress": env.progress()}
    frame = env.render_frame()
    assert frame.shape == (96, 96, 3) and frame.dtype == np.uint8


@pytest.mark.parametrize("seed", range(4))
def test_scripted_balancer_succeeds_for_the_whole_episode(seed):
    env = _env(seed)
    obs, _ = env.reset()
    successes, progress = [], []
    for t in range(500):
        obs, reward, terminated, truncated, info = env.step(env.scripted_action(obs))
        successes.append(info["success"])
        progress.append(info["progress"])
        assert reward == 1.0 and not terminated
        assert truncated == (t == 499)
    assert successes == [0.0] * 499 + [1.0]
    assert min(progress[100:]) > 0.9  # settles upright and centred, and stays there
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, np.float32))


def test_pushing_one_way_drops_the_pole_terminates_without_success():
    env = _env()
    env.reset()
    progress = []
    for _ in range(500):
        obs, _, terminated, truncated, info = env.step(np.array([1.0], np.float32))
        progress.append(info["progress"])
        if terminated:
            break
    assert terminated and not truncated and info["success"] == 0.0
    assert abs(obs[2]) > ANGLE_LIMIT or abs(obs[0]) > X_LIMIT
    assert progress[-1] == 0.0 and progress[0] > progress[-1]
    assert all(0.0 <= p <= 1.0 for p in progress)


def test_seeding_is_reproducible():
    a, b = _env(5), _env(5)
    assert np.array_equal(a.reset()[0], b.reset()[0])
    assert np.array_equal(a.reset(seed=9)[0], b.reset(seed=9)[0])
    assert not np.array_equal(a.reset(seed=9)[0], a.reset(seed=10)[0])
    actions = np.random.default_rng(0).uniform(-1, 1, (20, 1)).astype(np.float32)
    a.reset(seed=3)
    b.reset(seed=3)
    for act in actions:
        assert np.array_equal(a.step(act)[0], b.step(act)[0])
    assert np.array_equal(a.render_frame(), b.render_frame())


def _centroid(frame, colour_test):
    ys, xs = np.nonzero(colour_test(frame.astype(int)))
    return ys.mean(), xs.mean()


def test_frames_are_upright_and_follow_the_state():
    pole = lambda f: (f[..., 0] > 180) & (f[..., 1] > 120) & (f[..., 1] < 180) & (f[..., 2] < 120)  # noqa: E731
    cart = lambda f: (f[..., 2] > 120) & (f[..., 0] < 80)  # noqa: E731
    upright = draw_cartpole(np.zeros(4), 120)
    pole_y, pole_x = _centroid(upright, pole)
    cart_y, cart_x = _centroid(upright, cart)
    assert pole_y < cart_y  # the pole stands above the cart
    assert abs(pole_x - cart_x) < 2
    leaning = draw_cartpole(np.array([1.0, 0.0, 0.15, 0.0]), 120)
    _, lean_x = _centroid(leaning, pole)
    _, moved_x = _centroid(leaning, cart)
    assert moved_x > cart_x + 10  # positive x moves the cart right
    assert lean_x > moved_x  # positive angle leans the pole right


def test_progress_is_one_upright_and_centred():
    env = _env()
    env.reset()
    env._state = np.zeros(4)
    assert env.progress() == 1.0
    env._state = np.array([X_LIMIT / 2, 0.0, ANGLE_LIMIT / 2, 0.0])
    assert env.progress() == pytest.approx(0.25)
