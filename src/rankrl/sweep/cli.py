"""``rankrl sweep FILE``: run (or dry-run) a grid of training runs."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import yaml

from rankrl.errors import ConfigError, parse_error_line

EPILOG = """\
examples:
  rankrl sweep sweeps/paper.yaml --dry-run
  rankrl sweep sweeps/paper.yaml --backend local --workers 4 --set teacher.kind=sim
  rankrl sweep sweeps/paper.yaml --backend ray --address auto --num-gpus 0.25
  rankrl sweep sweeps/reproduce.yaml --only '*/oracle/*'      # the runs whose id matches
  rankrl sweep sweeps/mt1.yaml --steps 150000 --extend      # continue finished 100k runs to 150k
Rerunning the same command skips finished runs and resumes unfinished ones.
"""


def _parse_set(items: list[str]) -> dict[str, Any]:
    from rankrl.sweep.spec import load_yaml

    overrides: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError("--set", item, "FIELD=VALUE, e.g. teacher.kind=sim")
        key, text = item.split("=", 1)
        try:
            overrides[key.strip()] = load_yaml(text)
        except yaml.YAMLError as err:
            raise ConfigError(f"--set {key.strip()}", text, f"a YAML value ({parse_error_line(err)})") from None
    return overrides


def cmd_sweep(args: argparse.Namespace) -> int:
    from rankrl.sweep.spec import Resources, load_sweep

    extra = _parse_set(args.set or [])
    if args.steps is not None:
        if args.steps < 0:
            raise ConfigError("--steps", args.steps, "an integer >= 0")
        extra["loop.total_steps"] = args.steps
    spec = load_sweep(args.file, extra, only=args.only or None)
    from rankrl.sweep.orchestrate import dry_run, run_sweep  # the backends load only for a valid sweep

    out = Path(args.out) if args.out else spec.default_out()
    if args.dry_run:
        dry_run(spec, out, extend=args.extend)
        return 0
    resources = Resources(
        num_cpus=spec.resources.num_cpus if args.num_cpus is None else args.num_cpus,
        num_gpus=spec.resources.num_gpus if args.num_gpus is None else args.num_gpus,
    )
    if resources.num_cpus <= 0:
        raise ConfigError("--num-cpus", resources.num_cpus, "a number > 0")
    if resources.num_gpus < 0:
        raise ConfigError("--num-gpus", resources.num_gpus, "a number >= 0")
    if args.max_retries is not None and args.max_retries < 0:
        raise ConfigError("--max-retries", args.max_retries, "an integer >= 0")
    outcomes = run_sweep(
        spec,
        out,
        backend=args.backend,
        workers=args.workers,
        address=args.address,
        resources=resources,
        max_retries=args.max_retries,
        extend=args.extend,
    )
    return 1 if any(o.status == "failed" for o in outcomes) else 0


def register_cli(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``rankrl sweep`` to an argparse subparsers object; the command returns its exit code."""
    p = subparsers.add_parser(
        "sweep",
        help="run a grid of training runs (local processes or Ray)",
        description="Run every run of a sweep file: tasks x methods x K x M x seeds. See docs/sweeps.md.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", type=Path, help="sweep YAML file, e.g. sweeps/paper.yaml")
    p.add_argument("--backend", choices=("local", "ray"), default="local", help="local processes or Ray tasks")
    p.add_argument("--workers", type=int, default=None,
                   help="runs at a time (local, default 1); for Ray a cap on runs in flight (default: all)")
    p.add_argument("--address", default=None, help="Ray cluster address (default: start a local Ray instance)")
    p.add_argument("--out", type=Path, default=None, help="sweep output directory (default: the file's out, or runs/NAME)")
    p.add_argument("--dry-run", action="store_true", help="list the runs and estimate teacher requests, tokens and cost")
    p.add_argument("--steps", type=int, default=None, help="override loop.total_steps of every run")
    p.add_argument("--extend", action="store_true",
                   help="continue finished runs that are shorter than --steps (or the file's steps) to the new length")
    p.add_argument("--set", action="append", metavar="FIELD=VALUE", help="extra dotted override (repeatable)")
    p.add_argument("--only", action="append", metavar="PATTERN",
                   help="run only the runs whose id (task/method-k-m/seedN) matches this glob (repeatable)")
    p.add_argument("--num-cpus", type=float, default=None, help="CPUs per run (overrides the file's resources)")
    p.add_argument("--num-gpus", type=float, default=None, help="GPUs per run, fractions allowed (Ray)")
    p.add_argument("--max-retries", type=int, default=None, help="retries per failed run (default: the file's, or 1)")
    p.set_defaults(func=cmd_sweep)
    return p
