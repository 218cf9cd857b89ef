"""Sample efficiency: rankrl's Oracle against Stable-Baselines3's SAC on the same env, sizes and seeds.

Both learn the same Meta-World task from its dense reward, with the same
networks (hidden layers), batch size, learning rates, discount and target
rate, one update per environment step, on rankrl's environment (same camera-free
state, same initial-state mode) and the same seeds.  Each keeps its own
defaults for everything else: rankrl its preset (PEBBLE warm-up, critic reset,
Huber loss, target clip, reward scaled by its bound, alpha0 = 0.1); SB3 its own
(MSE loss, target update every step, alpha0 = 1, learning_starts = 100).

Both are evaluated every ``--eval-every`` steps on the same deterministic
episodes (rankrl's evaluation seeds, the same mt1 pool), with Meta-World's
success flag at any step and at the episode's end.  The script prints the
curves and ends with the ratio of the steps SB3 needs to the steps rankrl needs
to first reach 50 % success (or, when one never does, the best success both
reach), averaged over seeds: a ratio above 1 means rankrl needs fewer steps.

Run:
    python benchmarks/oracle_vs_sb3.py --quick          # Door Close, paper sizes, 15k steps, one seed (~30 min on one core)
    python benchmarks/oracle_vs_sb3.py --task drawer-open --init-states fixed --steps 40000 --seeds 0 1
    python benchmarks/oracle_vs_sb3.py --ours runs/diagnose/base/drawer-open/oracle/seed0   # reuse a finished Oracle run
    python benchmarks/oracle_vs_sb3.py --ours results/reproduce/door-close/oracle/seed0 --steps 50000   # its first 50k steps

``--ours DIR`` takes rankrl's curve from a finished Oracle run (its config.json sets the
task, starts, sizes, steps, seed and evaluation) and trains only SB3 to match.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import torch

from rankrl.config import TrainConfig, apply_overrides, get_preset
from rankrl.envs import make_env
from rankrl.evaluation import evaluate
from rankrl.loop import EVAL_SEED_OFFSET, train
from rankrl.runlog import read_eval


def rankrl_curve(cfg: Any, out: Path) -> list[dict[str, float]]:
    """Train the Oracle with ``cfg``; its evaluation rows (env_step, success_rate, success_rate_final)."""
    train(cfg, out, progress_bar=False)
    return read_eval(out)


def sb3_curve(cfg: Any) -> list[dict[str, float]]:
    """Train Stable-Baselines3's SAC at ``cfg``'s sizes on rankrl's env; evaluation rows as for rankrl."""
    from stable_baselines3 import SAC as SB3SAC
    from stable_baselines3.common.callbacks import BaseCallback

    seed, s = cfg.loop.seed, cfg.sac
    env = make_env(cfg.env.task, seed, cfg.env)
    eval_env = make_env(cfg.env.task, seed + EVAL_SEED_OFFSET, cfg.env, pool_seed=seed)
    every = cfg.eval.every_iterations * cfg.loop.steps_per_iteration
    rows: list[dict[str, float]] = []

    class Evaluate(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % every == 0:
                policy = lambda obs: self.model.predict(obs, deterministic=True)[0]
                r = evaluate(eval_env, policy, cfg.eval.episodes, eval_seed=seed + EVAL_SEED_OFFSET)
                rows.append(
                    {"env_step": float(self.num_timesteps), "success_rate": r.success_rate,
                     "success_rate_final": r.success_rate_final, "mean_return": r.mean_return}
                )
            return True

    model = SB3SAC(
        "MlpPolicy",
        env,
        learning_rate=s.actor_lr,
        buffer_size=cfg.loop.buffer_capacity,
        batch_size=s.batch_size,
        tau=s.tau,
        gamma=s.gamma,
        train_freq=1,
        gradient_steps=int(round(s.updates_per_step)),
        policy_kwargs={"net_arch": list(s.hidden)},
        seed=seed,
        device="cpu",
        verbose=0,
    )
    try:
        model.learn(total_timesteps=cfg.loop.total_steps, callback=Evaluate())
    finally:
        env.close()
        eval_env.close()
    return rows


def steps_to(curve: list[dict[str, float]], level: float, key: str = "success_rate") -> float | None:
    """The first evaluated step at which ``key`` reaches ``level``, or None."""
    return next((row["env_step"] for row in curve if row[key] >= level - 1e-9), None)


def compare(ours: list[dict[str, float]], theirs: list[dict[str, float]]) -> tuple[float, float | None, float | None]:
    """(level, rankrl's steps, SB3's steps): 50 % success, or the best success both reach when lower."""
    best_both = min(max(r["success_rate"] for r in ours), max(r["success_rate"] for r in theirs))
    level = 0.5 if best_both >= 0.5 else best_both
    if level <= 0:
        return 0.0, None, None
    return level, steps_to(ours, level), steps_to(theirs, level)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true",
                   help="Door Close, paper sizes (3x256, batch 512, 18 warm-up iterations), 15,000 steps, seed 0")
    p.add_argument("--task", default="drawer-open")
    p.add_argument("--init-states", default="fixed", choices=("random", "mt1", "fixed"))
    p.add_argument("--preset", default="quickstart", help="sizes of both learners: quickstart (2x256, batch 256) or paper (3x256, 512)")
    p.add_argument("--steps", type=int, default=None,
                   help="environment steps (default 40,000; with --ours, the run's own, and a smaller value "
                        "compares only the run's first STEPS steps)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--eval-every", type=int, default=5_000)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--ours", type=Path, nargs="+", default=None,
                   help="finished rankrl Oracle run directories to compare against instead of training rankrl")
    args = p.parse_args()
    if args.quick:
        # At quickstart sizes (2x256, 4 warm-up iterations) neither learner closed the door in
        # 15k steps; at the paper's, rankrl's Oracle did by 10k (results/reproduce).
        args.task, args.preset, args.steps, args.seeds, args.eval_every = "door-close", "paper", 15_000, [0], 2_500
    elif args.steps is None and not args.ours:
        args.steps = 40_000
    torch.set_num_threads(1)

    results = []
    cap = args.steps
    for run in args.ours or []:
        cfg = TrainConfig.load(run / "config.json")
        if cfg.loop.method != "oracle" or not (run / "summary.json").is_file():
            raise SystemExit(f"--ours {run}: not a finished Oracle run")
        if cap is not None:
            if cap > cfg.loop.total_steps:
                raise SystemExit(f"--steps {cap:,}: {run} ran only {cfg.loop.total_steps:,} steps")
            cfg = apply_overrides(cfg, {"loop.total_steps": cap})
        ours = [row for row in read_eval(run) if row["env_step"] <= cfg.loop.total_steps]
        t0 = time.perf_counter()
        theirs = sb3_curve(cfg)
        args.task, args.init_states, args.preset, args.steps = cfg.env.task, cfg.env.init_states, cfg.preset, cfg.loop.total_steps
        results.append((cfg.loop.seed, ours, theirs, float("nan"), time.perf_counter() - t0))
    for seed in ([] if args.ours else args.seeds):
        cfg = apply_overrides(
            get_preset(args.preset),
            {
                "env.task": args.task, "env.init_states": args.init_states, "loop.method": "oracle",
                "loop.seed": seed, "loop.total_steps": args.steps,
                "eval.every_iterations": max(1, args.eval_every // 500), "eval.episodes": args.eval_episodes,
                "log.video_every": 0, "log.tensorboard": False, "log.progress_bar": False,
            },
        )
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            ours = rankrl_curve(cfg, Path(tmp) / "run")
            t1 = time.perf_counter()
        theirs = sb3_curve(cfg)
        t2 = time.perf_counter()
        results.append((seed, ours, theirs, t1 - t0, t2 - t1))

    print(f"\n{args.task} ({args.init_states} starts), {args.preset} sizes, {args.steps:,} steps")
    print(f"{'seed':>4} {'step':>7}  {'rankrl any/end':>15}  {'SB3 any/end':>12}")
    ratios, bounds = [], []
    for seed, ours, theirs, t_ours, t_theirs in results:
        for a, b in zip(ours, theirs):
            print(f"{seed:>4} {int(a['env_step']):>7}  {a['success_rate']:>7.0%} /{a['success_rate_final']:>5.0%}"
                  f"  {b['success_rate']:>5.0%} /{b['success_rate_final']:>5.0%}")
        level, s_ours, s_theirs = compare(ours, theirs)
        print(f"     seed {seed}: {t_ours:.0f} s rankrl, {t_theirs:.0f} s SB3; steps to {level:.0%} success: "
              f"rankrl {s_ours}, SB3 {s_theirs}")
        if level > 0 and s_ours is not None:
            # SB3 never reaching the level counts as needing the whole run.
            ratios.append((s_theirs if s_theirs is not None else args.steps) / s_ours)
        elif steps_to(ours, 0.5) is not None and steps_to(theirs, 0.5) is None:
            # No success level both reach: SB3 never succeeded.  A lower bound is all one can say.
            bounds.append(args.steps / steps_to(ours, 0.5))
    if ratios:
        print(f"\nratio (SB3 steps / rankrl steps to the same success, mean over seeds): {np.mean(ratios):.2f}x")
    elif bounds:
        print(f"\nratio: SB3 never reached 50 % success in {args.steps:,} steps and rankrl did, so SB3 needs more "
              f"than {min(bounds):.1f}x rankrl's steps (the lowest bound over seeds)")
    else:
        print("\nratio: undefined (rankrl reached no success level that SB3 also reached)")


if __name__ == "__main__":
    main()
