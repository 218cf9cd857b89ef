"""VLM teacher throughput: M queries against a local server with fixed latency, concurrent vs sequential.

The server (tests/teachers/fake_server.py, a real HTTP server on 127.0.0.1)
takes ``latency`` seconds per request.  With 5 workers, 8 queries should take
about ceil(8 / 5) * latency = 2 s instead of 8 s.

    python benchmarks/teacher.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "teachers"))

from fake_server import FakeVLMServer, grey_query  # noqa: E402

from rankrl.config import TeacherConfig  # noqa: E402
from rankrl.teachers import VLMTeacher  # noqa: E402

KEY_ENV = "RANKRL_BENCH_KEY"


def _time_answers(base_url: str, workers: int, m: int, k: int) -> float:
    cfg = TeacherConfig(
        kind="openai",
        base_url=base_url,
        model="bench-model",
        api_key_env=KEY_ENV,
        workers=workers,
        requests_per_minute=80.0,
        timeout_s=30.0,
        cache=False,
    )
    teacher = VLMTeacher(cfg, "drawer-open", seed=0, prices={"bench-model": {"input": 0.0, "output": 0.0}})
    queries = [grey_query(f"q{i}", [(i + 3 * j) % 10 / 10 + 0.01 * j for j in range(k)]) for i in range(m)]
    start = time.perf_counter()
    results = teacher.answer(queries)
    elapsed = time.perf_counter() - start
    teacher.close()
    if not all(r.answered for r in results):
        raise RuntimeError(f"benchmark queries failed: {[r.reason for r in results]}")
    return elapsed


def main(quick: bool = False) -> dict:
    """Time M = 8 queries with 1 worker and with 5; returns the numbers and prints a table."""
    from rich.console import Console
    from rich.table import Table

    os.environ.setdefault(KEY_ENV, "bench-key")
    latency = 0.5 if quick else 1.0
    m, k, workers = 8, 4, 5
    with FakeVLMServer(latency_s=latency) as server:
        sequential = _time_answers(server.base_url, 1, m, k)
        concurrent = _time_answers(server.base_url, workers, m, k)
    ideal_seq = m * latency
    ideal_conc = math.ceil(m / workers) * latency
    table = Table(title=f"VLM teacher: {m} queries of {k} frames, server latency {latency:.1f} s")
    table.add_column("mode")
    table.add_column("workers", justify="right")
    table.add_column("seconds", justify="right")
    table.add_column("ideal", justify="right")
    table.add_row("sequential", "1", f"{sequential:.2f}", f"{ideal_seq:.2f}")
    table.add_row("concurrent", str(workers), f"{concurrent:.2f}", f"{ideal_conc:.2f}")
    speedup = sequential / concurrent
    Console().print(table)
    Console().print(f"speedup (sequential / concurrent): {speedup:.2f}x  (ideal {ideal_seq / ideal_conc:.2f}x)")
    return {
        "m": m,
        "k": k,
        "workers": workers,
        "latency_s": latency,
        "sequential_s": sequential,
        "concurrent_s": concurrent,
        "speedup": speedup,
        "ideal_speedup": ideal_seq / ideal_conc,
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter latency (finishes in seconds)")
    main(quick=parser.parse_args().quick)
