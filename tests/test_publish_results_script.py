"""scripts/publish_results.py: what a published run keeps, and that the tools read it back."""

from __future__ import annotations

import gzip
import json

from script_loader import load_script
from rankrl.runlog import read_metrics


def _run(path, status: str) -> None:
    path.mkdir(parents=True)
    (path / "config.json").write_text("{}\n")
    (path / "eval.csv").write_text("env_step,success_rate\n500,0.5\n")
    (path / "summary.json").write_text(json.dumps({"status": status}))
    lines = [{"iteration": i, "reward": {"reward_kendall_tau": 0.1 * i}} for i in range(3)]
    (path / "metrics.jsonl").write_text("".join(json.dumps(line) + "\n" for line in lines))
    (path / "checkpoints").mkdir()
    (path / "checkpoints" / "state.pt").write_bytes(b"weights")


def test_finished_runs_keep_their_small_files_and_a_compressed_log(tmp_path):
    publish = load_script("publish_results").publish
    _run(tmp_path / "runs" / "a" / "seed0", "finished")
    _run(tmp_path / "runs" / "a" / "seed1", "running")
    copied = publish(tmp_path / "runs", tmp_path / "results")
    target = tmp_path / "results" / "a" / "seed0"
    assert copied == [target]
    assert sorted(p.name for p in target.iterdir()) == ["config.json", "eval.csv", "metrics.jsonl.gz", "summary.json"]
    original = (tmp_path / "runs" / "a" / "seed0" / "metrics.jsonl").read_bytes()
    assert gzip.decompress((target / "metrics.jsonl.gz").read_bytes()) == original
    assert read_metrics(target) == read_metrics(tmp_path / "runs" / "a" / "seed0")
    assert read_metrics(target)[2]["reward"]["reward_kendall_tau"] == 0.2
    # publishing again writes the same bytes (no timestamp in the gzip header)
    first = (target / "metrics.jsonl.gz").read_bytes()
    publish(tmp_path / "runs", tmp_path / "results")
    assert (target / "metrics.jsonl.gz").read_bytes() == first
