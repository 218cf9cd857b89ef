"""Tiny but complete training configurations for the loop's tests."""

from __future__ import annotations

from typing import Any

from rankrl.config import TrainConfig, apply_overrides, quickstart_preset
from rankrl.teachers.base import Query, TeacherResult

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


STATE_RUN = {
    "reward.input": "state",  # the simulated teacher ranks by progress: no frames need rendering
    "log.video_every": 0,
    "sac.updates_per_step": 0.25,
    "loop.total_steps": 500,
    "loop.warmup_iterations": 1,
    "loop.m": 3,
    "eval.every_iterations": 2,
    "eval.episodes": 1,
    "log.checkpoint_every": 5,
}
"""TINY with a state reward, cut to one warm-up and four feedback iterations of M = 3 queries (seconds)."""


def record_answers(trainer: Any) -> list[tuple[Query, TeacherResult]]:
    """Every query ``trainer``'s teacher is asked from now on, with its answer, appended to the returned list."""
    asked: list[tuple[Query, TeacherResult]] = []
    answer = trainer.teacher.answer

    def recording(queries: list[Query]) -> list[TeacherResult]:
        results = answer(queries)
        asked.extend(zip(queries, results))
        return results

    trainer.teacher.answer = recording
    return asked
