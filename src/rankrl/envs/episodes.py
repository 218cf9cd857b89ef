"""Frames from scripted, noisy-scripted and random episodes of a task: for labelling trials, studies, tests and benchmarks.

Three policies drive an episode (:class:`EpisodePlan`):

* ``scripted``: Meta-World's expert policy, which solves the task;
* ``noisy``: the expert policy plus Gaussian action noise, acting at random
  from a ``give_up`` step on, so the episode stops at partial progress;
* ``random``: uniform random actions (exploration; progress stays near 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

from rankrl.config import EnvConfig
from rankrl.errors import ConfigError

POLICIES = ("scripted", "noisy", "random")


@dataclass(frozen=True)
class EpisodePlan:
    """How one episode is driven.

    Attributes:
        policy: one of :data:`POLICIES`.
        noise: standard deviation of the Gaussian noise added to the expert's actions (``noisy``).
        give_up: the step from which a ``noisy`` episode acts at random (None: never).
    """

    policy: str
    noise: float = 0.0
    give_up: Optional[int] = None

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ConfigError("episode policy", self.policy, f"one of {list(POLICIES)}")

    def action(self, env: Any, obs: np.ndarray, t: int, rng: np.random.Generator) -> np.ndarray:
        """The action at step ``t`` (1, 2, ... after reset) of an episode of ``env`` driven by this plan.

        Random actions and action noise are drawn from ``rng``.
        """
        low, high = env.action_space.low, env.action_space.high
        if self.policy == "random" or (self.give_up is not None and t >= self.give_up):
            return rng.uniform(low, high).astype(np.float32)
        action = env.scripted_action(obs)
        if self.noise > 0:
            action = np.clip(action + rng.normal(0.0, self.noise, action.shape), low, high).astype(np.float32)
        return action


@dataclass
class FramePool:
    """Rendered frames with where they came from."""

    frames: np.ndarray  # uint8 [N, H, W, 3]
    progress: np.ndarray  # float [N]
    episode: np.ndarray  # int [N]
    step: np.ndarray  # int [N]
    policy: list[str]  # one of POLICIES, per frame
    states: Optional[np.ndarray] = None  # float32 [N, D]: the observation the frame shows

    def __len__(self) -> int:
        return int(self.progress.shape[0])

    def save(self, path: str | Path, task: str) -> None:
        """Write the pool and its task to one compressed ``.npz`` file (the exact pixels, so the
        same JPEG bytes come out when the frames are encoded again)."""
        extra = {} if self.states is None else {"states": self.states}
        np.savez_compressed(
            Path(path),
            frames=self.frames,
            progress=self.progress,
            episode=self.episode,
            step=self.step,
            policy=np.asarray(self.policy, dtype=str),
            task=np.asarray(task),
            **extra,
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
                states=data["states"] if "states" in data.files else None,
            )
            return pool, str(data["task"])


def run_episodes(
    task: str,
    seed: int,
    env_config: EnvConfig,
    plans: Sequence[EpisodePlan],
    stride: int,
    max_steps: int,
) -> FramePool:
    """Run one episode per plan and keep every ``stride``-th step's frame, progress and observation.

    Episode ``e`` starts from ``reset(seed=seed * 1000 + e)``; one generator
    seeded with ``seed`` draws the action noise and the random actions, in
    episode order, so the pool depends only on its arguments.

    Args:
        task: Meta-World task (short or full name).
        seed: seeds the environment, the initial states and the actions.
        env_config: frame size, camera and the other rendering settings.
        plans: one :class:`EpisodePlan` per episode.
        stride: keep the frame of every ``stride``-th step (steps 1, 2, ... after reset).
        max_steps: episode length (capped at the environment's horizon).

    Returns:
        The frames with their progress, episode index, step, policy and state.
    """
    from rankrl.envs import make_env

    env = make_env(task, seed, env_config)
    rng = np.random.default_rng(seed)
    frames, progress, episode, step, policy, states = [], [], [], [], [], []
    try:
        for ep, plan in enumerate(plans):
            obs, _ = env.reset(seed=seed * 1000 + ep)
            for t in range(1, min(max_steps, env.max_episode_steps) + 1):
                obs, _, terminated, truncated, info = env.step(plan.action(env, obs, t, rng))
                if t % stride == 0:
                    frames.append(env.render_frame())
                    progress.append(float(info["progress"]))
                    episode.append(ep)
                    step.append(t)
                    policy.append(plan.policy)
                    states.append(np.asarray(obs, dtype=np.float32))
                if terminated or truncated:
                    break
    finally:
        env.close()
    return FramePool(
        np.stack(frames), np.asarray(progress), np.asarray(episode), np.asarray(step), policy, np.stack(states)
    )


def collect_frames(
    task: str,
    seed: int,
    env_config: EnvConfig,
    episodes: int,
    stride: int,
    max_steps: int,
) -> FramePool:
    """Frames every ``stride`` steps of ``episodes`` episodes: the first half scripted, the rest random.

    Args:
        task: the task.
        seed: seeds the environment and the random actions.
        env_config: frame size, camera and the other rendering settings.
        episodes: episodes to run (the first half scripted, the rest random).
        stride: keep every n-th frame.
        max_steps: steps per episode at most.
    """
    n_scripted = (episodes + 1) // 2
    plans = [EpisodePlan("scripted" if ep < n_scripted else "random") for ep in range(episodes)]
    return run_episodes(task, seed, env_config, plans, stride, max_steps)
