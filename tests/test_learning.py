"""The first test that fails when learning breaks: the whole loop, taught by the simulated teacher.

CartPole, PL with K = 4 and M = 4, a state reward learned from rankings only, SAC
on that reward: the policy must balance the pole far better than the untrained
one, which falls within about 50 steps.  Small networks keep it to a few minutes
on 2 CPU cores.
"""

from __future__ import annotations

import csv

import pytest

from rankrl.config import apply_overrides, quickstart_preset
from rankrl.loop import train

STEPS = 12_000
HORIZON = 200


def cartpole_config(seed: int):
    return apply_overrides(
        quickstart_preset(),
        {
            "env.task": "cartpole", "env.init_states": "random", "env.max_episode_steps": HORIZON,
            "reward.input": "state", "reward.mlp_hidden": [64, 64], "reward.epochs": 10, "reward.ensemble_size": 2,
            "sac.hidden": [64, 64], "sac.batch_size": 128,
            "loop.method": "pl", "loop.k": 4, "loop.m": 4, "loop.seed": seed,
            "loop.total_steps": STEPS, "loop.steps_per_iteration": HORIZON, "loop.warmup_iterations": 3,
            "loop.buffer_capacity": STEPS,
            "eval.every_iterations": 5, "eval.episodes": 5,
            "log.video_every": 0, "log.tensorboard": False, "log.progress_bar": False, "log.checkpoint_every": 1000,
        },
    )


@pytest.mark.slow
def test_pl_with_the_simulated_teacher_learns_to_balance_cartpole(tmp_path):
    summary = train(cartpole_config(seed=0), tmp_path)
    with (tmp_path / "eval.csv").open() as f:
        rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
    first, last = rows[0], rows[-3:]
    # after 1,000 steps (warm-up and two feedback iterations) the policy still falls
    assert first["success_rate"] == 0.0 and first["mean_return"] < 0.5 * HORIZON
    # the reward it learned from rankings orders states like the teacher's ground truth
    assert summary["reward_kendall_tau"] > 0.5
    # and SAC on it balances the pole for the whole episode
    assert max(r["success_rate"] for r in last) >= 0.8
    assert max(r["mean_return"] for r in last) > 0.9 * HORIZON
