"""``rankrl inspect RUN_DIR``: one run, evaluation by evaluation, with what went on in training between.

Works on a finished run, an unfinished one and one that another process is training
(it only reads).  The columns come from :mod:`rankrl.report.timeline`.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Callable, Optional

from rankrl.errors import ConfigError
from rankrl.methods import method_spec
from rankrl.report.timeline import (
    MOVED_PROGRESS,
    TimelineRow,
    eval_only_timeline,
    timeline,
    warmup_summary,
    write_timeline_csv,
)
from rankrl.rundir import describe_run, load_run_config, read_summary
from rankrl.runlog import read_eval, read_metrics

EXAMPLES = """examples:
  rankrl inspect runs/mt1/button-press/pl-k4-m4/seed2
  rankrl inspect runs/mt1/drawer-open/oracle/seed0 --csv drawer-open-seed0.csv
"""


def register_cli(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``rankrl inspect`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "inspect",
        help="one run, evaluation by evaluation: success, training trajectories, teacher, reward and SAC",
        description=(
            "Print one run's evaluations, each with what happened in training since the one before: how many of "
            "the policy's training trajectories succeeded and how far the best got, the teacher's queries and "
            "abstentions, the learned reward's Kendall tau on held-out frames, and SAC's entropy, alpha and Q. "
            "Published runs keep it as metrics.jsonl.gz; older ones published without it show the evaluation "
            "columns only."
        ),
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("run_dir", type=Path, help="a run directory (it holds config.json)")
    p.add_argument("--csv", type=Path, default=None, metavar="PATH", help="also write the table as CSV")
    p.set_defaults(func=cmd_inspect)
    return p


def _pct(value: Optional[float]) -> str:
    return "" if value is None else f"{value:.0%}"


def _num(fmt: str) -> Callable[[Optional[float]], str]:
    return lambda value: "" if value is None else format(value, fmt)


COLUMNS: tuple[tuple[str, Callable[[TimelineRow], Any], Callable[[Any], str]], ...] = (
    ("step", lambda r: r.env_step, _num(",")),
    ("success", lambda r: r.success_rate, _pct),
    ("at end", lambda r: r.success_rate_final, _pct),
    ("return", lambda r: r.mean_return, _num(",.0f")),
    ("progress", lambda r: r.mean_final_progress, _num(".2f")),
    ("trained ok", lambda r: None if r.trajectories is None else (r.successes, r.trajectories),
     lambda v: f"{v[0]}/{v[1]}"),  # fmt: skip
    ("best prog", lambda r: r.best_progress, _num(".2f")),
    ("queries", lambda r: r.queries, _num(",")),
    ("abstained", lambda r: r.abstained, _num(",")),
    ("ties", lambda r: r.ties or None, _num(",")),
    ("reward τ", lambda r: r.reward_kendall_tau, _num(".2f")),
    ("entropy", lambda r: r.entropy, _num(".2f")),
    ("α", lambda r: r.alpha, _num(".3f")),
    ("Q", lambda r: r.q, _num(".1f")),
)
"""Header, value and format of each column; a column with no value in any row is left out
(ties too when there were none).  "trained ok" is the training trajectories that succeeded
of those since the previous evaluation, "best prog" the highest final progress among them,
"progress" the evaluation episodes' mean final progress."""


def timeline_table(rows: list[TimelineRow], title: str) -> Any:
    """The timeline as a rich Table."""
    from rich.table import Table

    shown = [c for c in COLUMNS if any(c[1](r) is not None for r in rows)]
    table = Table(title=title)
    for header, _, _ in shown:
        table.add_column(header, justify="right")
    for row in rows:
        table.add_row(*(fmt(value(row)) for _, value, fmt in shown))
    return table


def cmd_inspect(args: argparse.Namespace) -> int:
    """``rankrl inspect``: read the run, print its header, warm-up, timeline and totals."""
    from rich.console import Console

    from rankrl.progress import training_success_text
    from rankrl.runlog import training_successes

    run_dir: Path = args.run_dir
    cfg = load_run_config(run_dir)  # a clear error for a path that holds no run
    console = Console()
    if not console.is_terminal:  # a file or pipe: no need to squeeze 14 columns into 80 characters
        console = Console(width=160)
    console.print(describe_run(run_dir), soft_wrap=True)
    lines = read_metrics(run_dir)
    if lines:
        rows = timeline(lines, learned_reward=method_spec(cfg.loop.method).learns_reward)
        warm = warmup_summary(lines)
        if warm.trajectories:
            console.print(
                f"warm-up: {warm.trajectories} trajectories, {warm.moved} moved the task's object past "
                f"{MOVED_PROGRESS:.0%} progress (best final progress {warm.best_progress:.2f})"
            )
    else:
        rows = eval_only_timeline(read_eval(run_dir)) if (run_dir / "eval.csv").exists() else []
        console.print(f"[yellow]{run_dir} has no metrics.jsonl (nor a published metrics.jsonl.gz): "
                      "evaluation columns only[/yellow]", soft_wrap=True)  # fmt: skip
    if rows:
        title = f"evaluations every {cfg.eval.every_iterations} iterations, {cfg.eval.episodes} episodes each"
        console.print(timeline_table(rows, title=title))
    else:
        console.print("no evaluation yet")
    trained = {**training_successes(lines), "env_steps": lines[-1].get("env_step")} if lines else read_summary(run_dir)
    if trained and trained.get("training_trajectories"):
        console.print(f"training trajectories after warm-up: {training_success_text(trained)}")
    if args.csv is not None:
        try:
            write_timeline_csv(rows, args.csv)
        except OSError as err:
            raise ConfigError("--csv", str(args.csv), f"a file that can be written ({err.strerror}: {err.filename})") from None
        console.print(f"wrote {args.csv}")
    return 0
