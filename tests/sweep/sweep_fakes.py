"""Fakes for the sweep mechanics: a stand-in for ``rankrl train`` that fails on cue.

A fake run reads ``behaviour`` from the sweep's run id (seed 1: always fails,
BT-Pairwise: the first attempt writes a checkpoint and crashes, the rest: succeed),
records every attempt (with its resume flag) in ``attempts.txt``, and on success
writes a finished ``summary.json``, as the real loop does.
"""

from __future__ import annotations

import csv
import json
import sys
import textwrap
from pathlib import Path
from typing import Any

from rankrl.sweep import parse_sweep

FAKE_TRAIN = textwrap.dedent('''
    """python fake_train.py RUN_DIR RESUME(0|1) [SLEEP_S]"""
    import json, sys, time
    from pathlib import Path

    run_dir, resume = Path(sys.argv[1]), sys.argv[2] == "1"
    sleep = float(sys.argv[3]) if len(sys.argv) > 3 else 0.0
    start = time.time()
    with open(run_dir / "attempts.txt", "a") as f:
        f.write(f"{int(resume)} {start}\\n")
    time.sleep(sleep)
    rid = str(run_dir)
    if rid.endswith("seed1"):
        print("boom: this run always fails", flush=True)
        sys.exit(3)
    if "bt-pairwise" in rid and not resume:
        from rankrl.checkpoint import save_checkpoint  # imports torch: only where needed

        save_checkpoint(run_dir, 1, {"iteration": 1})
        print("crash after the first checkpoint", flush=True)
        sys.exit(1)
    (run_dir / "summary.json").write_text(json.dumps({"status": "finished", "final_success_rate": 0.5,
                                                       "resumed": resume, "end": time.time()}))
''')


def tiny_sweep(seeds: tuple[int, ...] = (0,), methods: Any = None, **extra: Any):
    """PL (K=3) and BT-Pairwise on CartPole (two runs per seed), unless ``methods`` says otherwise."""
    data = {
        "name": "fake",
        "preset": "quickstart",
        "overrides": {"teacher.kind": "sim", "loop.total_steps": 1000},
        "grid": {"tasks": ["cartpole"], "m": 2, "seeds": list(seeds),
                 "methods": methods or [{"method": "pl", "k": 3}, "bt-pairwise"]},
        "max_retries": 1,
        **extra,
    }
    return parse_sweep(data)


def fake_command(script: Path, sleep: float = 0.0):
    def command(run_dir: Path, resume: bool) -> list[str]:
        return [sys.executable, str(script), str(run_dir), "1" if resume else "0", str(sleep)]

    return command


def attempts(run_dir: Path) -> list[bool]:
    """Resume flag of every attempt so far."""
    path = run_dir / "attempts.txt"
    if not path.exists():
        return []
    return [line.split()[0] == "1" for line in path.read_text().splitlines() if line.strip()]


def summary(run_dir: Path) -> dict:
    return json.loads((run_dir / "summary.json").read_text())


CI_TINY = Path(__file__).resolve().parents[2] / "sweeps" / "ci-tiny.yaml"
"""The tiny CI sweep: two very short real runs on CartPole."""


def finished_summary(run_dir: Path) -> dict:
    """The run's summary.json, which must say it finished."""
    data = json.loads((run_dir / "summary.json").read_text())
    assert data["status"] == "finished"
    return data


def statuses(out: Path) -> dict[str, str]:
    """run id -> status, from the sweep's sweep_status.csv."""
    with (out / "sweep_status.csv").open() as f:
        return {row["run_id"]: row["status"] for row in csv.DictReader(f)}
