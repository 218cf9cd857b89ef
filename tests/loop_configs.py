"""Tiny but complete training configurations for the loop's tests."""

from __future__ import annotations

from typing import Any

from rankrl.config import TrainConfig, apply_overrides, quickstart_preset

TINY = {
    "env.task": "reach",
    "env.image_size": 48,
    "env.max_episode_steps": 100,
    "reward.image_size": 48,
    "reward.epochs": 2,
    "reward.ensemble_size": 2,
    "reward.inference_batch_size": 256,
    "sac.hidden": [32, 32],
    "sac.batch_size": 32,
    "sac.log_every": 50,
    "loop.total_steps": 600,
    "loop.steps_per_iteration": 100,
    "loop.warmup_iterations": 2,
    "loop.buffer_capacity": 1000,
    "loop.k": 3,
    "loop.m": 2,
    "eval.every_iterations": 3,
    "eval.episodes": 2,
    "log.checkpoint_every": 2,
    "log.video_every": 3,
    "log.video_stride": 10,
    "log.progress_bar": False,
}


SMALL_RUN = {"loop.total_steps": 400, "eval.every_iterations": 2, "log.checkpoint_every": 1, "log.video_every": 0}
"""TINY cut to four iterations with a checkpoint after each (the ``finished_tiny_run`` fixture's run)."""


def tiny_config(**overrides: Any) -> TrainConfig:
    """quickstart, shrunk to six 100-step iterations (two of warm-up); dotted overrides on top."""
    return apply_overrides(quickstart_preset(), {**TINY, **overrides})
