"""The README's quickstart learns: its own settings, two seeds, against the untrained policy.

The quickstart is the first thing a user runs, so it gets its own learning test (issue 48).
It runs the quickstart preset unchanged but for its length, 20,000 of its 30,000 steps, with
the two seeds side by side on one thread each (under 10 minutes on 2 cores), then compares
each run's best evaluation with the untrained policy's on the same 10 evaluation starts.
docs/learning.md, section 10, has the full runs this test is cut from (results/quickstart/).
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rankrl.config import quickstart_preset
from rankrl.evaluation import evaluate
from rankrl.loop import EVAL_SEED_OFFSET, Trainer

STEPS = 20_000
SEEDS = (0, 1)


def _train(seed: int, out: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "rankrl", "train", "--preset", "quickstart", "--seed", str(seed),
           "--steps", str(STEPS), "--out", str(out), "--no-progress", "--log.video-every", "0"]
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _untrained_success(seed: int, tmp_path: Path) -> float:
    """Success at any step of the policy before any update, on the run's own evaluation starts."""
    cfg = quickstart_preset()
    cfg.loop.seed = seed
    cfg.log.progress_bar = False
    trainer = Trainer(cfg, tmp_path / f"untrained-{seed}")
    try:
        policy = lambda obs: trainer.sac.act(obs, deterministic=True)  # noqa: E731
        return evaluate(trainer.eval_env, policy, cfg.eval.episodes, eval_seed=seed + EVAL_SEED_OFFSET).success_rate
    finally:
        trainer.close()


@pytest.mark.slow
def test_the_quickstart_learns_to_open_the_drawer_on_two_seeds(tmp_path):
    runs = {seed: _train(seed, tmp_path / f"seed{seed}") for seed in SEEDS}
    for seed, proc in runs.items():
        out, _ = proc.communicate(timeout=3600)
        assert proc.returncode == 0, out
    for seed in SEEDS:
        with (tmp_path / f"seed{seed}" / "eval.csv").open() as f:
            success = [float(row["success_rate"]) for row in csv.DictReader(f)]
        untrained = _untrained_success(seed, tmp_path)
        assert untrained == 0.0  # the drawer stays shut unless the policy has learnt to pull it
        assert max(success) >= 0.5, f"seed {seed}: success at 5k...20k steps {success}"
