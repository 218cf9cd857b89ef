"""Frame store: memory of the paper's 100,000-frame buffer at 300x300, and JPEG throughput.

Realistic frames: a few hundred 300x300 drawer-open frames rendered as the
teacher sees them (scripted and random actions), reused cyclically.  Frames
are put one at a time with FIFO slots, as the training loop does.

* memory: bytes the store accounts for (JPEG arena + slot index + raw reward
  frames if any) and the process's resident-set growth while filling it;
* throughput: encode (``put``), decode at the teacher's resolution
  (``frames``), reward-model reads at 300 (paper, decoded on demand) and at
  64 (quickstart, kept raw), all in batches of 256.

Quick mode fills 5,000 frames and extrapolates the memory to 100,000
linearly (the arena grows by whole chunks, linearly in the number of
frames); the table says so.

    python benchmarks/frame_store.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import numpy as np

CAPACITY = 100_000
SIZE = 300
BUDGET = 3 * 1024**3
BATCH = 256


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def realistic_frames(n: int, seed: int = 0) -> np.ndarray:
    """``n`` teacher frames of drawer-open (transparent robot, task camera), scripted then random actions."""
    from rankrl.config import EnvConfig
    from rankrl.envs.episodes import collect_frames

    episodes = 2 * (n * 2 // 500 + 1)  # scripted episodes, then as many random ones
    pool = collect_frames("drawer-open", seed, EnvConfig(task="drawer-open", image_size=SIZE), episodes, 2, 500)
    return pool.frames[:n]


def _rate(fn: Any, items: int, repeats: int) -> float:
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return items * repeats / (time.perf_counter() - start)


def main(quick: bool = False) -> dict[str, Any]:
    from rich.console import Console
    from rich.table import Table

    from rankrl.buffer.frames import FrameStore, decode_jpegs, encode_jpeg, encode_jpegs

    n_frames = 100 if quick else 400
    filled = 5_000 if quick else CAPACITY
    source = realistic_frames(n_frames)
    jpeg_sizes = np.array([len(encode_jpeg(f, 95)) for f in source])

    store = FrameStore(CAPACITY, SIZE, SIZE, 95)
    rss0 = _rss_bytes()
    start = time.perf_counter()
    for uid in range(filled):
        store.put(np.array([uid % CAPACITY]), source[uid % n_frames][None])
    put_rate = filled / (time.perf_counter() - start)
    rss_growth = _rss_bytes() - rss0
    mem = store.memory()
    scale = CAPACITY / filled
    total_100k = mem["index"] + (mem["total"] - mem["index"]) * scale
    rss_100k = rss_growth * scale

    slots = np.random.default_rng(0).choice(filled, BATCH, replace=False)
    repeats = 2 if quick else 6
    batch = source[np.arange(BATCH) % n_frames]
    encode_rate = _rate(lambda: encode_jpegs(batch, 95), BATCH, repeats)
    decode_rate = _rate(lambda: store.frames(slots), BATCH, repeats)
    reward300_rate = _rate(lambda: store.reward_frames(slots), BATCH, repeats)
    jpegs = store.jpegs(slots)
    decode64_rate = _rate(lambda: decode_jpegs(jpegs, size=64), BATCH, repeats)
    quick_store = FrameStore(30_000, 96, 64)
    small = np.ascontiguousarray(source[: min(BATCH, n_frames), ::3, ::3][:, :96, :96])  # 96x96 teacher frames
    quick_store.put(np.arange(len(small)), small)
    raw64_rate = _rate(lambda: quick_store.reward_frames(np.arange(len(small))), len(small), repeats * 10)

    gib = 1024**3
    table = Table(title=f"FrameStore, {CAPACITY:,} frames of {SIZE}x{SIZE}, JPEG quality 95")
    table.add_column("measure")
    table.add_column("value", justify="right")
    how = "measured" if filled == CAPACITY else f"extrapolated from {filled:,} frames"
    table.add_row("mean JPEG size (realistic frames)", f"{jpeg_sizes.mean() / 1024:.1f} KiB")
    table.add_row(f"store memory at {CAPACITY:,} frames ({how})", f"{total_100k / gib:.2f} GiB")
    table.add_row(f"process RSS growth at {CAPACITY:,} ({how})", f"{rss_100k / gib:.2f} GiB")
    table.add_row("raw uint8 frames would take", f"{CAPACITY * SIZE * SIZE * 3 / gib:.1f} GiB")
    table.add_row("budget", f"{BUDGET / gib:.0f} GiB")
    table.add_row("put (encode + store), one frame per call", f"{put_rate:,.0f} frames/s")
    table.add_row(f"encode_jpegs, batch {BATCH}", f"{encode_rate:,.0f} frames/s")
    table.add_row(f"frames() decode at {SIZE}, batch {BATCH}", f"{decode_rate:,.0f} frames/s")
    table.add_row(f"reward_frames() at {SIZE} (decoded on demand)", f"{reward300_rate:,.0f} frames/s")
    table.add_row(f"decode_jpegs to 64x64, batch {BATCH}", f"{decode64_rate:,.0f} frames/s")
    table.add_row("reward_frames() at 64 (kept raw, quickstart)", f"{raw64_rate:,.0f} frames/s")
    Console().print(table)
    Console().print(f"memory / budget: {total_100k / BUDGET:.2f} (must be <= 1)")
    return {
        "frames_filled": filled,
        "extrapolated": filled != CAPACITY,
        "mean_jpeg_kib": float(jpeg_sizes.mean() / 1024),
        "store_gib_100k": total_100k / gib,
        "rss_growth_gib_100k": rss_100k / gib,
        "budget_ratio": total_100k / BUDGET,
        "put_fps": put_rate,
        "encode_fps": encode_rate,
        "decode_fps": decode_rate,
        "reward300_fps": reward300_rate,
        "decode64_fps": decode64_rate,
        "raw64_fps": raw64_rate,
        "reward_storage_paper": store.reward_storage,
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fill 5,000 frames and extrapolate")
    main(quick=parser.parse_args().quick)
