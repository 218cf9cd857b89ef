"""``rankrl bench [--quick]``: run every script in benchmarks/ and write benchmarks/results.md.

Each benchmark script exposes ``main(quick: bool = False) -> dict``; it prints
its own table and returns its numbers, which this command collects, together
with the machine and the date, into one Markdown file.
"""

from __future__ import annotations

import datetime as dt
import importlib.util
import json
import sys
import time
import traceback
from pathlib import Path
from typing import Any, Optional

from rankrl.provenance import machine_info

BENCHMARKS = ("sac", "render", "relabel", "teacher", "iteration", "frame_store", "reward", "paper_run")
"""The order of benchmarks/results.md, then the whole paper run; each is benchmarks/<name>.py."""


def find_benchmarks_dir(start: Optional[Path] = None) -> Path:
    """The checkout's benchmarks/: ``start`` if given, else ``benchmarks/`` in the working directory.

    The scripts are not part of the installed package, so they are looked for only where
    the user points, never relative to where the package happens to be installed.
    """
    bench_dir = Path(start) if start is not None else Path.cwd() / "benchmarks"
    if not (bench_dir / "sac.py").exists():
        raise FileNotFoundError(
            f"{bench_dir}: no benchmark scripts there; run `rankrl bench` from the rankrl checkout or pass --dir"
        )
    return bench_dir


def _load(path: Path) -> Any:
    spec = importlib.util.spec_from_file_location(f"rankrl_bench_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    sys.path.insert(0, str(path.parent))
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.pop(0)
    return module


def _format_value(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (dict, list)):
        return json.dumps(value, default=str)
    return str(value)


def to_markdown(info: dict[str, Any], results: dict[str, dict[str, Any]], quick: bool, seconds: float) -> str:
    """benchmarks/results.md: the machine, then one table per benchmark.

    Args:
        info: the machine (:func:`rankrl.provenance.machine_info`).
        results: each benchmark's numbers.
        quick: the benchmarks ran at their small sizes.
        seconds: how long they took together.
    """
    lines = [
        "# Benchmark results",
        "",
        f"Written by `rankrl bench{' --quick' if quick else ''}` on {dt.datetime.now().strftime('%Y-%m-%d %H:%M')}"
        f" in {seconds:.0f} s.",
        "",
        "## Machine",
        "",
        "| | |",
        "|---|---|",
    ]
    lines += [f"| {k} | {v} |" for k, v in info.items()]
    for name, numbers in results.items():
        lines += ["", f"## {name}", "", "| measure | value |", "|---|---|"]
        lines += [f"| {k} | {_format_value(v)} |" for k, v in numbers.items()]
    return "\n".join(lines) + "\n"


def run_all(
    quick: bool,
    only: Optional[list[str]] = None,
    out: Optional[Path] = None,
    bench_dir: Optional[Path] = None,
) -> dict[str, dict[str, Any]]:
    """Run the benchmarks and write their Markdown.

    Args:
        quick: small sizes (each script's ``main(quick=True)``).
        only: a subset of :data:`BENCHMARKS` (default: all, in order).
        out: where to write the Markdown (default: ``results.md`` in the benchmarks directory).
        bench_dir: the checkout's benchmarks/ (default: ``benchmarks/`` in the working directory).

    Returns:
        Each benchmark's numbers, or ``{"error": ...}`` for one that raised.
    """
    bench_dir = find_benchmarks_dir(bench_dir)
    names = only or list(BENCHMARKS)
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        from rankrl.errors import ConfigError

        raise ConfigError("--only", unknown, f"names from {list(BENCHMARKS)}")
    results: dict[str, dict[str, Any]] = {}
    start = time.perf_counter()
    for name in names:
        print(f"\n=== benchmarks/{name}.py{' --quick' if quick else ''}", flush=True)
        try:
            results[name] = dict(_load(bench_dir / f"{name}.py").main(quick=quick))
        except Exception as err:  # one broken benchmark must not hide the others
            traceback.print_exc()
            results[name] = {"error": f"{type(err).__name__}: {err}"}
    out = out or bench_dir / "results.md"
    out.write_text(to_markdown(machine_info(), results, quick, time.perf_counter() - start))
    print(f"\nwrote {out}")
    return results


def register_cli(subparsers: Any) -> None:
    p = subparsers.add_parser("bench", help="run the benchmarks and write benchmarks/results.md")
    p.add_argument("--quick", action="store_true", help="small sizes; finishes in under 5 minutes on 2 CPU cores")
    p.add_argument("--only", nargs="+", metavar="NAME", help=f"a subset of {list(BENCHMARKS)}")
    p.add_argument("--out", type=Path, help="where to write the Markdown (default benchmarks/results.md)")
    p.add_argument("--dir", type=Path, help="the checkout's benchmarks/ (default: ./benchmarks)")
    p.set_defaults(func=_cmd_bench)


def _cmd_bench(args: Any) -> int:
    results = run_all(args.quick, args.only, args.out, args.dir)
    return 1 if any("error" in r for r in results.values()) else 0
