"""`rankrl bench`: the results file and its errors (the benchmarks themselves are timed, so not tested here)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rankrl.cli.bench import BENCHMARKS, find_benchmarks_dir, run_all, to_markdown
from rankrl.provenance import machine_info
from rankrl.errors import ConfigError


BENCHMARKS_DIR = Path(__file__).resolve().parents[1] / "benchmarks"


def test_every_listed_benchmark_exists_with_a_main():
    bench_dir = find_benchmarks_dir(BENCHMARKS_DIR)
    for name in BENCHMARKS:
        source = (bench_dir / f"{name}.py").read_text()
        assert "def main(quick: bool = False" in source, name


def test_results_markdown_holds_machine_and_numbers():
    md = to_markdown(machine_info(), {"sac": {"ratio_vs_sb3": 1.5, "rankrl_ms": 12.25}}, quick=True, seconds=3.0)
    assert "rankrl bench --quick" in md and "| cpus |" in md
    assert "## sac" in md and "| ratio_vs_sb3 | 1.5 |" in md and "| rankrl_ms | 12.25 |" in md


def test_unknown_benchmark_is_rejected(tmp_path):
    with pytest.raises(ConfigError, match="--only"):
        run_all(quick=True, only=["gpu-magic"], out=tmp_path / "r.md", bench_dir=BENCHMARKS_DIR)


def test_the_benchmarks_are_looked_for_where_the_user_points(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no benchmarks/ here, and none is looked for beside the installed package
    with pytest.raises(FileNotFoundError, match="--dir"):
        find_benchmarks_dir()
    assert find_benchmarks_dir(BENCHMARKS_DIR) == BENCHMARKS_DIR
