"""SAC learns a small continuous-control task from its true reward, within a CPU budget."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from rankrl.buffer.replay import ReplayBuffer
from rankrl.config import SACConfig
from rankrl.rl.sac import SAC

STEPS = 8_000
RANDOM_STEPS = 1_000
REWARD_SCALE = 0.1
"""Pendulum's reward lies in [-16.3, 0]; scaled by 0.1 its discounted returns stay inside the paper's
target-Q clip of 200, so the paper's SAC settings apply unchanged."""


@pytest.fixture
def one_thread():
    """Small networks run fastest on one thread, and a shared CPU does not stall them."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def evaluate(sac: SAC, episodes: int = 5) -> float:
    env = gym.make("Pendulum-v1")
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=10_000 + i)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(sac.act(obs.astype(np.float32), deterministic=True))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return float(np.mean(returns))


@pytest.mark.slow
@pytest.mark.parametrize("matmul_precision", ["highest", "medium"])
def test_sac_learns_pendulum(one_thread, matmul_precision):
    """Exact float32, and bfloat16 matmul products (where the CPU has them): both learn."""
    seed = 0
    env = gym.make("Pendulum-v1")
    # The paper's SAC (Huber, clips, guard, alpha 0.1, lrs, tau, gamma, target every 2) on smaller networks.
    config = SACConfig(hidden=(64, 64), batch_size=128, device="cpu", matmul_precision=matmul_precision)
    sac = SAC(3, 1, config, env.action_space.low, env.action_space.high, seed=seed)
    buffer = ReplayBuffer(STEPS, 3, 1)
    generator = torch.Generator().manual_seed(seed)
    rng = np.random.default_rng(seed)
    before = evaluate(sac)

    obs, _ = env.reset(seed=seed)
    for step in range(STEPS):
        if step < RANDOM_STEPS:
            action = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
        else:
            action = sac.act(obs.astype(np.float32))
        next_obs, reward, terminated, truncated, _ = env.step(action)
        # Pendulum only truncates (200 steps): stored as not terminated, so bootstrapping continues.
        buffer.add(obs, action, next_obs, terminated, 0.0, REWARD_SCALE * float(reward))
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()
        if step >= RANDOM_STEPS:
            sac.update(buffer.sample(config.batch_size, generator, reward="gt"))
    metrics = sac.metrics()
    after = evaluate(sac)

    assert before < -800  # an untrained policy does not swing up
    assert after > -400, f"mean return {after:.0f} after {STEPS} steps (before training: {before:.0f})"
    assert metrics["skipped_updates"] == 0
    assert metrics["updates"] == STEPS - RANDOM_STEPS
