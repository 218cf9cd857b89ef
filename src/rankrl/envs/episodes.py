"""Frames from scripted and random episodes of a task: for labelling trials, tests and benchmarks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rankrl.config import EnvConfig


@dataclass
class FramePool:
    """Rendered frames with where they came from."""

    frames: np.ndarray  # uint8 [N, H, W, 3]
    progress: np.ndarray  # float [N]
    episode: np.ndarray  # int [N]
    step: np.ndarray  # int [N]
    policy: list[str]  # "scripted" | "random", per frame

    def __len__(self) -> int:
        return int(self.progress.shape[0])


def collect_frames(
    task: str,
    seed: int,
    env_config: EnvConfig,
    episodes: int,
    stride: int,
    max_steps: int,
) -> FramePool:
    """Frames every ``stride`` steps of ``episodes`` episodes: the first half scripted, the rest random."""
    from rankrl.envs.metaworld import make_env

    env = make_env(task, seed, env_config)
    rng = np.random.default_rng(seed)
    frames, progress, episode, step, policy = [], [], [], [], []
    n_scripted = (episodes + 1) // 2
    try:
        for ep in range(episodes):
            scripted = ep < n_scripted
            obs, _ = env.reset(seed=seed * 1000 + ep)
            for t in range(1, min(max_steps, env.max_episode_steps) + 1):
                if scripted:
                    action = env.scripted_action(obs)
                else:
                    low, high = env.action_space.low, env.action_space.high
                    action = rng.uniform(low, high).astype(np.float32)
                obs, _, terminated, truncated, info = env.step(action)
                if t % stride == 0:
                    frames.append(env.render_frame())
                    progress.append(float(info["progress"]))
                    episode.append(ep)
                    step.append(t)
                    policy.append("scripted" if scripted else "random")
                if terminated or truncated:
                    break
    finally:
        env.close()
    return FramePool(np.stack(frames), np.asarray(progress), np.asarray(episode), np.asarray(step), policy)
