"""The teacher's latency: concurrent VLM queries, and feedback that does not stall the loop.

1. **Concurrent queries.**  M queries against a local server with fixed latency (the
   server of tests/teachers/fake_server.py, a real HTTP server on 127.0.0.1, takes
   ``latency`` seconds per request).  With 5 workers, 8 queries should take about
   ceil(8 / 5) * latency = 2 s instead of 8 s.
2. **Asynchronous feedback** (``loop.async_feedback``).  Feedback iterations of a real
   ``Trainer`` (the quickstart's PL cell) with a simulated teacher that takes
   ``teacher.latency_s`` per batch, synchronous and asynchronous.  The iteration's own work
   (every phase but waiting for the teacher: collection, reward fit, relabel, SAC) is timed
   in the same iterations, and the goal (issue 44) is an asynchronous iteration of at most
   max(work, teacher) + 10 %; the synchronous one pays both.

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


def time_feedback_iterations(async_feedback: bool, latency_s: float, iterations: int, quick: bool) -> dict[str, float]:
    """Mean wall seconds of feedback iterations, and of their SAC phase, with a teacher that takes ``latency_s``."""
    import tempfile

    from rankrl.config import apply_overrides, quickstart_preset
    from rankrl.loop import Trainer

    overrides = {
        "loop.async_feedback": async_feedback, "teacher.latency_s": latency_s, "loop.warmup_iterations": 1,
        "loop.total_steps": 500 * (iterations + 3), "eval.every_iterations": 10_000, "log.progress_bar": False,
        "log.tensorboard": False, "log.video_every": 0, "log.checkpoint_every": 10_000,
    }
    if quick:
        overrides.update({"loop.steps_per_iteration": 250, "loop.total_steps": 250 * (iterations + 3)})
    cfg = apply_overrides(quickstart_preset(), overrides)
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(cfg, Path(tmp))
        try:
            for _ in range(2):  # the warm-up, and the first feedback iteration (it waits for its own labels)
                trainer.step_iteration()
            walls, work = [], []
            for _ in range(iterations):
                line = trainer.step_iteration()
                walls.append(line["wall_seconds"])
                work.append(line["wall_seconds"] - line["timings"]["teacher"])
        finally:
            trainer.close()
    return {"iteration_s": sum(walls) / len(walls), "work_s": sum(work) / len(work)}


def async_feedback(quick: bool) -> dict[str, float]:
    """Iteration time with a slow teacher, synchronous against asynchronous (prints a table)."""
    from rich.console import Console
    from rich.table import Table

    latency = 2.0 if quick else 10.0
    iterations = 2 if quick else 3
    sync = time_feedback_iterations(False, latency, iterations, quick)
    asyn = time_feedback_iterations(True, latency, iterations, quick)
    bound = max(asyn["work_s"], latency) * 1.10
    table = Table(title=f"feedback iterations with a teacher that takes {latency:.0f} s (quickstart PL cell)")
    for column in ("mode", "iteration (s)", "work without the teacher (s)", "max(work, teacher) + 10 % (s)"):
        table.add_column(column, justify="right" if column != "mode" else "left")
    table.add_row("synchronous", f"{sync['iteration_s']:.2f}", f"{sync['work_s']:.2f}", "")
    table.add_row("loop.async_feedback", f"{asyn['iteration_s']:.2f}", f"{asyn['work_s']:.2f}", f"{bound:.2f}")
    Console().print(table)
    ratio = asyn["iteration_s"] / bound
    Console().print(f"asynchronous iteration / (max(work, teacher) + 10 %): {ratio:.2f} (goal <= 1)")
    return {"latency_s": latency, "sync_iteration_s": sync["iteration_s"], "async_iteration_s": asyn["iteration_s"],
            "async_work_s": asyn["work_s"], "async_over_bound": ratio}


def main(quick: bool = False) -> dict:
    """Time M = 8 queries with 1 worker and with 5, then synchronous against asynchronous feedback."""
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
        "async_feedback": async_feedback(quick),
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter latency (finishes in seconds)")
    main(quick=parser.parse_args().quick)
