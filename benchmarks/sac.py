"""SAC update throughput: rankrl's SAC against Stable-Baselines3's, beside the FLOP floor of one update.

Both learners use the paper's networks (actor and twin critics of 3x256),
batch 512, Meta-World's dimensions (39-dim state, 4-dim action), the same
device and the same torch thread count, and both sample their batch from a
filled replay buffer inside the timed region.  SB3 is timed through
``model.train(gradient_steps=N, batch_size=512)``, the call its own
``learn`` loop makes, so only the update is measured.

The floor is the update's matrix-multiply FLOPs at the rate ``torch.mm`` of
large float32 matrices reaches on this machine in this run.  Timing runs in
rounds; each round times every learner once, one after the other.  A
learner's updates/s is its best round; a ratio to SB3 is the median over
rounds of the two learners' rates in the same round, since learners in one
round saw the same load (the machine may be shared).  Fast paths (CUDA graphs, compile, fused
critics) are checked against the plain eager path from the same seed: the
table prints the largest parameter difference after a few updates.

Run: ``python benchmarks/sac.py [--quick]``.
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
import torch

from rankrl.buffer.replay import Batch, ReplayBuffer
from rankrl.config import SACConfig
from rankrl.rl.sac import SAC
from rankrl.rl.sac_machinery import matmul_precision

OBS_DIM, ACT_DIM, HIDDEN, BATCH = 39, 4, (256, 256, 256), 512


# ----------------------------------------------------------------------------- FLOPs and the floor


def update_flops(obs_dim: int, act_dim: int, hidden: tuple[int, ...], batch: int) -> dict[str, float]:
    """Matrix-multiply FLOPs of one SAC update (2 per multiply-add), rankrl's and SB3's.

    Per sample: the target pass runs the actor and both target critics forward;
    the critic pass runs both critics forward and backward (weight gradients,
    and input gradients for every layer but the first); the actor pass runs
    the actor and both critics forward, both critics backward for the action
    gradient only, and the actor backward.  SB3's actor loss also computes the
    critics' weight gradients (they are discarded), one extra critic backward.
    """
    actor = list(zip((obs_dim, *hidden), (*hidden, 2 * act_dim)))
    critic = list(zip((obs_dim + act_dim, *hidden), (*hidden, 1)))
    a_fwd = sum(i * o for i, o in actor)
    c_fwd = sum(i * o for i, o in critic)
    a_first, c_first = actor[0][0] * actor[0][1], critic[0][0] * critic[0][1]
    target = a_fwd + 2 * c_fwd
    critic_pass = 2 * c_fwd + 2 * c_fwd + 2 * (c_fwd - c_first)
    actor_pass = a_fwd + 2 * c_fwd + 2 * c_fwd + a_fwd + (a_fwd - a_first)
    ours = 2.0 * batch * (target + critic_pass + actor_pass)
    sb3 = ours + 2.0 * batch * 2 * c_fwd
    return {"rankrl": ours, "sb3": sb3}


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def matmul_rate(device: torch.device, quick: bool, precision: str = "highest") -> dict[str, float]:
    """FLOP/s of torch.mm on large float32 matrices, and on the update's own layer shape, at a matmul precision."""
    with matmul_precision(precision):
        return _matmul_rate(device, quick)


def _matmul_rate(device: torch.device, quick: bool) -> dict[str, float]:
    rates = {}
    n = 4096 if device.type == "cuda" else (1536 if quick else 2048)
    for name, (m, k, p) in {"large": (n, n, n), "layer": (BATCH, 256, 256)}.items():
        a = torch.randn(m, k, device=device)
        b = torch.randn(k, p, device=device)
        out = torch.empty(m, p, device=device)
        for _ in range(3):
            torch.mm(a, b, out=out)
        best = float("inf")
        reps = max(2, int(2e9 / (2 * m * k * p)))  # about 2 GFLOP per repeat
        for _ in range(3 if quick else 5):
            _sync(device)
            t0 = time.perf_counter()
            for _ in range(reps):
                torch.mm(a, b, out=out)
            _sync(device)
            best = min(best, (time.perf_counter() - t0) / reps)
        rates[name] = 2.0 * m * k * p / best
    return rates


# ----------------------------------------------------------------------------- learners


def _random_transitions(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "obs": rng.normal(size=(n, OBS_DIM)).astype(np.float32),
        "action": rng.uniform(-1, 1, size=(n, ACT_DIM)).astype(np.float32),
        "next_obs": rng.normal(size=(n, OBS_DIM)).astype(np.float32),
        "reward": rng.uniform(0, 1, size=n).astype(np.float32),
    }


def make_rankrl(device: torch.device, data: dict[str, np.ndarray], **kwargs: Any) -> Callable[[int], None]:
    """A function running N rankrl updates (sample + update) on a filled buffer."""
    compile_ = kwargs.pop("compile", False)
    precision = kwargs.pop("matmul_precision", "highest")
    config = SACConfig(hidden=HIDDEN, batch_size=BATCH, device=device.type, compile=compile_, matmul_precision=precision)
    sac = SAC(OBS_DIM, ACT_DIM, config, -np.ones(ACT_DIM), np.ones(ACT_DIM), seed=0, **kwargs)
    buffer = ReplayBuffer(len(data["obs"]), OBS_DIM, ACT_DIM, device=device)
    for i in range(len(data["obs"])):
        buffer.add(data["obs"][i], data["action"][i], data["next_obs"][i], False, 0.0, float(data["reward"][i]))
    buffer.relabel(lambda slots: data["reward"][slots])
    generator = torch.Generator(device=device).manual_seed(0)

    def run(n: int) -> None:
        for _ in range(n):
            sac.update(buffer.sample(BATCH, generator))
        _sync(device)

    return run


def make_sb3(device: torch.device, data: dict[str, np.ndarray], precision: str = "highest") -> Callable[[int], None]:
    """A function running N Stable-Baselines3 SAC updates (``model.train``) on a filled buffer.

    ``precision`` is torch's float32 matmul precision during the updates (SB3 has no setting of its own).
    """
    import gymnasium as gym
    from stable_baselines3 import SAC as SB3SAC
    from stable_baselines3.common.logger import Logger

    class Spaces(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (ACT_DIM,), np.float32)

        def reset(self, *, seed=None, options=None):  # never stepped: train() only reads the buffer
            return np.zeros(OBS_DIM, np.float32), {}

        def step(self, action):
            return np.zeros(OBS_DIM, np.float32), 0.0, False, False, {}

    n = len(data["obs"])
    model = SB3SAC(
        "MlpPolicy",
        Spaces(),
        learning_rate=3e-4,
        buffer_size=n,
        learning_starts=0,
        batch_size=BATCH,
        tau=0.005,
        gamma=0.99,
        ent_coef="auto_0.1",
        target_update_interval=2,
        policy_kwargs={"net_arch": list(HIDDEN)},
        device=device,
        seed=0,
    )
    model.set_logger(Logger(folder=None, output_formats=[]))
    rb = model.replay_buffer
    rb.observations[:, 0] = data["obs"]
    rb.next_observations[:, 0] = data["next_obs"]
    rb.actions[:, 0] = data["action"]
    rb.rewards[:, 0] = data["reward"]
    rb.dones[:] = 0
    rb.pos, rb.full = 0, True

    def run(n_updates: int) -> None:
        with matmul_precision(precision):
            model.train(gradient_steps=n_updates, batch_size=BATCH)
        _sync(device)

    return run


def timed_rates(runs: dict[str, Callable[[int], None]], n: int, repeats: int) -> dict[str, list[float]]:
    """Updates per second of each learner in each of ``repeats`` rounds; a round times every learner once."""
    for run in runs.values():
        run(3)  # warm-up: allocator, autotuning, graph capture, compilation
    rates: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(repeats):
        for name, run in runs.items():
            t0 = time.perf_counter()
            run(n)
            rates[name].append(n / (time.perf_counter() - t0))
    return rates


def paired_ratio(ours: list[float], baseline: list[float]) -> float:
    """Median over rounds of ours / baseline.

    Learners timed in the same round saw the same load on a shared machine, so
    the per-round ratio is steadier than a ratio of separate bests.
    """
    return float(np.median(np.asarray(ours) / np.asarray(baseline)))


PLAIN = {"fused_critics": False, "cuda_graphs": False, "compile": False}
"""The plain path: critics one after the other, eager, no graphs."""


def is_plain(variant: dict[str, Any], device: torch.device) -> bool:
    """Whether a variant runs exactly the plain path (then there is nothing to compare)."""
    settings = {"fused_critics": True, "cuda_graphs": device.type == "cuda", "compile": False, **variant}
    settings["cuda_graphs"] = bool(settings["cuda_graphs"]) and device.type == "cuda"
    return settings == PLAIN


def path_difference(device: torch.device, fast: dict[str, Any], n: int = 10) -> float:
    """Largest |parameter difference| between a fast path and the plain path after n updates from one seed."""
    config = SACConfig(hidden=HIDDEN, batch_size=BATCH, device=device.type)
    kwargs = dict(fast)
    fast_config = replace(
        config, compile=kwargs.pop("compile", False), matmul_precision=kwargs.pop("matmul_precision", "highest")
    )
    plain = SAC(OBS_DIM, ACT_DIM, config, -np.ones(ACT_DIM), np.ones(ACT_DIM), seed=0, fused_critics=False, cuda_graphs=False)
    other = SAC(OBS_DIM, ACT_DIM, fast_config, -np.ones(ACT_DIM), np.ones(ACT_DIM), seed=0, **kwargs)
    data = _random_transitions(BATCH * n, seed=1)

    for i in range(n):
        rows = slice(i * BATCH, (i + 1) * BATCH)
        batch = Batch(
            *(torch.as_tensor(data[k][rows], device=device) for k in ("obs", "action", "reward", "next_obs")),
            not_done=torch.ones(BATCH, device=device),
        )
        plain.update(batch)
        other.update(batch)
    return max(
        float((a.detach() - b.detach()).abs().max())
        for a, b in zip(plain._learned_tensors(), other._learned_tensors())
    )


# ----------------------------------------------------------------------------- main


def reduced_precision(device: torch.device) -> str | None:
    """The faster float32 matmul precision this device offers (TF32 on CUDA, bfloat16 on CPUs with it), or None."""
    if device.type == "cuda":
        return "high" if torch.cuda.get_device_capability(device) >= (8, 0) else None
    return "medium" if torch.backends.mkldnn.is_available() and torch.ops.mkldnn._is_mkldnn_bf16_supported() else None


def main(quick: bool = False) -> dict[str, Any]:
    from rich.console import Console
    from rich.table import Table

    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    n, repeats = (20, 5) if quick else (100, 5)
    data = _random_transitions(4096 if quick else 20_000)

    variants: dict[str, dict[str, Any]] = {}
    if device.type == "cuda":
        variants["rankrl eager"] = {"cuda_graphs": False}
        variants["rankrl CUDA graphs"] = {"cuda_graphs": True}
        if not quick:
            variants["rankrl compile + CUDA graphs"] = {"cuda_graphs": True, "compile": True}
    else:
        variants["rankrl (fused critics)"] = {}
        variants["rankrl (unfused critics)"] = {"fused_critics": False}
        if not quick:
            variants["rankrl compile"] = {"compile": True}
    fastest_plain = "rankrl CUDA graphs" if device.type == "cuda" else "rankrl (fused critics)"
    precisions = ["highest"] + ([p] if (p := reduced_precision(device)) else [])

    # Every learner at every precision, SB3 included, timed interleaved in one pool.
    runs: dict[str, Callable[[int], None]] = {}
    learners: dict[str, tuple[str, str]] = {}  # run name -> (learner, precision)
    for precision in precisions:
        suffix = "" if precision == "highest" else f", {precision}"
        for name, kw in variants.items():
            if precision != "highest" and name != fastest_plain:
                continue
            runs[name + suffix] = make_rankrl(device, data, **kw, matmul_precision=precision)
            learners[name + suffix] = (name, precision)
        runs["Stable-Baselines3" + suffix] = make_sb3(device, data, precision)
        learners["Stable-Baselines3" + suffix] = ("Stable-Baselines3", precision)
    samples = timed_rates(runs, n, repeats)
    rates = {name: max(r) for name, r in samples.items()}
    mm = {precision: matmul_rate(device, quick, precision) for precision in precisions}
    flops = update_flops(OBS_DIM, ACT_DIM, HIDDEN, BATCH)
    floor_s = {precision: flops["rankrl"] / mm[precision]["large"] for precision in precisions}
    diffs = {name: path_difference(device, kw) for name, kw in variants.items() if not is_plain(kw, device)}
    for precision in precisions[1:]:
        diffs[f"{fastest_plain}, {precision}"] = path_difference(device, {**variants[fastest_plain], "matmul_precision": precision})

    device_name = torch.cuda.get_device_name(device) if device.type == "cuda" else (platform.processor() or platform.machine())
    table = Table(title=f"SAC update throughput, batch {BATCH}, 3x256, {device.type} ({device_name}), {torch.get_num_threads()} threads")
    for col in ("learner", "matmul precision", "updates/s (best)", "ms/update", "x SB3 (same precision)", "x floor time", "max |dθ| vs plain"):
        table.add_column(col, justify="left" if col in ("learner", "matmul precision") else "right")
    per_precision: dict[str, dict[str, Any]] = {}
    for precision in precisions:
        names = [name for name, (_, p) in learners.items() if p == precision]
        sb3_name = next(name for name in names if learners[name][0] == "Stable-Baselines3")
        sb3 = rates[sb3_name]
        ours = {name: rates[name] for name in names if learners[name][0] != "Stable-Baselines3"}
        best = max(ours, key=ours.get)
        per_precision[precision] = {
            "best": best,
            "speedup_vs_sb3": paired_ratio(samples[best], samples[sb3_name]),
            "speedup_of_bests": ours[best] / sb3,
            "time_over_floor": (1.0 / ours[best]) / floor_s[precision],
            "floor_updates_per_s": 1.0 / floor_s[precision],
        }
        for name in names:
            diff = diffs.get(name)
            table.add_row(
                learners[name][0],
                precision,
                f"{rates[name]:.1f}",
                f"{1e3 / rates[name]:.2f}",
                f"{paired_ratio(samples[name], samples[sb3_name]):.2f}",
                f"{(1.0 / rates[name]) / floor_s[precision]:.2f}",
                "-" if diff is None else f"{diff:.1e}",
            )
        table.add_row("FLOP floor", precision, f"{1.0 / floor_s[precision]:.1f}", f"{1e3 * floor_s[precision]:.2f}",
                      f"{(1.0 / floor_s[precision]) / sb3:.2f}", "1.00", "-")
    console = Console(width=150)
    console.print(table)
    for precision in precisions:
        console.print(
            f"torch.mm at {precision}: {mm[precision]['large'] / 1e9:.0f} GFLOP/s (large), "
            f"{mm[precision]['layer'] / 1e9:.0f} GFLOP/s ({BATCH}x256x256)"
        )
    console.print(f"FLOPs per update: rankrl {flops['rankrl'] / 1e9:.2f} G, SB3 {flops['sb3'] / 1e9:.2f} G")
    goal = "≥ 5x SB3" if device.type == "cuda" else "≥ 1.5x SB3 or ≤ 1.3x floor"
    for precision, result in per_precision.items():
        console.print(
            f"[bold]ratio at {precision}: {result['best']} / SB3 = {result['speedup_vs_sb3']:.2f}x "
            f"(median of {repeats} paired rounds; bests: {result['speedup_of_bests']:.2f}x); "
            f"time / floor = {result['time_over_floor']:.2f}x[/bold] (goal {goal})"
        )
    headline = per_precision[precisions[-1]]
    return {
        "device": device.type,
        "device_name": device_name,
        "threads": torch.get_num_threads(),
        "updates_per_s": rates,
        "best": headline["best"],
        "speedup_vs_sb3": headline["speedup_vs_sb3"],
        "time_over_floor": headline["time_over_floor"],
        "per_precision": per_precision,
        "flops_per_update": flops,
        "matmul_flops_per_s": mm,
        "max_param_diff_vs_plain": diffs,
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="a short run (well under a minute on 2 cores)")
    main(quick=parser.parse_args().quick)
