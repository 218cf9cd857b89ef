"""``rankrl study label-efficiency``: how much reward quality each label buys, for PL, BT-Kwise and BT-Pairwise.

Writes into ``--out``: results.csv (one row per cell), report.md with the
tables and answers, the PNG figures, and study.json (settings, the grid,
wall time per invocation).  Interrupt it at any time; rerunning the same
command continues where it stopped.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
from pathlib import Path
from typing import Any

from rankrl.errors import ConfigError

EPILOG = """\
examples:
  rankrl study label-efficiency --quick --out studies/quick
  rankrl study label-efficiency --out studies/full                  # the full default grid
  rankrl study label-efficiency --tasks drawer-open --inputs state --teachers rational beta=5 --out studies/s
  rankrl study label-efficiency --out studies/full --report-only    # rebuild report.md and figures
Teachers: rational, beta=<b> (Plackett-Luce, inverse temperature over progress), mistake=<p>, equal=<threshold>.
See docs/study.md.
"""

GRID_FLAGS = ("tasks", "inputs", "methods", "k", "teachers", "budgets", "seeds")


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/rankrl/study`` (default ``~/.cache/rankrl/study``): frame pools shared by every study."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "rankrl" / "study"


def build_grid(args: argparse.Namespace) -> Any:
    """The default (or ``--quick``) grid with every axis given on the command line replacing its own."""
    from rankrl.study.grid import default_grid, quick_grid

    base = quick_grid(args.tasks) if args.quick else default_grid(args.tasks)
    axes = {
        "tasks": list(base.tasks),
        "inputs": list(base.inputs),
        "methods": list(base.methods),
        "ks": list(base.ks),
        "teachers": [t.name for t in base.teachers],
        "budgets": list(base.budgets),
        "seeds": len(base.seeds),
    }
    for flag, axis in (("inputs", "inputs"), ("methods", "methods"), ("k", "ks"), ("teachers", "teachers"),
                       ("budgets", "budgets"), ("seeds", "seeds")):
        value = getattr(args, flag)
        if value is not None:
            axes[axis] = value
    return type(base).create(**axes)


def build_settings(args: argparse.Namespace) -> Any:
    """Default settings with the prices given on the command line."""
    import dataclasses

    from rankrl.study.settings import StudySettings, default_prices

    prices = default_prices()
    if args.price_per_image is not None:
        prices = dataclasses.replace(prices, per_image=args.price_per_image)
    if args.price_per_query is not None:
        prices = dataclasses.replace(prices, per_query=args.price_per_query)
    return StudySettings(prices=prices)


def command_line(args: argparse.Namespace) -> str:
    """The command as it could be retyped (the flags that were given)."""
    parts = ["rankrl", "study", "label-efficiency"]
    if args.quick:
        parts.append("--quick")
    for flag in (*GRID_FLAGS, "price_per_image", "price_per_query", "workers"):
        value = getattr(args, flag)
        if value is None:
            continue
        parts.append("--" + flag.replace("_", "-"))
        parts += [str(v) for v in value] if isinstance(value, list) else [str(value)]
    parts += ["--out", str(args.out)]
    return shlex.join(parts)


def cmd_label_efficiency(args: argparse.Namespace) -> int:
    """Run (or continue) the study, then write its report; returns the exit code."""
    from rich.console import Console

    from rankrl.study.analysis import grid_rows
    from rankrl.study.execute import RESULTS_FILE, STUDY_FILE, run_study
    from rankrl.study.report import write_report
    from rankrl.study.results import read_results
    from rankrl.study.settings import StudySettings

    console = Console(stderr=True)
    grid = build_grid(args)
    settings = build_settings(args)
    out: Path = args.out
    workers = args.workers if args.workers is not None else max(1, os.cpu_count() or 1)
    if args.report_only:
        if not (out / RESULTS_FILE).exists():
            raise ConfigError("--out", str(out), f"a study directory holding {RESULTS_FILE} (for --report-only)")
    else:
        cells = len(grid.cell_keys())
        console.print(f"study: {cells} cells ({len(grid.series())} series) into {out}, {workers} worker(s)")
        run = run_study(grid, settings, out, args.cache_dir or default_cache_dir(), workers=workers,
                        progress=not args.no_progress, note=console.print)
        console.print(f"study: {run.cells_computed} cells computed in {run.seconds / 60:.1f} min "
                      f"({run.cells_before} were already done)")
    meta = json.loads((out / STUDY_FILE).read_text())
    rows = grid_rows(read_results(out / RESULTS_FILE), grid)
    stored = StudySettings.from_dict(meta["settings"])
    report, figures = write_report(rows, grid, stored, meta, out, command_line(args))
    console.print(f"report: {report} ({len(figures)} figures)")
    return 0


def register_cli(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``rankrl study`` (with its ``label-efficiency`` subcommand) to an argparse subparsers object."""
    study = subparsers.add_parser("study", help="offline studies of reward learning with simulated teachers",
                                  description="Offline studies of reward learning with simulated teachers.")
    kinds = study.add_subparsers(dest="study", metavar="STUDY")
    p = kinds.add_parser(
        "label-efficiency",
        help="reward quality per query, per frame shown and per dollar: PL vs BT-Kwise vs BT-Pairwise",
        description=__doc__,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", type=Path, required=True, help="study directory (created; a rerun continues it)")
    p.add_argument("--quick", action="store_true", help="a few-minute grid (one task, K in {2, 4, 8}, 3 teachers, 3 seeds)")
    p.add_argument("--tasks", nargs="+", metavar="TASK", help="Meta-World tasks (default: drawer-open door-close button-press)")
    p.add_argument("--inputs", nargs="+", metavar="INPUT", help="reward inputs: image and/or state (default: both)")
    p.add_argument("--methods", nargs="+", metavar="METHOD", help="pl, bt-kwise, bt-pairwise (default: all)")
    p.add_argument("--k", nargs="+", type=int, metavar="K", help="frames per ranking (default: 2 3 4 5 6 8)")
    p.add_argument("--teachers", nargs="+", metavar="TEACHER", help="teacher noise models (see below)")
    p.add_argument("--budgets", nargs="+", type=int, metavar="FRAMES",
                   help="frames-shown budgets, multiples of every K (default: 120 240 480)")
    p.add_argument("--seeds", type=int, help="seeds per cell (default: 5)")
    p.add_argument("--price-per-image", type=float, metavar="USD",
                   help="estimated price of one image shown (default: rankrl's token estimate for a 300-px image, gpt-5-mini)")
    p.add_argument("--price-per-query", type=float, metavar="USD",
                   help="estimated price of one query's text and answer (default: as above)")
    p.add_argument("--workers", type=int, help="worker processes (default: the number of CPUs)")
    p.add_argument("--cache-dir", type=Path, help=f"frame-pool cache (default: {default_cache_dir()})")
    p.add_argument("--report-only", action="store_true", help="only rebuild report.md and the figures from results.csv")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_label_efficiency)
    study.set_defaults(func=lambda args: study.print_help() or 2)
    return p
