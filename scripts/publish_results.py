"""Copy the small files of every finished run under a sweep directory into results/.

    python scripts/publish_results.py runs/reproduce results/reproduce

For each run directory (one holding config.json) whose summary.json says
"finished", copies config.json, eval.csv and summary.json to the same
relative path under the destination, and metrics.jsonl gzip-compressed as
metrics.jsonl.gz (every per-iteration number a doc quotes: the reward's tau,
entropy, alpha, Q, training successes; ``rankrl inspect`` reads it).
Checkpoints, frames, videos and TensorBoard events stay behind: results/ holds
only what a reader needs to check a number and rerun it
(``rankrl train --config .../config.json``).
"""

from __future__ import annotations

import gzip
import json
import shutil
import sys
from pathlib import Path

FILES = ("config.json", "eval.csv", "summary.json")


def publish(source: Path, destination: Path) -> list[Path]:
    """Copy the small files of finished runs; returns the run directories copied."""
    copied = []
    for config in sorted(source.rglob("config.json")):
        run = config.parent
        summary = run / "summary.json"
        if not summary.is_file() or json.loads(summary.read_text()).get("status") != "finished":
            continue
        target = destination / run.relative_to(source)
        target.mkdir(parents=True, exist_ok=True)
        for name in FILES:
            shutil.copy2(run / name, target / name)
        if (run / "metrics.jsonl").is_file():  # mtime=0: the same log always compresses to the same bytes
            packed = gzip.compress((run / "metrics.jsonl").read_bytes(), compresslevel=9, mtime=0)
            (target / "metrics.jsonl.gz").write_bytes(packed)
        copied.append(target)
    return copied


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python scripts/publish_results.py SWEEP_DIR RESULTS_DIR")
    src, dst = Path(sys.argv[1]), Path(sys.argv[2])
    if not src.is_dir():
        sys.exit(f"publish_results: {src} is not a directory")
    for path in publish(src, dst):
        print(path)
