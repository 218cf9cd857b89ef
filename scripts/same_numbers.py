"""Check that a change leaves training's numbers as they were: run tiny configurations, compare the runs.

    python3 scripts/same_numbers.py run OUT          # with the code to check on PYTHONPATH
    python3 scripts/same_numbers.py compare OLD NEW  # exit 1 when any number differs

The configurations cover every method, both reward inputs, three samplings, CartPole and
``loop.async_feedback`` (a few minutes on 2 CPU cores).  ``metrics.jsonl`` (timings left out) and ``eval.csv``
must match exactly.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

TINY = {
    "env.task": "reach", "env.image_size": 48, "env.max_episode_steps": 100,
    "reward.image_size": 48, "reward.epochs": 2, "reward.ensemble_size": 2, "reward.inference_batch_size": 256,
    "sac.hidden": [32, 32], "sac.batch_size": 32,
    "loop.total_steps": 800, "loop.steps_per_iteration": 100, "loop.warmup_iterations": 2,
    "loop.buffer_capacity": 1000, "loop.k": 3, "loop.m": 2,
    "eval.every_iterations": 2, "eval.episodes": 2,
    "log.checkpoint_every": 3, "log.video_every": 0, "log.progress_bar": False, "log.tensorboard": False,
    "sac.device": "cpu", "reward.device": "cpu",
}
RUNS = {
    "pl": {"loop.method": "pl"},
    "bt-kwise-disagreement": {"loop.method": "bt-kwise", "loop.sampling": "disagreement", "loop.candidate_pool": 64},
    "rl-vlm-f-state": {"loop.method": "rl-vlm-f", "reward.input": "state"},
    "pl-state-diverse-cartpole": {"loop.method": "pl", "env.task": "cartpole", "loop.sampling": "state-diverse",
                                  "loop.candidate_pool": 64, "teacher.ties": "random"},
    "oracle": {"loop.method": "oracle", "loop.seed": 3},
    # The teacher answers in the background (with a latency, so that SAC trains meanwhile); the
    # labels still reach the same fits, so the numbers must not depend on the teacher's speed.
    "pl-async": {"loop.method": "pl", "loop.async_feedback": True, "teacher.latency_s": 0.2},
}
TIMING = ("seconds", "latency", "timings")


def run(out: Path) -> None:
    from rankrl.config import apply_overrides, quickstart_preset
    from rankrl.loop import train

    for name, extra in RUNS.items():
        train(apply_overrides(quickstart_preset(), {**TINY, **extra}), out / name)
        print("ran", name, flush=True)


def _numbers(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _numbers(v) for k, v in x.items() if not any(t in k for t in TIMING)}
    if isinstance(x, list):
        return [_numbers(v) for v in x]
    return x


def compare(old: Path, new: Path) -> int:
    differ = 0
    for name in RUNS:
        read = lambda root: (
            [_numbers(json.loads(line)) for line in (root / name / "metrics.jsonl").read_text().splitlines()],
            list(csv.DictReader((root / name / "eval.csv").open())),
        )
        same = read(old) == read(new)
        differ += not same
        print(f"{name}: {'identical' if same else 'DIFFERENT'}")
    return 1 if differ else 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("run").add_argument("out", type=Path)
    c = sub.add_parser("compare")
    c.add_argument("old", type=Path)
    c.add_argument("new", type=Path)
    args = p.parse_args(argv)
    if args.command == "run":
        run(args.out)
        return 0
    return compare(args.old, args.new)


if __name__ == "__main__":
    sys.exit(main())
