"""One series of the study: label with the simulated teacher, fit the project's RewardModel at each budget, score held-out frames.

Every fit starts from fresh networks (no warm start across budgets), seeded
by (seed, task, frames per query, queries): PL and BT-Kwise at the same K and
budget start from the same initial weights, bootstrap and validation split.
A budget whose queries were all abstained on leaves the networks untrained;
its row scores that untrained reward (what a user would be left with).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rankrl.buffer.frames import decode_jpegs
from rankrl.methods import method_spec
from rankrl.reward.ensemble import RewardModel
from rankrl.study.grid import Series, StudyGrid
from rankrl.study.labels import derived_seed, label_stream
from rankrl.study.metrics import HeldoutSets, heldout_sets, score_reward
from rankrl.study.pool import StudyPool
from rankrl.study.settings import StudySettings


@dataclass
class TaskContext:
    """What every series of one task needs: the pool, its held-out inputs and the top-1 sets."""

    pool: StudyPool
    heldout_images: np.ndarray  # uint8 [H, S, S, 3] at the CNN's resolution
    heldout_states: np.ndarray  # float32 [H, D]
    heldout: HeldoutSets

    @classmethod
    def build(cls, pool: StudyPool, settings: StudySettings) -> "TaskContext":
        """Decode the held-out frames once and draw the top-1 sets (seeded by the task alone)."""
        ids = pool.heldout_ids
        images = decode_jpegs([pool.jpegs[i] for i in ids], settings.fit.image_size)
        rng = np.random.default_rng(derived_seed(0, "top1-sets", pool.task))
        sets = heldout_sets(pool.progress[ids], settings.eval_k, settings.eval_sets, rng)
        return cls(pool, images, pool.states[ids], sets)

    def heldout_inputs(self, input_kind: str) -> np.ndarray:
        return self.heldout_images if input_kind == "image" else self.heldout_states


def run_series(series: Series, grid: StudyGrid, settings: StudySettings, ctx: TaskContext) -> list[dict[str, Any]]:
    """The rows of ``series``'s budgets, smallest first.

    Args:
        series: the cells to compute (only the budgets it lists).
        grid: the study grid (for the teacher's noise model).
        settings: fit, evaluation and price settings.
        ctx: the task's pool and held-out data.

    Returns:
        One dict per budget with the columns of :data:`rankrl.study.results.COLUMNS`.
    """
    teacher = grid.teacher(series.teacher)
    largest = max(b.queries for b in series.budgets)
    stream = label_stream(ctx.pool, series.method, series.k, teacher, series.seed, largest, series.input)
    reward_config = settings.fit.reward_config(series.input)
    obs_dim = int(ctx.pool.states.shape[1])
    rows = []
    for budget in sorted(series.budgets, key=lambda b: b.queries):
        stream.advance(budget.queries)
        model = RewardModel(reward_config, obs_dim=obs_dim,
                            seed=derived_seed(series.seed, "model", series.task, f"k{series.k}", f"q{budget.queries}"))
        epochs = 0
        if len(stream.dataset):
            epochs = int(model.fit(stream.dataset, method_spec(series.method).train_mode)["epochs"])
        scores = score_reward(model.predict(ctx.heldout_inputs(series.input)), ctx.heldout)
        frames = budget.queries * series.k
        rows.append({
            "task": series.task,
            "input": series.input,
            "method": series.method,
            "k": series.k,
            "teacher": series.teacher,
            "seed": series.seed,
            "queries": budget.queries,
            "budget_frames": "" if budget.budget_frames is None else budget.budget_frames,
            "frames_shown": frames,
            "cost_usd": settings.prices.cost(budget.queries, frames),
            "labels": stream.answered,
            "ties": stream.ties,
            "label_accuracy": stream.label_accuracy,
            "epochs": epochs,
            **scores,
        })
    return rows
