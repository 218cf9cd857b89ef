"""Deterministic evaluation episodes, success rates and videos.

An episode counts as a success in ``success_rate`` when Meta-World's success
flag is reached at any step (Meta-World's own convention), and in
``success_rate_final`` only when the flag is still set at the last step.  Both
are recorded; ``success_rate`` is the primary number, as in the paper.

Every evaluation uses the same episode seeds (``eval_seed + i``), so the
curves compare policies on the same initial states.  Where those states come
from is ``eval.starts`` (:func:`evaluation_env_config`): by default, distinct
object positions drawn from the task's range, whatever the training start mode.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from rankrl.config import EnvConfig

Policy = Callable[[np.ndarray], np.ndarray]


def evaluation_env_config(env: EnvConfig, starts: str) -> EnvConfig:
    """The environment settings of a run's evaluation episodes (``eval.starts``).

    ``varied``: the training settings with a fresh object position from the task's range at
    every reset (``init_states = "random"``); episode ``i`` resets with seed ``eval_seed + i``, so
    the starts are distinct and the same at every evaluation.  The hand starts as in training.
    ``training``: the training settings unchanged.
    """
    if starts == "training":
        return env
    return dataclasses.replace(env, init_states="random", start_position=None)


@dataclass
class EvalResult:
    success_rate: float
    success_rate_final: float
    mean_return: float
    mean_final_progress: float
    episodes: int
    frames: list[np.ndarray] = field(default_factory=list)

    def row(self, env_step: int, iteration: int) -> dict[str, Any]:
        return {
            "env_step": env_step,
            "iteration": iteration,
            "success_rate": self.success_rate,
            "success_rate_final": self.success_rate_final,
            "mean_return": self.mean_return,
            "mean_final_progress": self.mean_final_progress,
            "episodes": self.episodes,
        }


def evaluate(
    env: Any,
    policy: Policy,
    episodes: int,
    eval_seed: int,
    video_stride: Optional[int] = None,
) -> EvalResult:
    """Run ``episodes`` deterministic episodes; record frames of the first one every ``video_stride`` steps."""
    any_success, final_success, returns, final_progress = [], [], [], []
    frames: list[np.ndarray] = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=eval_seed + episode)
        record = video_stride is not None and episode == 0
        ret, reached, info = 0.0, False, {}
        for t in range(env.max_episode_steps):
            if record and t % video_stride == 0:
                frames.append(env.render_frame())
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            ret += float(reward)
            reached = reached or bool(info.get("success", 0.0))
            if terminated or truncated:
                break
        any_success.append(reached)
        final_success.append(bool(info.get("success", 0.0)))
        returns.append(ret)
        final_progress.append(float(info.get("progress", 0.0)))
    return EvalResult(
        success_rate=float(np.mean(any_success)),
        success_rate_final=float(np.mean(final_success)),
        mean_return=float(np.mean(returns)),
        mean_final_progress=float(np.mean(final_progress)),
        episodes=episodes,
        frames=frames,
    )


def write_video(frames: list[np.ndarray], path: Path, fps: int = 20) -> Optional[Path]:
    """Write frames as an animated GIF (no ffmpeg needed); returns the path, or None with no frames."""
    if not frames:
        return None
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(f) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return path
