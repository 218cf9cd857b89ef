"""``rankrl report RUNS_DIR --out REPORT_DIR`` and ``rankrl report --from-csv FILE --out REPORT_DIR``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rankrl.errors import ConfigError

EPILOG = """\
examples:
  rankrl report runs/paper --out reports/paper
  rankrl report runs/paper --out reports/ablation --compare "pl-k3-m1 vs bt-pairwise-m4" --compare "pl-k3-m1 vs rl-vlm-f-m4"
  rankrl report --from-csv src/rankrl/data/paper_results.csv --out reports/published
Configuration keys: method[-kK][-mM][-sampling], e.g. pl-k4-m4, bt-pairwise-m4, oracle, pl-k3-m1-state-diverse.
"""


def cmd_report(args: argparse.Namespace) -> int:
    if (args.runs_dir is None) == (args.from_csv is None):
        raise ConfigError("RUNS_DIR / --from-csv", args.runs_dir or args.from_csv, "exactly one of RUNS_DIR and --from-csv")
    if args.curves_csv is not None and args.from_csv is None:
        raise ConfigError("--curves-csv", str(args.curves_csv), "only with --from-csv (run directories carry their curves)")
    if args.bootstrap_reps < 100:
        raise ConfigError("--bootstrap-reps", args.bootstrap_reps, "an integer >= 100")
    from rankrl.report.load import load_csv, load_run_dirs

    if args.from_csv is not None:
        source = args.from_csv
        if str(source) == "paper":
            from rankrl.report.paper import paper_results_path

            source = paper_results_path()
        results = load_csv(source, args.curves_csv)
    else:
        results = load_run_dirs(args.runs_dir, args.metric)
    from rich.console import Console

    from rankrl.report.build import build_report  # the statistics and plotting libraries load only now

    report = build_report(results, args.out, compare=args.compare or [], paper=not args.no_paper,
                          bootstrap_reps=args.bootstrap_reps, seed=args.seed)
    console = Console(stderr=True)
    console.print(f"report: {report.out / 'report.md'} ({len(report.figures)} figures, {len(report.files)} files)")
    for note in report.notes:
        console.print(f"  note: {note}")
    return 0


def register_cli(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``rankrl report`` to an argparse subparsers object; the command returns its exit code."""
    p = subparsers.add_parser(
        "report",
        help="tables, figures and statistics from finished runs (or a results CSV)",
        description="Build report.md, CSV and LaTeX tables and PNG figures. See docs/report.md.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("runs_dir", nargs="?", type=Path, default=None, help="directory holding run directories (any depth)")
    p.add_argument("--out", type=Path, required=True, help="report directory")
    p.add_argument("--from-csv", type=Path, default=None,
                   help="results in final_success.csv format instead of run directories ('paper': the paper's tables)")
    p.add_argument("--curves-csv", type=Path, default=None, help="with --from-csv: learning curves in learning_curves.csv format")
    p.add_argument("--compare", action="append", metavar="'KEY vs KEY [@family]'",
                   help="extra paired t-test (repeatable), e.g. 'pl-k3-m1 vs bt-pairwise-m4'")
    p.add_argument("--metric", choices=("final_success_rate", "final_success_rate_final"), default="final_success_rate",
                   help="summary.json field used as final success (default: final_success_rate)")
    p.add_argument("--no-paper", action="store_true", help="leave out the comparison with the paper's numbers")
    p.add_argument("--bootstrap-reps", type=int, default=2000, help="stratified bootstrap replicates (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    p.set_defaults(func=cmd_report)
    return p
