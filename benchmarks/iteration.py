"""Where one iteration's time goes: the paper's configuration (and the quickstart's), phase by phase.

Runs a real ``Trainer`` for one warm-up iteration and one feedback iteration
(simulated teacher, so teacher latency is excluded, as the goal asks), then
prints the feedback iteration's wall time per phase.  The relabel phase scales
with the buffer: it is measured on the small buffer of this run and also
extrapolated, at the measured frames/s, to the paper's mid-run buffer (50,000
frames) and full buffer (100,000 frames).

Goal (issue 7): SAC updates take >= 70% of the iteration's time, excluding
teacher latency.

    python benchmarks/iteration.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

from rich.console import Console
from rich.table import Table

from rankrl.config import apply_overrides, get_preset
from rankrl.loop import PHASES, Trainer

console = Console()


def time_iteration(preset: str, overrides: dict[str, Any]) -> dict[str, Any]:
    """Timings of the first feedback iteration of ``preset`` with ``overrides``."""
    cfg = apply_overrides(get_preset(preset), {"loop.warmup_iterations": 1, "log.progress_bar": False,
                                               "log.tensorboard": False, **overrides})
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(cfg, Path(tmp))
        try:
            trainer.step_iteration()  # warm-up: fills the buffer with one trajectory
            start = time.perf_counter()
            line = trainer.step_iteration()
            wall = time.perf_counter() - start
            frames = trainer.buffer.size
        finally:
            trainer.close()
    timings = {p: line["timings"][p] for p in PHASES}
    return {"timings": timings, "wall": wall, "buffer_frames": frames}


def report(name: str, result: dict[str, Any], relabel_sizes: tuple[int, ...]) -> dict[str, Any]:
    t = result["timings"]
    busy = {p: v for p, v in t.items() if p not in ("teacher", "eval", "checkpoint")}
    total = sum(busy.values())
    rate = result["buffer_frames"] / t["relabel"] if t["relabel"] > 0 else float("inf")
    table = Table(title=f"{name}: one feedback iteration (teacher latency excluded)")
    table.add_column("phase")
    table.add_column("seconds", justify="right")
    table.add_column("share", justify="right")
    for phase, seconds in busy.items():
        table.add_row(phase, f"{seconds:.2f}", f"{seconds / total:.0%}")
    table.add_row("total", f"{total:.2f}", "100%")
    console.print(table)
    out = {f"{name}_{p}_s": round(v, 3) for p, v in busy.items()}
    out[f"{name}_sac_share"] = round(t["sac"] / total, 3)
    out[f"{name}_relabel_frames_per_s"] = round(rate, 1)
    console.print(f"relabel: {result['buffer_frames']} frames at {rate:,.0f} frames/s")
    for size in relabel_sizes:
        relabel = size / rate
        share = t["sac"] / (total - t["relabel"] + relabel)
        out[f"{name}_sac_share_at_{size}_frames"] = round(share, 3)
        console.print(f"  with a {size:,}-frame buffer: relabel ~{relabel:,.0f} s, SAC share {share:.0%}")
    return out


def main(quick: bool = False) -> dict[str, Any]:
    results: dict[str, Any] = {}
    paper = time_iteration("paper", {"loop.total_steps": 1000})
    results.update(report("paper", paper, (50_000, 100_000)))
    if not quick:
        qs = time_iteration("quickstart", {"loop.total_steps": 1000})
        results.update(report("quickstart", qs, (30_000,)))
    console.print(
        f"paper SAC share of the iteration: {results['paper_sac_share']:.0%} on this buffer "
        f"(goal >= 70%; the relabel term grows with the buffer, see above)"
    )
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true")
    main(parser.parse_args().quick)
    sys.exit(0)
