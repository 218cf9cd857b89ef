"""Relabeling a 100,000-frame replay buffer with the 3-member reward ensemble.

After every reward update the loop rewrites the learned reward of every
transition in the buffer.  This times that pass end to end, reading frames
from a real :class:`~rankrl.buffer.frames.FrameStore` exactly as the loop
does, at the paper's size (300x300 frames stored as JPEG, decoded on demand)
and the quickstart's (96x96 teacher frames, 64x64 reward frames kept raw):

* **batched**: ``RewardModel.predict_batched`` over all slots (inference
  batch 512 / 1024); the next chunk is read and decoded on a worker thread
  while the ensemble scores the current one;
* **naive**: one slot at a time: read and decode one frame, ``predict`` it,
  write one float (the per-frame loop of pairwise-era codebases);
* **bfloat16 trunk**: the batched pass with ``reward.inference_precision =
  bfloat16`` (convolutions under autocast, head in float32), with how far
  its rewards move from the float32 ones.

The store holds a few hundred distinct rendered drawer-open frames; slot
``s`` of the 100,000 reads stored frame ``s mod n`` (decoding cost depends on
the JPEG, not on which slot it sits in).  Where fewer frames are timed than
100,000 (the naive loop always; everything in quick mode, and the 300x300
batched pass on CPU), the time is extrapolated linearly and the table says so.
On CUDA the goal is 100,000 frames at 300x300 in at most 10 s.

    python benchmarks/relabel.py [--quick] [--device auto|cpu|cuda]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from typing import Any

import numpy as np
import torch

from rankrl.config import EnvConfig, RewardConfig
from rankrl.reward import RewardModel

BUFFER = 100_000
CUDA_GOAL_S = 10.0
# name: teacher frame size, reward input size, inference batch
SIZES = {"paper": (300, 300, 512), "quickstart": (96, 64, 1024)}


def rendered_frames(n: int, size: int, seed: int = 0) -> np.ndarray:
    """``n`` drawer-open frames at ``size`` (task camera, transparent robot), scripted then random actions."""
    from rankrl.envs.episodes import collect_frames

    episodes = 2 * (n * 3 // 500 + 1)  # scripted episodes, then as many random ones
    pool = collect_frames("drawer-open", seed, EnvConfig(task="drawer-open", image_size=size), episodes, 3, 500)
    return pool.frames[:n]


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize()


def bench_size(name: str, quick: bool, device: str) -> dict[str, Any]:
    from rankrl.buffer.frames import FrameStore

    frame_size, reward_size, batch = SIZES[name]
    distinct = 64 if quick else 256
    model = RewardModel(RewardConfig(image_size=reward_size, inference_batch_size=batch, device=device), seed=0)
    dev = model.device
    # As in the loop: on a GPU with room, the reward frames live on the GPU ("device" storage).
    store = FrameStore(BUFFER, frame_size, reward_size, 95, reward_device=dev)
    store.put(np.arange(distinct), rendered_frames(distinct, frame_size))
    fetch = lambda slots: store.reward_frames(slots % distinct)

    model.calibrate(fetch(np.arange(distinct)))
    on_cpu = dev.type == "cpu"
    if quick:
        n_batched = 512 if reward_size == 300 else 8_192
    else:
        n_batched = 8_192 if (on_cpu and reward_size == 300) else BUFFER
    n_naive = (8 if reward_size == 300 else 128) if quick else (64 if reward_size == 300 else 1_024)
    slots = np.arange(BUFFER)

    model.predict_batched(fetch, slots[:64], 32)  # warm-up: kernels, decoder threads
    _sync(dev)
    start = time.perf_counter()
    rewards = model.predict_batched(fetch, slots[:n_batched], batch)
    _sync(dev)
    batched_s = (time.perf_counter() - start) * BUFFER / n_batched

    frames_now = fetch(slots[:batch])
    model_only = model.predict(frames_now)
    start = time.perf_counter()
    model.predict(frames_now)
    _sync(dev)
    model_fps = batch / (time.perf_counter() - start)
    start = time.perf_counter()
    fetch(slots[:batch])
    _sync(dev)
    fetch_fps = batch / (time.perf_counter() - start)

    naive = np.empty(n_naive, np.float32)
    start = time.perf_counter()
    for i in range(n_naive):
        naive[i] = model.predict(store.reward_frames(np.array([i % distinct])))[0]
    naive_s = (time.perf_counter() - start) * BUFFER / n_naive
    np.testing.assert_allclose(naive, rewards[:n_naive], atol=1e-4)  # same rewards, only slower
    assert np.allclose(model_only, rewards[:batch], atol=1e-5)

    # Mixed precision: the same members with their trunk in bfloat16, on the same frames.
    low = RewardModel(replace(model.config, inference_precision="bfloat16"), seed=0)
    low.load_state_dict(model.state_dict())
    low.predict_batched(fetch, slots[:64], 32)
    _sync(dev)
    start = time.perf_counter()
    low_rewards = low.predict_batched(fetch, slots[:n_batched], batch)
    _sync(dev)
    bf16_s = (time.perf_counter() - start) * BUFFER / n_batched
    start = time.perf_counter()
    low.predict(frames_now)
    _sync(dev)
    bf16_model_fps = batch / (time.perf_counter() - start)
    # The ensemble is untrained: its scores barely differ between frames, which makes these
    # ratios a pessimistic bound for a trained ensemble (tests/reward measures that case).
    bf16_error = float(np.abs(low_rewards - rewards).max() / max(float(rewards.std()), 1e-6))
    bf16_corr = float(np.corrcoef(low_rewards, rewards)[0, 1])

    return {
        "device": dev.type,
        "frame_size": frame_size,
        "reward_size": reward_size,
        "reward_storage": store.reward_storage,
        "batched_s_100k": batched_s,
        "batched_fps": BUFFER / batched_s,
        "batched_frames_timed": n_batched,
        "naive_s_100k": naive_s,
        "naive_fps": BUFFER / naive_s,
        "naive_frames_timed": n_naive,
        "model_only_fps": model_fps,
        "fetch_only_fps": fetch_fps,
        "speedup": naive_s / batched_s,
        "bf16_s_100k": bf16_s,
        "bf16_fps": BUFFER / bf16_s,
        "bf16_frames_timed": n_batched,
        "bf16_model_only_fps": bf16_model_fps,
        "bf16_max_error_over_std": bf16_error,
        "bf16_correlation": bf16_corr,
    }


def main(quick: bool = False, device: str = "auto") -> dict[str, Any]:
    from rich.console import Console
    from rich.table import Table

    results = {name: bench_size(name, quick, device) for name in SIZES}
    dev = results["paper"]["device"]
    table = Table(title=f"Relabel {BUFFER:,} frames, 3-member ensemble ({dev}, {torch.get_num_threads()} threads)")
    table.add_column("measure")
    for name, r in results.items():
        table.add_column(f"{name}: {r['frame_size']} JPEG -> {r['reward_size']} ({r['reward_storage']} storage)", justify="right")

    def timed(r: dict, key: str) -> str:
        n = r[f"{key}_frames_timed"]
        note = "" if n == BUFFER else f" (from {n:,})"
        return f"{r[f'{key}_s_100k']:,.1f} s{note}"

    rows = [
        ("batched relabel of 100k", lambda r: timed(r, "batched")),
        ("  frames/s", lambda r: f"{r['batched_fps']:,.0f}"),
        ("naive per-frame relabel of 100k", lambda r: timed(r, "naive")),
        ("  frames/s", lambda r: f"{r['naive_fps']:,.0f}"),
        ("ensemble alone, decoded batch (frames/s)", lambda r: f"{r['model_only_fps']:,.0f}"),
        ("frame store reads alone (frames/s)", lambda r: f"{r['fetch_only_fps']:,.0f}"),
        ("speed-up batched / naive", lambda r: f"{r['speedup']:,.0f}x"),
        ("batched, bfloat16 trunk, relabel of 100k", lambda r: timed(r, "bf16")),
        ("  frames/s", lambda r: f"{r['bf16_fps']:,.0f}"),
        ("  ensemble alone (frames/s)", lambda r: f"{r['bf16_model_only_fps']:,.0f}"),
        ("  max |reward change| / reward std (untrained)", lambda r: f"{r['bf16_max_error_over_std']:.1e}"),
        ("  correlation with float32 rewards", lambda r: f"{r['bf16_correlation']:.4f}"),
    ]
    for label, fmt in rows:
        table.add_row(label, *(fmt(r) for r in results.values()))
    console = Console()
    console.print(table)
    console.print("(from N): timed on N frames and extrapolated linearly to 100,000")
    paper = results["paper"]
    console.print(
        f"{dev.upper()}: 100k frames at 300x300 in {paper['batched_s_100k']:,.1f} s "
        f"({paper['batched_fps']:,.0f} frames/s; {paper['bf16_s_100k']:,.1f} s with the bfloat16 trunk); "
        f"batched / naive = {paper['speedup']:,.0f}x"
        + (f"; goal on CUDA <= {CUDA_GOAL_S:.0f} s: "
           f"{'met' if min(paper['batched_s_100k'], paper['bf16_s_100k']) <= CUDA_GOAL_S else 'NOT met'}"
           if dev == "cuda" else "")
    )
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer frames, extrapolated to 100,000")
    parser.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    args = parser.parse_args()
    main(quick=args.quick, device=args.device)
