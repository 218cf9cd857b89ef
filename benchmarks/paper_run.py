"""The whole paper run: a late-run iteration measured phase by phase against each phase's floor, projected to 100k steps.

**What runs.**  The PL cell of ``sweeps/varied.yaml`` on Drawer Open, seed 0: the
``paper`` preset (varied starts) with the simulated teacher, K = 4, M = 4, 64x64 frames for the
teacher and the reward CNN (``env.image_size = reward.image_size = 64``) and
``reward.logit_scale = 10``; then the Oracle cell of the same file.  The cells are
read from the sweep file, so they are the published runs' configurations; the
options change only what they name (``--reward-size`` sets both frame sizes).

**The late-run state** (every part built with the project's own code; the time each part took is printed):

1. *Distinct transitions.*  4 episodes of 500 steps (12 without ``--quick``) of the
   trainer's own environment, driven in turn by Meta-World's scripted policy, by
   the scripted policy with Gaussian noise that turns random at a random step
   (partial progress), and by random actions (:class:`~rankrl.envs.episodes.EpisodePlan`);
   after every step the trainer's renderer draws the frame, as ``Trainer.collect`` does.
2. *The buffer.*  The run's last n iterations are timed (2 with ``--quick``, else 5),
   so the buffer holds the 500 x (200 - n) transitions a run holds before them:
   the distinct ones cycled, the columns through ``ReplayBuffer.load_state_dict``
   and the frames through ``FrameStore.put``, so that every slot holds its own
   JPEG and its decoded reward frame, as in a run.  The timed iterations add their
   own trajectories: the last one relabels exactly 100,000 frames.
3. *The labels.*  ``Trainer.feedback_round`` (uniform sampling, the simulated
   teacher, the dataset's own copies of the JPEGs) once for every feedback
   iteration before the timed ones, with the trainer's iteration set to it: the
   dataset holds the 4 x (200 - n - 18) queries a run has asked by then, fewer
   labels where the teacher abstained on frames of equal progress.  A run draws
   iteration t's queries from the buffer of iteration t; here they come from the
   whole buffer, which changes which frames are labelled, not how many.
4. *One fit of the reward model* on those labels (untimed), so that the timed fits
   are warm-started and find the labelled frames decoded in their input cache, as
   every fit after a run's first does.
5. *Counters.*  ``iteration = 200 - n`` and ``env_step`` = the transitions stored;
   SAC's networks are fresh (an update's cost does not depend on its weights).

So relabelling, reward training, sampling, query building and the checkpoint touch
exactly as many frames and labels as at the end of a run, with the code a run
runs; the last timed iteration evaluates and checkpoints, as a run's last does.
What the frames show does not change any phase's cost.

**Phases and floors** (``Trainer``'s phase timers; floors measured in the same run,
on this machine, at the run's threads and precisions, before and after the timed
iterations, the lower time counting: a floor is a lower bound):

* ``env``: ``Trainer.collect``'s actions and ``env.step``.  Floor: steps x (one
  ``env.step`` + one stochastic ``SAC.act``, each alone in a tight loop).
* ``render``: the renderer and ``ReplayBuffer.add`` (the frame's JPEG encode and its
  decode to the reward's size).  Floor: steps x the renderer alone in a tight loop,
  so the ratio is the frame store's cost.  The Oracle renders nothing: its render
  phase is ``ReplayBuffer.add`` alone, with no floor.
* ``teacher``: the simulated teacher's answers (a VLM's latency is not measured); no floor.
* ``reward_train``: ``RewardModel.fit``.  Floor: the fit's CNN FLOPs at the rate of the
  CNN's own forward pass on a batch already in memory (float32).  FLOPs: per member
  and epoch run, 3 x forward (forward and backward) for the K frames of every
  bootstrapped training query plus a forward for every validation query's frames,
  and one forward of every labelled frame per member for the normalisation.
  Forward FLOPs are the convolution and linear multiply-adds of
  :class:`~rankrl.reward.nets.RewardCNN`, times 2 (:func:`cnn_flops`).
* ``relabel``: ``ReplayBuffer.relabel``.  Floor: buffer frames x members x the CNN's
  forward FLOPs, at the forward rate at ``reward.inference_precision``.
* ``sac``: the iteration's SAC updates.  Floor: ``benchmarks/sac.py::update_flops`` per
  update at the rate ``torch.mm`` reaches on large matrices at ``sac.matmul_precision``.
* ``eval`` (one evaluation / ``eval.every_iterations``): floor: episodes x steps x (one
  ``env.step`` of the evaluation env + one deterministic ``SAC.act``), plus the
  video's frames x the renderer.
* ``checkpoint`` (one checkpoint / ``log.checkpoint_every``): floor: its bytes at the
  rate of one sequential write of 64 MiB with fsync to the same directory.
* ``other``: the iteration's wall time outside every phase (query sampling, the
  held-out Kendall tau, logging); no floor.

**Projection.**  A 100k-step run from the measured unit costs (per step, update, label,
frame, evaluation), iteration by iteration, as ``Trainer.step_iteration`` schedules
them (:func:`project`): warm-up iterations collect (and render, where the cell does)
and make their updates on the state-entropy reward, whose k-NN scan grows with the
buffer (timed separately, at the mean warm-up buffer size, where a cost affine in
the buffer size is exact for the warm-up's total; its floor is cdist's matrix
product, 2 x 512 x 39 FLOPs per buffer state, at the exact float32 ``torch.mm``
rate); feedback iterations run every
phase, relabel scaled by the buffer at that iteration and reward training by its
labels (the state's labels per query); evaluations and checkpoints where the run
makes them, checkpoints scaled by the buffer; ``other`` in every iteration.  The
same projection of the floors gives the floor.  The Oracle cell is measured the
same way on the same transitions (no frames, teacher, reward model or rendering),
over its last iteration (``--quick``) or its last 3.

**Side by side** (``--side-by-side``; part of the full run): SAC updates/s at the paper's
sizes (3x256, batch 512, 39-dim state, 4-dim action, CPU) of 1, 2 and 3 processes
running at once, each with the thread count a ``rankrl train`` process gets by
default (:func:`train_threads`), against one process alone; and the same with one
thread per process.  Goals: 2 side by side each >= 40 % of solo, 3 each >= 25 %.

    python benchmarks/paper_run.py [--quick] [--threads N] [--precision highest|high|medium]
        [--reward-precision float32|bfloat16] [--reward-size 64] [--device auto|cpu|cuda]
        [--compare RUN_DIR]
    python benchmarks/paper_run.py --side-by-side [--quick]
"""

from __future__ import annotations

import rankrl  # noqa: F401  (first: it sets the OpenMP environment torch reads when it loads)

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import torch
from torch import nn

from rankrl.buffer.replay import ReplayBuffer
from rankrl.checkpoint import checkpoints
from rankrl.config import TrainConfig, apply_overrides
from rankrl.envs.episodes import EpisodePlan
from rankrl.loop import PHASES, Trainer
from rankrl.reward.nets import RewardCNN, images_to_tensor
from rankrl.rl.entropy import StateEntropyReward, intrinsic_batch
from rankrl.sweep.spec import load_sweep
from rankrl.task_names import resolve_task

BENCH_DIR = Path(__file__).resolve().parent
if str(BENCH_DIR) not in sys.path:  # loaded by a test: last, so that no benchmark shadows a module
    sys.path.append(str(BENCH_DIR))
from sac import _random_transitions, make_rankrl, matmul_rate, update_flops  # noqa: E402

SWEEP = BENCH_DIR.parent / "sweeps" / "varied.yaml"
TASK = "drawer-open"
ROWS = (*PHASES, "other")
"""The Trainer's phases, then the iteration's time outside them."""
TRUNK_DTYPES = {"float32": None, "bfloat16": torch.bfloat16}
SIDE_BY_SIDE_GOALS = {2: 0.40, 3: 0.25}
"""Runs side by side -> the share of the solo update rate each must keep (issue 44)."""


# ----------------------------------------------------------------------------- FLOPs


def conv_linear_macs(net: nn.Module, image_size: int) -> int:
    """Multiply-adds of the convolutions and linear layers of one forward pass of ``net`` on one square RGB image."""
    macs = 0

    def count(module: nn.Module, _: Any, out: torch.Tensor) -> None:
        nonlocal macs
        if isinstance(module, nn.Conv2d):
            kh, kw = module.kernel_size
            macs += out.numel() * (module.in_channels // module.groups) * kh * kw
        elif isinstance(module, nn.Linear):
            macs += out.numel() * module.in_features

    hooks = [m.register_forward_hook(count) for m in net.modules() if isinstance(m, (nn.Conv2d, nn.Linear))]
    try:
        with torch.inference_mode():
            net(torch.zeros(1, 3, image_size, image_size))
    finally:
        for hook in hooks:
            hook.remove()
    return macs


def cnn_flops(image_size: int) -> float:
    """FLOPs (2 per multiply-add) of one member's forward pass on one frame."""
    return 2.0 * conv_linear_macs(RewardCNN(image_size), image_size)


def fit_flops(forward: float, metrics: dict[str, Any], frames_per_query: int, members: int) -> float:
    """CNN FLOPs of one ``RewardModel.fit`` from its metrics (the epochs each member ran, the query split).

    Per member and epoch: forward and backward (3 x forward) of every frame of the
    bootstrapped training queries (as many as ``num_train``), a forward of every
    validation query's frames; then one forward of every labelled frame per member
    (the normalisation's statistics).
    """
    per_epoch = frames_per_query * forward * (3 * metrics["num_train"] + metrics["num_val"])
    return sum(metrics["member_epochs"]) * per_epoch + members * metrics["num_frames"] * forward


# ----------------------------------------------------------------------------- projection


@dataclass(frozen=True)
class Schedule:
    """What a run does, iteration by iteration (``Trainer.step_iteration``'s schedule)."""

    iterations: int
    steps_per_iteration: int
    warmup_iterations: int
    buffer_capacity: int
    batch_size: int
    updates_per_iteration: int
    queries_per_iteration: int
    labels_per_query: float
    eval_every: int
    checkpoint_every: int
    feedback: bool

    @classmethod
    def of(cls, trainer: Trainer, labels_per_query: float = 1.0) -> Schedule:
        cfg = trainer.cfg
        return cls(
            iterations=cfg.iterations,
            steps_per_iteration=cfg.loop.steps_per_iteration,
            warmup_iterations=cfg.loop.warmup_iterations,
            buffer_capacity=cfg.loop.buffer_capacity,
            batch_size=cfg.sac.batch_size,
            updates_per_iteration=int(round(cfg.loop.steps_per_iteration * cfg.sac.updates_per_step)),
            queries_per_iteration=cfg.loop.m if trainer.uses_teacher else 0,
            labels_per_query=labels_per_query,
            eval_every=cfg.eval.every_iterations,
            checkpoint_every=cfg.log.checkpoint_every,
            feedback=trainer.uses_teacher,
        )

    def buffer_size(self, iteration: int) -> int:
        """Transitions stored after iteration ``iteration``'s collection."""
        return min(self.buffer_capacity, self.steps_per_iteration * (iteration + 1))

    def labels(self, iteration: int) -> float:
        """Labels the reward model is fitted on in feedback iteration ``iteration``."""
        return self.labels_per_query * self.queries_per_iteration * (iteration - self.warmup_iterations + 1)

    def warmup_mean_buffer(self) -> float:
        """Mean buffer size over the warm-up updates (iterations with a batch's worth of transitions)."""
        sizes = [self.buffer_size(i) for i in range(self.warmup_iterations) if self.buffer_size(i) >= self.batch_size]
        return float(np.mean(sizes)) if sizes else 0.0


@dataclass(frozen=True)
class UnitCosts:
    """Seconds per unit of work of each phase (measured, or a floor)."""

    env_step: float = 0.0
    render_step: float = 0.0
    """Rendering and ``ReplayBuffer.add`` (all the Oracle's render phase holds), per step."""
    teacher_iteration: float = 0.0
    reward_label: float = 0.0
    """Reward training, per label the fit trains on."""
    relabel_frame: float = 0.0
    sac_update: float = 0.0
    knn_state: float = 0.0
    """A warm-up update's k-NN scan, per buffer state."""
    eval: float = 0.0
    """One evaluation."""
    checkpoint_frame: float = 0.0
    """One checkpoint, per buffer frame."""
    other_iteration: float = 0.0


def project(schedule: Schedule, costs: UnitCosts) -> dict[str, float]:
    """Seconds of a whole run per phase (:data:`ROWS`), iteration by iteration as the Trainer schedules the work."""
    s, c = schedule, costs
    out = dict.fromkeys(ROWS, 0.0)
    for i in range(s.iterations):
        size = s.buffer_size(i)
        warm = i < s.warmup_iterations
        out["env"] += s.steps_per_iteration * c.env_step
        out["render"] += s.steps_per_iteration * c.render_step
        if s.feedback and not warm:
            out["teacher"] += c.teacher_iteration
            out["reward_train"] += s.labels(i) * c.reward_label
            out["relabel"] += size * c.relabel_frame
        if size >= s.batch_size:
            out["sac"] += s.updates_per_iteration * (c.sac_update + (c.knn_state * size if warm else 0.0))
        last = i + 1 == s.iterations
        if (i + 1) % s.eval_every == 0 or last:
            out["eval"] += c.eval
        if (i + 1) % s.checkpoint_every == 0 or last:
            out["checkpoint"] += size * c.checkpoint_frame
        out["other"] += c.other_iteration
    return out


# ----------------------------------------------------------------------------- the late-run state


def cell_config(method: str, overrides: dict[str, Any]) -> TrainConfig:
    """The ``sweeps/varied.yaml`` cell of ``method`` on Drawer Open, seed 0, with ``overrides``."""
    task = resolve_task(TASK)
    run = next(r for r in load_sweep(SWEEP).runs if r.method == method and r.seed == 0 and resolve_task(r.task) == task)
    return apply_overrides(run.config, {"log.progress_bar": False, "log.tensorboard": False, **overrides})


@dataclass
class Transitions:
    """Recorded transitions, row by row, with the frame rendered after each step (or none)."""

    obs: np.ndarray
    action: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray
    progress: np.ndarray
    gt_reward: np.ndarray
    frames: np.ndarray | None

    def __len__(self) -> int:
        return len(self.obs)


def episode_plans(episodes: int, seed: int = 0) -> list[EpisodePlan]:
    """Scripted, noisy-scripted (random from a random step on) and random episodes in turn, for varied progress."""
    rng = np.random.default_rng(seed)
    plans = []
    for e in range(episodes):
        kind = ("scripted", "noisy", "random")[e % 3]
        plans.append(EpisodePlan("noisy", 0.3, int(rng.integers(50, 400))) if kind == "noisy" else EpisodePlan(kind))
    return plans


def record_transitions(trainer: Trainer, plans: list[EpisodePlan], seed: int = 0) -> Transitions:
    """One episode per plan on the trainer's env, every transition kept with the frame the trainer would render."""
    env = trainer.env
    rng = np.random.default_rng(seed)
    rows: dict[str, list[Any]] = {f.name: [] for f in fields(Transitions)}
    for e, plan in enumerate(plans):
        obs, _ = env.reset(seed=seed * 1000 + e)
        for t in range(1, env.max_episode_steps + 1):
            action = plan.action(env, obs, t, rng)
            next_obs, reward, terminated, truncated, info = env.step(action)
            row = {"obs": obs, "action": action, "next_obs": next_obs, "terminated": terminated,
                   "progress": info["progress"], "gt_reward": reward}
            for name, value in row.items():
                rows[name].append(value)
            if trainer.needs_frames:
                rows["frames"].append(env.render_frame())
            obs = next_obs
            if terminated or truncated:
                break
    arrays = {name: np.asarray(values, dtype=np.float32) for name, values in rows.items() if name != "frames"}
    return Transitions(**arrays, frames=np.stack(rows["frames"]) if rows["frames"] else None)


def load_transitions(buffer: ReplayBuffer, tr: Transitions, n: int, chunk: int = 4096) -> None:
    """Fill ``buffer`` (and its frame store) with ``n`` transitions, ``tr`` cycled, through their own APIs."""
    order = np.arange(n) % len(tr)
    names = ("obs", "action", "next_obs", "terminated", "progress", "gt_reward")
    columns = {name: torch.from_numpy(getattr(tr, name)[order]) for name in names}
    columns["learned_reward"] = torch.zeros(n)
    dims = {"capacity": buffer.capacity, "obs_dim": buffer.obs_dim, "act_dim": buffer.act_dim}
    buffer.load_state_dict({**dims, "total_added": n, "columns": columns})
    if buffer.frame_store is not None:
        for start in range(0, n, chunk):
            slots = np.arange(start, min(n, start + chunk))
            buffer.frame_store.put(slots, tr.frames[order[slots]])


def to_late_run(trainer: Trainer, tr: Transitions, timed: int) -> dict[str, float]:
    """Bring a fresh Trainer to the start of its last ``timed`` iterations (see the module docstring).

    Returns the seconds each step took (filling, labelling, the first fit).
    """
    cfg = trainer.cfg
    start = cfg.iterations - timed
    stored = start * cfg.loop.steps_per_iteration
    took: dict[str, float] = {}
    t0 = time.perf_counter()
    load_transitions(trainer.buffer, tr, stored)
    took["fill_s"] = time.perf_counter() - t0
    if trainer.uses_teacher:
        t0 = time.perf_counter()
        for iteration in range(cfg.loop.warmup_iterations, start):
            trainer.iteration = iteration
            trainer.feedback_round()
        took["label_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        trainer.reward_model.fit(trainer.dataset, mode=trainer.spec.train_mode)
        trainer.reward_fitted = True
        took["first_fit_s"] = time.perf_counter() - t0
    trainer.iteration, trainer.env_step = start, stored
    trainer.timer.pop_iteration()  # the labelling rounds' teacher time is no timed iteration's
    return took


# ----------------------------------------------------------------------------- timing


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def per_call(fn: Callable[[], Any], n: int, rounds: int = 3, setup: Callable[[], Any] | None = None) -> float:
    """Seconds per call of ``fn`` in a tight loop of ``n`` calls: the best of ``rounds`` (``setup`` before each, untimed)."""
    best = math.inf
    for _ in range(rounds):
        if setup is not None:
            setup()
        start = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - start) / n)
    return best


def env_step_seconds(env: Any, n: int) -> float:
    """``env.step`` alone, random actions, from a reset."""
    space = env.action_space
    actions = np.random.default_rng(0).uniform(space.low, space.high, (n, *space.shape)).astype(np.float32)
    state = {"i": 0}

    def reset() -> None:
        env.reset(seed=0)
        state["i"] = 0

    def step() -> None:
        env.step(actions[state["i"]])
        state["i"] += 1

    return per_call(step, min(n, env.max_episode_steps), setup=reset)


def cnn_forward_rate(trainer: Trainer, precision: str, repeats: int) -> float:
    """FLOP/s of one member's forward pass on a batch of ``compute_chunk`` frames already on the device."""
    model = trainer.reward_model
    size, chunk = model.config.image_size, model.compute_chunk
    frames = np.random.default_rng(0).integers(0, 256, (chunk, size, size, 3), dtype=np.uint8)
    x = images_to_tensor(frames, size, model.device)
    member, dtype = model.members[0], TRUNK_DTYPES[precision]

    def forward() -> None:
        with torch.inference_mode():
            member(x, dtype)
        _sync(model.device)

    forward()
    return cnn_flops(size) * chunk / per_call(forward, repeats)


def write_seconds_per_byte(directory: Path, nbytes: int = 64 * 1024**2) -> float:
    """One sequential write of ``nbytes`` with fsync, per byte."""
    data = np.random.default_rng(0).integers(0, 256, nbytes, dtype=np.uint8).tobytes()
    path = directory / "write-rate.bin"
    start = time.perf_counter()
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    seconds = time.perf_counter() - start
    path.unlink()
    return seconds / nbytes


def knn_seconds_per_state(trainer: Trainer, tr: Transitions, size: int, repeats: int) -> float:
    """A warm-up batch's state-entropy reward (``intrinsic_batch``) on a buffer of ``size`` states, per state."""
    buffer = ReplayBuffer(size, trainer.buffer.obs_dim, trainer.buffer.act_dim, device=trainer.device)
    load_transitions(buffer, tr, size)
    entropy = StateEntropyReward(k=trainer.cfg.loop.entropy_k)
    generator = torch.Generator(device=trainer.device).manual_seed(0)

    def batch() -> None:
        intrinsic_batch(buffer, trainer.cfg.sac.batch_size, generator, entropy)
        _sync(trainer.device)

    batch()
    return per_call(batch, repeats) / size


def time_iterations(trainer: Trainer, n: int) -> dict[str, Any]:
    """Run ``n`` iterations; their lines, the seconds per phase (checkpoints included) and the wall time."""
    before = dict(trainer.timer.total)
    lines, wall = [], 0.0
    for _ in range(n):
        start = time.perf_counter()
        line = trainer.step_iteration()
        _sync(trainer.device)
        wall += time.perf_counter() - start
        line["buffer_size"] = trainer.buffer.size
        lines.append(line)
    seconds = {p: trainer.timer.total.get(p, 0.0) - before.get(p, 0.0) for p in PHASES}
    seconds["other"] = wall - sum(seconds.values())
    return {"lines": lines, "seconds": seconds, "wall": wall}


def checkpoint_bytes(run_dir: Path) -> int:
    newest = checkpoints(run_dir)[0]
    return sum(p.stat().st_size for p in newest.rglob("*") if p.is_file())


# ----------------------------------------------------------------------------- one cell


def measure_floors(trainer: Trainer, quick: bool) -> dict[str, Any]:
    """The tight-loop times (seconds) and FLOP rates every floor is made of, on the machine as it is now."""
    cfg, device = trainer.cfg, trainer.device
    reps = 100 if quick else 300
    obs = trainer.env.reset(seed=0)[0]
    floors: dict[str, Any] = {
        "matmul_flops_per_s": {p: matmul_rate(device, quick, p)["large"] for p in {cfg.sac.matmul_precision, "highest"}},
        "act_s": per_call(lambda: trainer.sac.act(obs), reps),
        "act_deterministic_s": per_call(lambda: trainer.sac.act(obs, deterministic=True), reps),
        "env_step_s": env_step_seconds(trainer.env, reps),
        "eval_env_step_s": env_step_seconds(trainer.eval_env, reps),
        "render_s": per_call((trainer.env if trainer.needs_frames else trainer.eval_env).render_frame, reps),
    }
    if trainer.uses_teacher:
        precisions = {"float32", cfg.reward.inference_precision}
        floors["cnn_forward_flops_per_s"] = {p: cnn_forward_rate(trainer, p, 5 if quick else 20) for p in precisions}
    return floors


def best_floors(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """The lower time and the higher rate of two measurements of :func:`measure_floors` (a floor is a lower bound)."""
    return {k: {p: max(r, b[k][p]) for p, r in v.items()} if isinstance(v, dict) else min(v, b[k]) for k, v in a.items()}


def measure_cell(trainer: Trainer, tr: Transitions, timed: int, quick: bool) -> dict[str, Any]:
    """Time the trainer's last ``timed`` iterations, with every floor measured before and after them.

    Returns the unit costs measured and their floors (for :func:`project`), and one
    late-run iteration's seconds per phase and their floors.
    """
    cfg = trainer.cfg
    steps = cfg.loop.steps_per_iteration
    schedule = Schedule.of(trainer)
    if trainer.uses_teacher:
        asked = cfg.loop.m * (trainer.iteration - cfg.loop.warmup_iterations)
        schedule = replace(schedule, labels_per_query=len(trainer.dataset) / max(asked, 1))
    knn = knn_seconds_per_state(trainer, tr, max(int(schedule.warmup_mean_buffer()), 1), 5 if quick else 20)
    before = measure_floors(trainer, quick)
    timing = time_iterations(trainer, timed)
    floors = best_floors(before, measure_floors(trainer, quick))
    seconds, lines = timing["seconds"], timing["lines"]
    sizes = [line["buffer_size"] for line in lines]
    fits = [line["reward"] for line in lines if "reward" in line]
    labels = [line["dataset"]["labels"] for line in lines if "reward" in line]
    ckpt_bytes = checkpoint_bytes(trainer.run_dir)

    measured = UnitCosts(
        env_step=seconds["env"] / (timed * steps),
        render_step=seconds["render"] / (timed * steps),
        teacher_iteration=seconds["teacher"] / timed,
        reward_label=seconds["reward_train"] / sum(labels) if labels else 0.0,
        relabel_frame=seconds["relabel"] / sum(sizes),
        sac_update=seconds["sac"] / (timed * schedule.updates_per_iteration),
        knn_state=knn,
        eval=seconds["eval"],
        checkpoint_frame=seconds["checkpoint"] / sizes[-1],
        other_iteration=seconds["other"] / timed,
    )
    mm = floors["matmul_flops_per_s"]
    obs_dim, act_dim = trainer.buffer.obs_dim, trainer.buffer.act_dim
    video_frames = math.ceil(cfg.env.max_episode_steps / cfg.log.video_stride) if cfg.log.video_every > 0 else 0
    floor = UnitCosts(
        env_step=floors["env_step_s"] + floors["act_s"],
        render_step=floors["render_s"] if trainer.needs_frames else 0.0,
        sac_update=update_flops(obs_dim, act_dim, tuple(cfg.sac.hidden), cfg.sac.batch_size)["rankrl"]
        / mm[cfg.sac.matmul_precision],
        knn_state=2.0 * cfg.sac.batch_size * obs_dim / mm["highest"],  # cdist's matrix product
        eval=cfg.eval.episodes * cfg.env.max_episode_steps * (floors["eval_env_step_s"] + floors["act_deterministic_s"])
        + video_frames * floors["render_s"],
        checkpoint_frame=ckpt_bytes * write_seconds_per_byte(trainer.run_dir) / sizes[-1],
    )
    if trainer.uses_teacher:
        forward = cnn_flops(cfg.reward.image_size)
        rates = floors["cnn_forward_flops_per_s"]
        flops = sum(fit_flops(forward, m, cfg.loop.k, cfg.reward.ensemble_size) for m in fits)
        floor = replace(
            floor,
            relabel_frame=cfg.reward.ensemble_size * forward / rates[cfg.reward.inference_precision],
            reward_label=flops / rates["float32"] / sum(labels) if labels else 0.0,
        )
        floors.update(cnn_forward_flops=forward, reward_fit_epochs=[m["member_epochs"] for m in fits])

    # One late-run iteration: the timed iterations' mean, evaluation and checkpoint amortised.
    late = {p: seconds[p] / timed for p in ROWS}
    late["eval"] = seconds["eval"] / cfg.eval.every_iterations
    late["checkpoint"] = seconds["checkpoint"] / cfg.log.checkpoint_every
    late_floor = {
        "env": steps * floor.env_step,
        "render": steps * floor.render_step,
        "teacher": 0.0,
        "reward_train": float(np.mean(labels)) * floor.reward_label if labels else 0.0,
        "relabel": float(np.mean(sizes)) * floor.relabel_frame,
        "sac": schedule.updates_per_iteration * floor.sac_update,
        "eval": floor.eval / cfg.eval.every_iterations,
        "checkpoint": sizes[-1] * floor.checkpoint_frame / cfg.log.checkpoint_every,
        "other": 0.0,
    }
    return {
        "schedule": schedule,
        "measured": measured,
        "floor": floor,
        "floors": floors,
        "late": late,
        "late_floor": late_floor,
        "buffer_sizes": sizes,
        "labels": labels,
        "timed_iterations": timed,
        "checkpoint_bytes": ckpt_bytes,
    }


# ----------------------------------------------------------------------------- side by side


def train_threads() -> int:
    """The torch threads a ``rankrl train`` process runs with by default: torch's own count after ``import rankrl``.

    rankrl sets no thread count of its own; ``import rankrl`` only sets how OpenMP
    threads wait (``GOMP_SPINCOUNT``, unless the user set ``OMP_WAIT_POLICY``).
    """
    return torch.get_num_threads()


def _side_by_side_worker(seconds: float) -> None:
    """One process of the measurement: build SAC, say ready, wait for go, update for ``seconds``, report."""
    run = make_rankrl(torch.device("cpu"), _random_transitions(4096))
    run(3)
    print("ready", flush=True)
    sys.stdin.readline()
    start, done = time.perf_counter(), 0
    while (elapsed := time.perf_counter() - start) < seconds:
        run(2)
        done += 2
    wait = {v: os.environ[v] for v in ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY") if v in os.environ}
    print(json.dumps({"threads": train_threads(), "updates_per_s": done / elapsed, "wait": wait}), flush=True)


def run_side_by_side(processes: int, seconds: float, one_thread: bool) -> list[dict[str, Any]]:
    """``processes`` workers updating at once for ``seconds``; each one's report."""
    env = dict(os.environ)
    if one_thread:
        env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    command = [sys.executable, str(Path(__file__).resolve()), "--side-by-side-worker", str(seconds)]
    pipes = {"stdin": subprocess.PIPE, "stdout": subprocess.PIPE, "text": True, "env": env}
    workers = [subprocess.Popen(command, **pipes) for _ in range(processes)]
    try:
        for w in workers:  # all built and warmed up before any starts timing
            if w.stdout.readline().strip() != "ready":
                raise RuntimeError(f"a side-by-side worker failed to start (exit {w.wait()})")
        for w in workers:
            w.stdin.write("go\n")
            w.stdin.flush()
        reports = [json.loads(w.stdout.readline()) for w in workers]
    finally:
        for w in workers:
            w.wait()
    return reports


def side_by_side(quick: bool) -> dict[str, Any]:
    """Updates/s per process with 1, 2 and 3 processes at once, at the default threads and at one thread."""
    from rich.console import Console
    from rich.table import Table

    seconds = 6.0 if quick else 20.0
    rates: dict[str, dict[int, list[float]]] = {}
    seen: dict[str, Any] = {}
    for mode, one in (("default", False), ("1 thread", True)):
        rates[mode] = {}
        for n in (1, 2, 3):
            reports = run_side_by_side(n, seconds, one)
            rates[mode][n] = [r["updates_per_s"] for r in reports]
            seen[mode] = {"threads": reports[0]["threads"], "wait": reports[0]["wait"]}
    solo = rates["default"][1][0]
    wait = ", ".join(f"{k}={v}" for k, v in seen["default"]["wait"].items()) or "libgomp's default wait"
    table = Table(title=f"SAC updates/s per run, runs side by side (3x256, batch 512, CPU, {seconds:.0f} s each; "
                        f"{os.cpu_count()} cores)")
    for col in ("runs at once", "threads per run", "updates/s per run", "worst run / solo at default threads",
                "worst run / solo at its threads", "goal"):
        table.add_column(col, justify="left" if col in ("runs at once", "threads per run", "goal") else "right")
    ratios: dict[str, dict[int, float]] = {}
    for mode, by_n in rates.items():
        ratios[mode] = {}
        for n, r in by_n.items():
            ratios[mode][n] = min(r) / solo
            goal = f"each >= {SIDE_BY_SIDE_GOALS[n]:.0%} of solo" if n in SIDE_BY_SIDE_GOALS else "solo"
            threads = f"{seen[mode]['threads']}" + (f" ({wait})" if mode == "default" else "")
            table.add_row(str(n), threads, ", ".join(f"{x:.1f}" for x in r), f"{min(r) / solo:.0%}",
                          f"{min(r) / by_n[1][0]:.0%}", goal)
    console = Console(width=160)
    console.print(table)
    for n, share in SIDE_BY_SIDE_GOALS.items():
        got = ratios["default"][n]
        console.print(f"{n} runs side by side at default threads: worst run at {got:.0%} of solo "
                      f"(goal >= {share:.0%}: {'met' if got >= share else 'NOT met'}); at one thread each: "
                      f"{ratios['1 thread'][n]:.0%} of the default solo")
    return {"seconds": seconds, "default_threads": seen["default"]["threads"], "wait": seen["default"]["wait"],
            "updates_per_s": {m: {str(n): r for n, r in by_n.items()} for m, by_n in rates.items()},
            "worst_over_solo": {m: {str(n): v for n, v in by_n.items()} for m, by_n in ratios.items()}}


# ----------------------------------------------------------------------------- report


def _minutes(seconds: float) -> float:
    return seconds / 60.0


def projection_line(minutes: float, floor_minutes: float, threads: int, steps: int) -> str:
    """The benchmark's last line (issue 44's format)."""
    return f"projected {steps // 1000}k-step run: {minutes:.1f} min on {threads} cores (floor {floor_minutes:.1f} min)"


def _ratio(seconds: float, floor: float) -> str:
    return f"{seconds / floor:.2f}x" if floor > 0 else "-"


FLOOR_NOTES = {
    "env": "steps x (env.step + SAC.act), alone",
    "render": "steps x renderer alone (the rest: buffer.add's JPEG encode + decode)",
    "teacher": "simulated; a VLM's latency is not measured",
    "reward_train": "fit's CNN FLOPs at the CNN forward rate (float32)",
    "relabel": "frames x members x CNN FLOPs at the forward rate",
    "sac": "update_flops at torch.mm's rate",
    "eval": "episodes x steps x (env.step + act) + video renders",
    "checkpoint": "bytes at the rate of one 64 MiB write + fsync",
    "other": "outside every phase (sampling, held-out tau, logging)",
}


def run_phase_minutes(path: Path) -> dict[str, float]:
    """Minutes per phase of a finished run (its ``summary.json``'s ``wall_seconds``; a run directory or the file)."""
    path = Path(path)
    summary = json.loads((path / "summary.json" if path.is_dir() else path).read_text())
    return {p: summary["wall_seconds"].get(p, 0.0) / 60.0 for p in PHASES}


def report(name: str, cell: dict[str, Any], console: Any, run: dict[str, float] | None = None) -> dict[str, Any]:
    """Print a cell's late-run table and its projection table (beside a real run's minutes per phase, if given)."""
    from rich.table import Table

    late, late_floor, s = cell["late"], cell["late_floor"], cell["schedule"]
    label = (f"{max(cell['buffer_sizes']):,} buffer frames, {cell['labels'][-1]} labels" if cell["labels"]
             else f"{max(cell['buffer_sizes']):,} buffer transitions")
    table = Table(title=f"{name}: one late-run iteration ({label}; the mean of the run's last "
                        f"{cell['timed_iterations']}; evaluation / {s.eval_every}, checkpoint / {s.checkpoint_every})")
    for col in ("phase", "s / iteration", "floor s", "x floor", "floor"):
        table.add_column(col, justify="left" if col in ("phase", "floor") else "right")
    rows = [p for p in ROWS if late[p] > 0 or late_floor[p] > 0]
    for p in rows:
        table.add_row(p, f"{late[p]:.2f}", f"{late_floor[p]:.2f}" if late_floor[p] else "-", _ratio(late[p], late_floor[p]),
                      FLOOR_NOTES[p])
    total, total_floor = sum(late.values()), sum(late_floor.values())
    table.add_row("total", f"{total:.2f}", f"{total_floor:.2f}", _ratio(total, total_floor), "")
    console.print(table)

    projected = project(s, cell["measured"])
    floor = project(s, cell["floor"])
    proj = Table(title=f"{name}: projected {s.iterations * s.steps_per_iteration:,}-step run "
                       f"({s.warmup_iterations} warm-up iterations of {s.iterations})")
    columns = ("phase", "minutes", "floor minutes", "x floor") + (("the real run's minutes",) if run else ())
    for col in columns:
        proj.add_column(col, justify="left" if col == "phase" else "right")
    for p in ROWS:
        if projected[p] > 0 or floor[p] > 0:
            floor_min = f"{_minutes(floor[p]):.1f}" if floor[p] else "-"
            real = (f"{run[p]:.1f}" if p in run else "-",) if run else ()
            proj.add_row(p, f"{_minutes(projected[p]):.1f}", floor_min, _ratio(projected[p], floor[p]), *real)
    real_total = (f"{sum(run.values()):.1f} (phases)",) if run else ()
    proj.add_row("total", f"{_minutes(sum(projected.values())):.1f}", f"{_minutes(sum(floor.values())):.1f}",
                 _ratio(sum(projected.values()), sum(floor.values())), *real_total)
    console.print(proj)
    return {
        "late_s": late,
        "late_floor_s": late_floor,
        "projected_min": _minutes(sum(projected.values())),
        "projected_floor_min": _minutes(sum(floor.values())),
        "projected_phase_min": {p: _minutes(v) for p, v in projected.items()},
        "projected_floor_phase_min": {p: _minutes(v) for p, v in floor.items()},
        "unit_costs": asdict(cell["measured"]),
        "unit_floors": asdict(cell["floor"]),
        "floors": cell["floors"],
        "buffer_sizes": cell["buffer_sizes"],
        "labels": cell["labels"],
        "checkpoint_bytes": cell["checkpoint_bytes"],
    }


# ----------------------------------------------------------------------------- main


def main(quick: bool = False, *, threads: int | None = None, precision: str | None = None,
         reward_precision: str | None = None, reward_size: int | None = None, device: str = "auto",
         side_by_side_runs: bool | None = None, paper: bool = True, compare: Path | None = None) -> dict[str, Any]:
    """Measure the paper run's cells and print their projections (the PL line last).

    ``side_by_side_runs``: also measure runs side by side (default: without ``quick``);
    ``paper=False`` measures only that.  ``compare``: a finished PL run (its directory or
    ``summary.json``), whose minutes per phase are printed beside the projection.
    """
    from rich.console import Console

    console = Console(width=160)
    began = time.perf_counter()
    results: dict[str, Any] = {}
    if side_by_side_runs if side_by_side_runs is not None else not quick:
        results["side_by_side"] = side_by_side(quick)  # first: nothing else of ours is busy
    if not paper:
        return results
    real = run_phase_minutes(compare) if compare is not None else None  # before the long part: a bad path fails now
    if threads is not None:
        torch.set_num_threads(threads)
    overrides: dict[str, Any] = {"sac.device": device, "reward.device": device}
    if precision is not None:
        overrides["sac.matmul_precision"] = precision
    if reward_precision is not None:
        overrides["reward.inference_precision"] = reward_precision
    if reward_size is not None:
        overrides.update({"env.image_size": reward_size, "reward.image_size": reward_size})
    timed = 2 if quick else 5
    plans = episode_plans(4 if quick else 12)

    with tempfile.TemporaryDirectory(prefix="paper-run-") as tmp:
        pl_cfg = cell_config("pl", overrides)
        trainer = Trainer(pl_cfg, Path(tmp) / "pl")
        start = time.perf_counter()
        tr = record_transitions(trainer, plans)
        took = {"record_s": time.perf_counter() - start, **to_late_run(trainer, tr, timed)}
        dev = trainer.device
        console.print(
            f"PL state: {len(tr):,} distinct transitions, {trainer.buffer.size:,} in the buffer "
            f"({trainer.frames.reward_storage} reward frames), {len(trainer.dataset)} labels of "
            f"{pl_cfg.loop.m * (trainer.iteration - pl_cfg.loop.warmup_iterations)} queries; built in "
            + ", ".join(f"{k[:-2].replace('_', ' ')} {v:.0f} s" for k, v in took.items())
        )
        results["state_s"] = took
        try:
            pl = measure_cell(trainer, tr, timed, quick)
        finally:
            trainer.close()
        del trainer
        oracle_timed = 1 if quick else 3
        oracle_trainer = Trainer(cell_config("oracle", overrides), Path(tmp) / "oracle")
        to_late_run(oracle_trainer, tr, oracle_timed)
        try:
            oracle = measure_cell(oracle_trainer, tr, oracle_timed, quick)
        finally:
            oracle_trainer.close()

    name = torch.cuda.get_device_name(dev) if dev.type == "cuda" else "CPU"
    console.print(
        f"device {dev.type} ({name}), {torch.get_num_threads()} torch threads, SAC matmul precision "
        f"{pl_cfg.sac.matmul_precision}, reward inference {pl_cfg.reward.inference_precision}, "
        f"{pl_cfg.reward.image_size}x{pl_cfg.reward.image_size} reward frames"
    )
    results["oracle"] = report("Oracle", oracle, console)
    results["pl"] = report(f"PL, K = {pl_cfg.loop.k}, M = {pl_cfg.loop.m}", pl, console, real)
    if real is not None:
        results["pl"]["compared_run_phase_min"] = real
    results.update(
        device=dev.type, device_name=name, threads=torch.get_num_threads(), reward_size=pl_cfg.reward.image_size,
        sac_matmul_precision=pl_cfg.sac.matmul_precision, reward_inference_precision=pl_cfg.reward.inference_precision,
    )
    results["benchmark_s"] = time.perf_counter() - began
    console.print("goals: every phase within 1.5x its floor; on 2 free cores the PL run in <= 45 min, the Oracle in <= 30 min")
    console.print(f"(this benchmark took {results['benchmark_s']:.0f} s)")
    steps, threads = pl_cfg.loop.total_steps, results["threads"]
    oracle_report, pl_report = results["oracle"], results["pl"]
    print("Oracle: " + projection_line(oracle_report["projected_min"], oracle_report["projected_floor_min"], threads, steps))
    print(f"PL, K = {pl_cfg.loop.k}, M = {pl_cfg.loop.m}:")
    print(projection_line(pl_report["projected_min"], pl_report["projected_floor_min"], threads, steps))
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer iterations and repeats (under 5 minutes on 2 cores)")
    parser.add_argument("--threads", type=int, help="torch threads (default: torch's)")
    parser.add_argument("--precision", choices=["highest", "high", "medium"], help="sac.matmul_precision")
    parser.add_argument("--reward-precision", choices=["float32", "bfloat16"], help="reward.inference_precision")
    parser.add_argument("--reward-size", type=int,
                        help="env.image_size = reward.image_size (the cell's: 64; the paper's: 300)")
    parser.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"],
                        help="SAC's and the reward model's device")
    parser.add_argument("--side-by-side", action="store_true", help="only the runs-side-by-side measurement")
    parser.add_argument("--compare", type=Path, metavar="RUN",
                        help="a finished PL run (directory or summary.json) to print beside the projection")
    parser.add_argument("--side-by-side-worker", type=float, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.side_by_side_worker is not None:
        _side_by_side_worker(args.side_by_side_worker)
        sys.exit(0)
    if args.device == "cuda" and not torch.cuda.is_available():
        sys.exit(f"benchmarks/paper_run.py: --device cuda, but torch {torch.__version__} sees no CUDA GPU")
    main(
        args.quick, threads=args.threads, precision=args.precision, reward_precision=args.reward_precision,
        reward_size=args.reward_size, device=args.device, side_by_side_runs=args.side_by_side or None,
        paper=not args.side_by_side, compare=args.compare,
    )
