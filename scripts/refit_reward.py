"""How a run's learned reward orders the buffer, and how refits on the same labels would.

Loads a run's latest checkpoint (read-only: the run directory is copied first),
scores a uniform sample of its replay buffer, and prints Kendall's tau against
ground-truth progress over all frames and over the frames that show progress,
and the mean reward per progress bin.  Then it refits the reward from scratch
on the run's own labels once per ``--logit-scale`` value and prints the same.

``--replay resample fixed`` instead replays the run's label stream: one warm-started
fit per feedback iteration on the labels given so far, as the loop does, once per
validation split (``reward.val_split``), and scores the final reward the same way.

A reward that gives frames of very different progress one value (a flat top
bin row) is saturated: the policy then has nothing to gain from finishing the
task.  docs/reward.md ("The likelihood's scale") explains the measurement.

    python scripts/refit_reward.py runs/logit-scale-1/button-press/pl-k4-m4/seed0 --logit-scale 1 4 10
    python scripts/refit_reward.py runs/cartpole/cartpole/pl-k4-m3/seed0 --logit-scale --replay resample fixed
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from rankrl.checkpoint import latest_checkpoint
from rankrl.config import TrainConfig
from rankrl.loop import Trainer
from rankrl.methods import method_spec
from rankrl.reward import PreferenceDataset, RewardModel, kendall_tau

BINS = ((0.0, 1e-6), (1e-6, 0.2), (0.2, 0.5), (0.5, 0.8), (0.8, 1.0))


def describe(reward: np.ndarray, progress: np.ndarray) -> str:
    moved = progress > 1e-6
    cells = [f"tau {kendall_tau(reward, progress):+.3f}"]
    cells.append(f"tau|progress>0 {kendall_tau(reward[moved], progress[moved]):+.3f}" if moved.sum() > 2 else "tau|progress>0 –")
    for lo, hi in BINS:
        inside = (progress <= hi) if lo == 0 else (progress > lo) & (progress <= hi)
        cells.append(f"[{lo:g},{hi:g}] {reward[inside].mean():+.2f}" if inside.any() else f"[{lo:g},{hi:g}] –")
    return " | ".join(cells)


def labels_up_to(dataset: PreferenceDataset, iteration: int) -> PreferenceDataset:
    """The rankings and pairs of ``dataset`` given in feedback iterations up to ``iteration``."""
    part = PreferenceDataset(dataset.input_kind)
    for table in dataset.ranking_tables().values():
        for i in np.flatnonzero(table.iteration <= iteration):
            uids = table.uids[i]
            strict = table.tiers[i][-1] == len(uids) - 1
            part.add_ranking(uids.tolist(), table.order[i].tolist(), "replay", int(table.iteration[i]),
                             dataset.inputs(uids), tiers=None if strict else table.tiers[i].tolist())
    pairs = dataset.pair_table()
    for i in np.flatnonzero(pairs.iteration <= iteration):
        uids = pairs.uids[i]
        part.add_pair(int(uids[0]), int(uids[1]), float(pairs.label[i]), "replay", int(pairs.iteration[i]), dataset.inputs(uids))
    return part


def replay(trainer: Trainer, split: str) -> RewardModel:
    """A fresh reward fitted once per feedback iteration on the labels so far, warm-started."""
    cfg = trainer.cfg.reward
    model = RewardModel(dataclasses.replace(cfg, val_split=split, warm_start=True),
                        obs_dim=int(np.prod(trainer.env.observation_space.shape)), seed=trainer.seed)
    iterations = np.unique(np.concatenate([t.iteration for t in trainer.dataset.ranking_tables().values()]
                                          + [trainer.dataset.pair_table().iteration]))
    for iteration in iterations:
        model.fit(labels_up_to(trainer.dataset, int(iteration)), method_spec(trainer.method).train_mode)
    return model


def copy_run(run_dir: Path, into: Path) -> Path:
    """The run's config and latest checkpoint only, so the original is never touched."""
    ckpt = latest_checkpoint(run_dir)
    if ckpt is None:
        raise SystemExit(f"{run_dir}: no complete checkpoint to load")
    copy = into / "run"
    (copy / "checkpoints").mkdir(parents=True)
    shutil.copy2(run_dir / "config.json", copy / "config.json")
    shutil.copytree(ckpt, copy / "checkpoints" / ckpt.name)
    (copy / "checkpoints" / "LATEST").write_text(ckpt.name)
    return copy


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", type=Path, help="a run directory with a checkpoint (PL, BT-Kwise, BT-Pairwise, RL-VLM-F)")
    p.add_argument("--logit-scale", type=float, nargs="*", default=[1.0], help="refit once per value (none: no refit)")
    p.add_argument("--replay", nargs="*", default=[], choices=["resample", "fixed"],
                   help="replay the label stream with warm-started fits under each validation split")
    p.add_argument("--frames", type=int, default=4000, help="buffer frames to score (default 4000)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if not (args.run_dir / "config.json").is_file():
        p.error(f"{args.run_dir}: not a run directory (no config.json)")
    cfg = TrainConfig.load(args.run_dir / "config.json")
    if not method_spec(cfg.loop.method).learns_reward:
        p.error(f"{args.run_dir}: an Oracle run learns no reward")
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(cfg, copy_run(args.run_dir, Path(tmp)), resume=True)
        try:
            valid = trainer.buffer.valid_slots()
            rng = np.random.default_rng(args.seed)
            pick = np.sort(rng.choice(valid, size=min(args.frames, len(valid)), replace=False))
            progress = trainer.buffer.progress_of(pick)
            print(f"{args.run_dir}: iteration {trainer.iteration}, {len(valid)} frames in the buffer, "
                  f"{len(trainer.dataset)} labels, {np.mean(progress > 1e-6):.0%} of sampled frames show progress")
            print(f"checkpoint (logit_scale {cfg.reward.logit_scale:g}): {describe(trainer._predict_slots(pick), progress)}")
            model = trainer.reward_model
            for scale in args.logit_scale:
                model.config = dataclasses.replace(model.config, logit_scale=scale)
                metrics = model.fit(trainer.dataset, method_spec(cfg.loop.method).train_mode, reinit=True)
                print(f"refit, logit_scale {scale:g} (val accuracy {metrics['val_accuracy']:.3f}, "
                      f"{metrics['fit_seconds']:.0f} s): {describe(trainer._predict_slots(pick), progress)}", flush=True)
            for split in args.replay:
                trainer.reward_model = replay(trainer, split)
                print(f"replay, val_split {split}: {describe(trainer._predict_slots(pick), progress)}", flush=True)
        finally:
            trainer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
