"""Sample efficiency: rankrl's Oracle against Stable-Baselines3's SAC on the same env, sizes and seeds.

Both learn the same Meta-World task from its dense reward, with the same
networks (hidden layers), batch size, learning rates, discount and target
rate, one update per environment step, on rankrl's environment (same camera-free
state, same initial-state mode) and the same seeds.  Each keeps its own
defaults for everything else: rankrl its preset (PEBBLE warm-up, critic reset,
Huber loss, target clip, reward scaled by its bound, alpha0 = 0.1); SB3 its own
(MSE loss, target update every step, alpha0 = 1, learning_starts = 100).

Both are evaluated every ``--eval-every`` steps on the same deterministic
episodes (rankrl's evaluation seeds and starts, ``eval.starts``; the same mt1
pool), with Meta-World's success flag at any step and at the episode's end.
The script prints the curves and ends with the ratio of the steps SB3 needs to
the steps rankrl needs to first reach 50 % success, averaged over seeds: a ratio
above 1 means rankrl needs fewer steps.  On a seed where either learner stays
below 50 %, the threshold is lowered to the best success both reach, and the
ratio line says which threshold each seed used.
Where only one learner succeeds at all, it prints a bound instead, from the run's
length and the other's first success.  Over several seeds it ends with counts of the seeds on
which each learner was first and ever succeeded, and the mean returns, each with its test.

Run:
    python benchmarks/oracle_vs_sb3.py --quick          # Door Close, paper sizes, 15k steps, one seed (~30 min on one core)
    python benchmarks/oracle_vs_sb3.py --task drawer-open --init-states fixed --steps 40000 --seeds 0 1
    python benchmarks/oracle_vs_sb3.py --ours runs/diagnose/base/drawer-open/oracle/seed0   # reuse a finished Oracle run
    python benchmarks/oracle_vs_sb3.py --ours results/reproduce/door-close/oracle/seed0 --steps 50000   # its first 50k steps

``--ours DIR`` takes rankrl's curve from a finished Oracle run (its config.json sets the
task, starts, sizes, steps, seed and evaluation) and trains only SB3 to match.

SB3's curves are kept in ``--sb3-cache`` (default runs/sb3-curves), one CSV per
configuration, and reused by any later call with the same settings.  A 100k-step
SB3 run at the paper's sizes takes about 2 h on one core, so it can run beside
rankrl's instead of after it:

    python benchmarks/oracle_vs_sb3.py --sb3-only --ours runs/mt1/drawer-open/oracle/seed0   # while that run trains
    python benchmarks/oracle_vs_sb3.py --ours runs/mt1/drawer-open/oracle/seed0              # once it has finished

A killed SB3 run keeps a resume point beside its curve (``<curve>.resume/``),
saved after every evaluation, and the same command goes on from there.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import hashlib
import json
import os
import random
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, NamedTuple

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import torch
from scipy.stats import binomtest, fisher_exact

from rankrl.config import TrainConfig, apply_overrides, get_preset
from rankrl.envs import make_env
from rankrl.errors import ConfigError
from rankrl.evaluation import evaluate, evaluation_env_config
from rankrl.loop import EVAL_SEED_OFFSET, train
from rankrl.methods import method_spec
from rankrl.report.stats import mean_sem, paired_ttest
from rankrl.runlog import read_eval
from rankrl.validation import validate


def rankrl_curve(cfg: Any, out: Path) -> list[dict[str, float]]:
    """Train the Oracle with ``cfg``; its evaluation rows (env_step, success_rate, success_rate_final)."""
    train(cfg, out, progress_bar=False)
    return read_eval(out)


def sb3_curve(cfg: Any, resume: Path | None = None) -> list[dict[str, float]]:
    """Train Stable-Baselines3's SAC at ``cfg``'s sizes on rankrl's env; evaluation rows as for rankrl.

    With ``resume``, the run saves a resume point there after every evaluation
    (see :func:`save_resume_point`) and, if it finds one, continues from the latest.
    """
    from stable_baselines3 import SAC as SB3SAC
    from stable_baselines3.common.callbacks import BaseCallback

    seed, s = cfg.loop.seed, cfg.sac
    env = make_env(cfg.env.task, seed, cfg.env)
    eval_env = make_env(cfg.env.task, seed + EVAL_SEED_OFFSET, evaluation_env_config(cfg.env, cfg.eval.starts),
                        pool_seed=seed)
    every = cfg.eval.every_iterations * cfg.loop.steps_per_iteration
    point = latest_resume_point(resume) if resume is not None else None
    rows: list[dict[str, float]] = []
    seconds_before = 0.0
    if point is not None:
        model, rows, seconds_before = load_resume_point(point, env)
        print(f"SB3, seed {seed}: resumed at {model.num_timesteps:,} / {cfg.loop.total_steps:,} steps "
              f"from {point}", flush=True)
    else:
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
    started = time.perf_counter()

    class Evaluate(BaseCallback):
        save_due = False

        def _on_step(self) -> bool:
            if self.num_timesteps % every == 0:
                policy = lambda obs: self.model.predict(obs, deterministic=True)[0]
                r = evaluate(eval_env, policy, cfg.eval.episodes, eval_seed=seed + EVAL_SEED_OFFSET)
                rows.append(
                    {"env_step": float(self.num_timesteps), "success_rate": r.success_rate,
                     "success_rate_final": r.success_rate_final, "mean_return": r.mean_return}
                )
                # a 100k-step run takes hours: one line per evaluation shows that it is alive
                print(f"SB3, seed {seed}: {self.num_timesteps:,} / {cfg.loop.total_steps:,} steps, success "
                      f"{r.success_rate:.0%} / {r.success_rate_final:.0%} (any step / end), return "
                      f"{r.mean_return:,.0f}, {seconds_before + time.perf_counter() - started:,.0f} s", flush=True)
                self.save_due = resume is not None
            return True

        def _on_rollout_start(self) -> None:
            # Saved here, not at the evaluation: by now SB3 has stored the step's
            # transition and made its gradient update, so nothing is lost or repeated.
            if self.save_due:
                save_resume_point(resume, self.model, rows, seconds_before + time.perf_counter() - started)
                self.save_due = False

    try:
        model.learn(total_timesteps=cfg.loop.total_steps - model.num_timesteps, callback=Evaluate(),
                    reset_num_timesteps=point is None)
    finally:
        env.close()
        eval_env.close()
    return rows


def save_resume_point(folder: Path, model: Any, rows: list[dict[str, float]], seconds: float) -> Path:
    """Save everything an SB3 run needs to go on: weights and optimisers, replay buffer, RNG states, rows.

    Each point is its own folder, ``step-<steps>``, and ``state.json`` is written
    last, so a run killed while saving leaves the previous point intact.  Older
    points are removed once the new one is complete.
    """
    point = folder / f"step-{model.num_timesteps:09d}"
    if point.exists():
        shutil.rmtree(point)
    point.mkdir(parents=True)
    model.save(point / "model.zip")
    model.save_replay_buffer(point / "replay.pkl")
    torch.save({"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "random": random.getstate()},
               point / "rng.pt")
    (point / "state.json").write_text(json.dumps({"rows": rows, "seconds": seconds}))
    for old in folder.glob("step-*"):
        if old != point:
            shutil.rmtree(old)
    return point


def latest_resume_point(folder: Path) -> Path | None:
    """The latest complete resume point in ``folder`` (one with its ``state.json``), or None."""
    points = sorted(p for p in folder.glob("step-*") if (p / "state.json").is_file())
    return points[-1] if points else None


def load_resume_point(point: Path, env: Any) -> tuple[Any, list[dict[str, float]], float]:
    """The SB3 model saved at ``point``, on ``env``, with its buffer and RNG states; its rows and seconds.

    SB3 resets the env on loading, so the resumed run begins a fresh episode
    (every save falls on an episode's end when evaluations do).  The env is
    reseeded with the step count, so an ``mt1`` run does not replay the pool
    draws it began with.  The continuation is faithful but not bit-identical to
    an uninterrupted run.
    """
    from stable_baselines3 import SAC as SB3SAC

    model = SB3SAC.load(point / "model.zip", env=env, device="cpu")
    model.load_replay_buffer(point / "replay.pkl")
    rng = torch.load(point / "rng.pt", weights_only=False)
    torch.set_rng_state(rng["torch"])
    np.random.set_state(rng["numpy"])
    random.setstate(rng["random"])
    model.get_env().seed(model.seed + model.num_timesteps)
    state = json.loads((point / "state.json").read_text())
    return model, state["rows"], float(state["seconds"])


SB3_CURVE_COLUMNS = ("env_step", "success_rate", "success_rate_final", "mean_return")


def sb3_settings(cfg: Any) -> dict[str, Any]:
    """Every setting :func:`sb3_curve` reads but the run's length.

    SB3's SAC with constant learning rates does not look at ``total_timesteps``
    before the run ends, so a longer run's first N steps are the N-step run.

    Settings added after curves were cached (``env.hand_init``, ``eval.starts``) are
    left out where they hold what every run did before them, so a curve cached then
    keeps its name (and its hash) for the same run read today.
    """
    s = cfg.sac
    env = dataclasses.asdict(cfg.env)
    if env["hand_init"] == ("rl-vlm-f" if env["init_states"] == "fixed" else "metaworld"):
        del env["hand_init"]
    settings = {
        "task": cfg.env.task, "env": env, "seed": cfg.loop.seed,
        "buffer_capacity": cfg.loop.buffer_capacity, "steps_per_iteration": cfg.loop.steps_per_iteration,
        "eval_every_iterations": cfg.eval.every_iterations, "eval_episodes": cfg.eval.episodes,
        "lr": s.actor_lr, "batch_size": s.batch_size, "tau": s.tau, "gamma": s.gamma,
        "updates_per_step": s.updates_per_step, "hidden": list(s.hidden),
    }
    if cfg.eval.starts != "training":
        settings["eval_starts"] = cfg.eval.starts
    return settings


def _curve_stem(cfg: Any) -> str:
    digest = hashlib.sha256(json.dumps(sb3_settings(cfg), sort_keys=True).encode()).hexdigest()[:12]
    return f"{cfg.env.task}-{cfg.env.init_states}-seed{cfg.loop.seed}-{digest}"


def sb3_curve_path(cache: Path, cfg: Any) -> Path:
    """Where SB3's curve for ``cfg`` is kept: task, starts, seed, a hash of the other settings, steps."""
    return cache / f"{_curve_stem(cfg)}-{cfg.loop.total_steps}.csv"


def sb3_resume_folder(cache: Path, cfg: Any) -> Path:
    """Where an unfinished SB3 run for ``cfg`` keeps its resume points (removed once its curve is written)."""
    return sb3_curve_path(cache, cfg).with_suffix(".resume")


def find_cached_curve(cache: Path, cfg: Any) -> Path | None:
    """The shortest cached curve with ``cfg``'s settings that covers ``cfg.loop.total_steps``, or None."""
    covering = []
    for path in cache.glob(f"{_curve_stem(cfg)}-*.csv"):
        steps = path.stem.rsplit("-", 1)[1]
        if steps.isdigit() and int(steps) >= cfg.loop.total_steps:
            covering.append((int(steps), path))
    return min(covering)[1] if covering else None


def cached_sb3_curve(cfg: Any, cache: Path | None) -> tuple[list[dict[str, float]], Path | None]:
    """SB3's curve for ``cfg`` and the cached file it came from (None: trained now).

    A cached longer run serves a shorter one, cut at ``cfg.loop.total_steps``.  A
    newly trained curve is written to a temporary file and renamed, so a killed
    run leaves no partial curve to be mistaken for a finished one.  It leaves its
    latest resume point instead, and the next call with the same settings goes on
    from there.
    """
    found = find_cached_curve(cache, cfg) if cache is not None else None
    if found is not None:
        with found.open(newline="") as f:
            rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
        return [row for row in rows if row["env_step"] <= cfg.loop.total_steps], found
    resume = sb3_resume_folder(cache, cfg) if cache is not None else None
    rows = sb3_curve(cfg, resume)
    if cache is not None:
        path = sb3_curve_path(cache, cfg)
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_suffix(".partial")
        with partial.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=SB3_CURVE_COLUMNS, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(rows)
        partial.replace(path)
        shutil.rmtree(resume, ignore_errors=True)
    return rows, None


def steps_to(curve: list[dict[str, float]], level: float, key: str = "success_rate") -> float | None:
    """The first evaluated step at which ``key`` reaches ``level``, or None."""
    return next((row["env_step"] for row in curve if row[key] >= level - 1e-9), None)


def first_success(curve: list[dict[str, float]]) -> float | None:
    """The first evaluated step with any success, or None."""
    return next((row["env_step"] for row in curve if row["success_rate"] > 0), None)


def compare(ours: list[dict[str, float]], theirs: list[dict[str, float]]) -> tuple[float, float | None, float | None]:
    """(level, rankrl's steps, SB3's steps): 50 % success, or the best success both reach when lower."""
    best_both = min(max(r["success_rate"] for r in ours), max(r["success_rate"] for r in theirs))
    level = 0.5 if best_both >= 0.5 else best_both
    if level <= 0:
        return 0.0, None, None
    return level, steps_to(ours, level), steps_to(theirs, level)


class SeedResult(NamedTuple):
    """One seed's comparison: both curves over ``steps`` steps, and each learner's seconds (None: unknown)."""

    seed: int
    steps: int
    ours: list[dict[str, float]]
    theirs: list[dict[str, float]]
    t_ours: float | None
    t_theirs: float | None


def run_seconds(run: Path) -> float | None:
    """The training time a finished run's summary.json records (the sum of its phases), if any."""
    try:
        return float(sum(json.loads((run / "summary.json").read_text())["wall_seconds"].values()))
    except (OSError, KeyError, ValueError, AttributeError):
        return None


def _seconds(value: float | None, unknown: str = "time not recorded") -> str:
    return unknown if value is None else f"{value:,.0f} s"


def _steps(value: float | None) -> str:
    return "never" if value is None else f"{int(value):,}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true",
                   help="Door Close, paper sizes (3x256, batch 512, 18 warm-up iterations), 15,000 steps, seed 0")
    p.add_argument("--task", default="drawer-open")
    p.add_argument("--init-states", default="fixed", choices=("random", "mt1", "fixed"))
    p.add_argument("--preset", default="quickstart",
                   help="sizes of both learners: the quickstart preset's (SAC 2x128, batch 256) or the paper's (3x256, 512)")
    p.add_argument("--steps", type=int, default=None,
                   help="environment steps (default 40,000; with --ours, the run's own, and a smaller value "
                        "compares only the run's first STEPS steps)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--eval-every", type=int, default=5_000)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--ours", type=Path, nargs="+", default=None,
                   help="finished rankrl Oracle run directories to compare against instead of training rankrl")
    p.add_argument("--sb3-only", action="store_true",
                   help="with --ours: train (and cache) only SB3's curves; the runs may still be training")
    p.add_argument("--sb3-cache", type=Path, default=Path("runs/sb3-curves"),
                   help="folder of SB3 curves reused across calls (default: runs/sb3-curves)")
    p.add_argument("--no-cache", action="store_true", help="train SB3 afresh and keep nothing")
    args = p.parse_args()
    if args.sb3_only and not args.ours:
        p.error("--sb3-only needs --ours: the runs whose configs SB3 should match")
    cache = None if args.no_cache else args.sb3_cache
    if args.quick:
        # At SAC 2x256 with 4 warm-up iterations (the quickstart's sizes then) neither learner closed the door in
        # 15k steps; at the paper's, rankrl's Oracle did by 10k (results/reproduce).
        args.task, args.preset, args.steps, args.seeds, args.eval_every = "door-close", "paper", 15_000, [0], 2_500
    elif args.steps is None and not args.ours:
        args.steps = 40_000
    torch.set_num_threads(1)

    results: list[SeedResult] = []
    cap = args.steps
    for run in args.ours or []:
        if not (run / "config.json").is_file():
            raise SystemExit(f"--ours {run}: no config.json there (not a rankrl run directory)")
        cfg = TrainConfig.load(run / "config.json")
        if method_spec(cfg.loop.method).learns_reward:
            raise SystemExit(f"--ours {run}: a {cfg.loop.method} run; the comparison needs an Oracle run")
        if not args.sb3_only and not (run / "summary.json").is_file():
            raise SystemExit(f"--ours {run}: not finished (no summary.json); --sb3-only trains SB3 meanwhile")
        if cap is not None:
            if cap > cfg.loop.total_steps:
                raise SystemExit(f"--steps {cap:,}: {run} ran only {cfg.loop.total_steps:,} steps")
            cfg = apply_overrides(cfg, {"loop.total_steps": cap})
        t0 = time.perf_counter()
        theirs, found = cached_sb3_curve(cfg, cache)
        t_theirs = time.perf_counter() - t0
        if found is not None:
            print(f"SB3, seed {cfg.loop.seed}: curve read from {found}")
        else:
            kept = f", kept in {sb3_curve_path(cache, cfg)}" if cache is not None else ""
            print(f"SB3, seed {cfg.loop.seed}: trained in {t_theirs:.0f} s{kept}")
        if args.sb3_only:
            continue
        ours = [row for row in read_eval(run) if row["env_step"] <= cfg.loop.total_steps]
        args.task, args.init_states, args.preset = cfg.env.task, cfg.env.init_states, cfg.preset
        results.append(SeedResult(cfg.loop.seed, cfg.loop.total_steps, ours, theirs, run_seconds(run),
                                  None if found is not None else t_theirs))
    if args.sb3_only:
        return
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
        validate(cfg)  # a bad --task or --init-states stops here, before an hour of training
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            ours = rankrl_curve(cfg, Path(tmp) / "run")
            t1 = time.perf_counter()
        theirs, _ = cached_sb3_curve(cfg, cache)
        t2 = time.perf_counter()
        results.append(SeedResult(seed, args.steps, ours, theirs, t1 - t0, t2 - t1))

    lengths = sorted({r.steps for r in results})  # --ours runs may differ in length
    length = f"{lengths[0]:,} steps" if len(lengths) == 1 else f"{lengths[0]:,} to {lengths[-1]:,} steps (each run's own)"
    print(f"\n{args.task} ({args.init_states} starts), {args.preset} sizes, {length}")
    print(f"{'seed':>4} {'step':>7}  {'rankrl any/end':>15}  {'SB3 any/end':>12}")
    ratios, levels, ahead, behind = [], [], [], []
    for seed, steps, ours, theirs, t_ours, t_theirs in results:
        for a, b in zip(ours, theirs):
            print(f"{seed:>4} {int(a['env_step']):>7}  {a['success_rate']:>7.0%} /{a['success_rate_final']:>5.0%}"
                  f"  {b['success_rate']:>5.0%} /{b['success_rate_final']:>5.0%}")
        level, s_ours, s_theirs = compare(ours, theirs)
        if level > 0:
            reached = f"steps to {level:.0%} success: rankrl {_steps(s_ours)}, SB3 {_steps(s_theirs)}"
            ratios.append(s_theirs / s_ours)
            levels.append((seed, level))
        else:  # one of them never succeeded: when did the other first?
            s_ours, s_theirs = first_success(ours), first_success(theirs)
            reached = f"first success: rankrl {_steps(s_ours)}, SB3 {_steps(s_theirs)}"
            # where only one succeeded, a bound from the run's length is all one can say
            if s_ours is None and s_theirs is not None:
                behind.append((steps / s_theirs, steps))
            if s_ours is not None and s_theirs is None:
                ahead.append((steps / s_ours, steps))
        print(f"     seed {seed}: rankrl {_seconds(t_ours)}, SB3 {_seconds(t_theirs, 'read from the cache')}; {reached}")
    # one line per kind of seed: a ratio where both reached a level, bounds where only one succeeded
    if ratios:
        print(f"\nratio (SB3 steps / rankrl steps to {threshold_text(levels)}; mean over {len(ratios)} of "
              f"{len(results)} seeds): {np.mean(ratios):.2f}x")
    if ahead:
        bound, length = min(ahead)
        print(f"\nratio: above {bound:.2f}x on {len(ahead)} seed(s): rankrl succeeded and SB3 never did in "
              f"{length:,} steps, so SB3 needs more than {bound:.2f}x rankrl's steps to its first success "
              "(the lowest bound over those seeds)")
    if behind:
        bound, length = min(behind)
        print(f"\nratio: below {1 / bound:.2f}x on {len(behind)} seed(s): SB3 succeeded and rankrl never did in "
              f"{length:,} steps, so rankrl needs more than {bound:.1f}x SB3's steps to its first success "
              "(the lowest bound over those seeds)")
    if not (ratios or ahead or behind):
        print("\nratio: undefined (neither succeeded)")
    if len(results) > 1:  # the lines above each cover some seeds; these cover them all
        for line in seed_summary([(r.ours, r.theirs) for r in results]):
            print(line)


def threshold_text(levels: list[tuple[int, float]]) -> str:
    """The success thresholds the ratio used, from each seed's (seed, level): 50 %, or where it was lowered."""
    lowered = [(seed, level) for seed, level in levels if level < 0.5]
    if not lowered:
        return "50% success"
    where = ", ".join(f"{level:.0%} on seed {seed}" for seed, level in lowered)
    return f"50% success, lowered to the best both reached where one stayed below 50%: {where}"


def first_learner(ours: list[dict[str, float]], theirs: list[dict[str, float]]) -> str:
    """Who reached success first on one seed: ``rankrl``, ``SB3``, ``level`` or ``neither``."""
    level, s_ours, s_theirs = compare(ours, theirs)
    if level == 0:  # no level both reached: at most one of them ever succeeded
        return "rankrl" if first_success(ours) is not None else "SB3" if first_success(theirs) is not None else "neither"
    return "rankrl" if s_ours < s_theirs else "SB3" if s_theirs < s_ours else "level"


def seed_summary(curves: list[tuple[list[dict[str, float]], list[dict[str, float]]]]) -> list[str]:
    """The comparison over several seeds (rankrl's curve and SB3's for each), as printed lines.

    How many seeds each learner succeeded first on, with a two-sided sign test over the seeds
    one of them led; how many seeds each succeeded on at all, with Fisher's exact test; the
    mean evaluation return at each step and over the whole run, with a paired t-test (the
    seed is the unit).  From one fixed start every evaluation succeeds all or not at all, so
    the step of a first success is noisy; the counts and the returns are steadier."""
    n = len(curves)
    firsts = [first_learner(ours, theirs) for ours, theirs in curves]
    count = {who: firsts.count(who) for who in ("rankrl", "SB3", "level", "neither")}
    lines = [f"\nover {n} seeds: rankrl first on {count['rankrl']}, SB3 first on {count['SB3']}, "
             f"level on {count['level']}, neither succeeded on {count['neither']}"]
    led = count["rankrl"] + count["SB3"]
    if led:
        p = binomtest(count["rankrl"], led).pvalue
        lines.append(f"sign test over the {led} seed(s) one learner led: p = {p:.3f}")
    ours_hit = sum(first_success(ours) is not None for ours, _ in curves)
    theirs_hit = sum(first_success(theirs) is not None for _, theirs in curves)
    p = fisher_exact([[ours_hit, n - ours_hit], [theirs_hit, n - theirs_hit]]).pvalue
    lines.append(f"succeeded at some evaluation: rankrl on {ours_hit} of {n} seeds, SB3 on {theirs_hit} of {n} "
                 f"(Fisher's exact test p = {p:.3f})")
    steps = min(min(len(ours), len(theirs)) for ours, theirs in curves)  # the evaluations every seed has
    # returns[learner, seed, evaluation]
    returns = np.array([[[row["mean_return"] for row in curve[:steps]] for curve in pair] for pair in zip(*curves)])
    lines.append(f"\nmean evaluation return over {n} seeds\n{'step':>7}  {'rankrl':>8}  {'SB3':>8}")
    for i, (ours, theirs) in enumerate(returns.mean(axis=1).T):
        lines.append(f"{int(curves[0][0][i]['env_step']):>7}  {ours:>8.0f}  {theirs:>8.0f}")
    ours_mean, theirs_mean = returns.mean(axis=2)
    test = paired_ttest(ours_mean, theirs_mean)
    (m_ours, e_ours), (m_theirs, e_theirs) = mean_sem(ours_mean), mean_sem(theirs_mean)
    tested = f"paired t-test p = {test.p:.3f}" if np.isfinite(test.p) else "no paired t-test (the same difference on every seed)"
    lines.append(f"over all {steps} evaluations, mean ± SEM over seeds: rankrl {m_ours:,.0f} ± {e_ours:,.0f}, "
                 f"SB3 {m_theirs:,.0f} ± {e_theirs:,.0f}; {tested}")
    return lines


if __name__ == "__main__":
    try:
        main()
    except ConfigError as e:  # a user's setting: one line, no traceback
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
