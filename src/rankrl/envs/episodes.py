"""Frames from scripted and random episodes of a task: for labelling trials, tests and benchmarks."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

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

    def save(self, path: str | Path, task: str) -> None:
        """Write the pool and its task to one compressed ``.npz`` file (the exact pixels, so the
        same JPEG bytes come out when the frames are encoded again)."""
        np.savez_compressed(
            Path(path),
            frames=self.frames,
            progress=self.progress,
            episode=self.episode,
            step=self.step,
            policy=np.asarray(self.policy, dtype=str),
            task=np.asarray(task),
        )

    @classmethod
    def load(cls, path: str | Path) -> tuple["FramePool", str]:
        """The pool and task that :meth:`save` wrote.

        Raises:
            OSError: the file cannot be read.
            KeyError: the file is not a saved pool.
        """
        with np.load(Path(path), allow_pickle=False) as data:
            pool = cls(
                frames=data["frames"],
                progress=data["progress"],
                episode=data["episode"],
                step=data["step"],
                policy=[str(p) for p in data["policy"]],
            )
            return pool, str(data["task"])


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
