"""`rankrl bench`: the results file and its errors (the benchmarks themselves are timed, so not tested here)."""

from __future__ import annotations

import pytest

from rankrl.cli.bench import BENCHMARKS, find_benchmarks_dir, run_all, to_markdown
from rankrl.provenance import machine_info
from rankrl.config import ConfigError


def test_every_listed_benchmark_exists_with_a_main():
    bench_dir = find_benchmarks_dir()
    for name in BENCHMARKS:
        source = (bench_dir / f"{name}.py").read_text()
        assert "def main(quick: bool = False" in source, name


def test_results_markdown_holds_machine_and_numbers():
    md = to_markdown(machine_info(), {"sac": {"ratio_vs_sb3": 1.5, "rankrl_ms": 12.25}}, quick=True, seconds=3.0)
    assert "rankrl bench --quick" in md and "| cpus |" in md
    assert "## sac" in md and "| ratio_vs_sb3 | 1.5 |" in md and "| rankrl_ms | 12.25 |" in md


def test_unknown_benchmark_is_rejected(tmp_path):
    with pytest.raises(ConfigError, match="--only"):
        run_all(quick=True, only=["gpu-magic"], out=tmp_path / "r.md")
