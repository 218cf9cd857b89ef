"""The ``rankrl`` console script: preview, label, train, sweep, report, inspect, bench, study.

Each command registers its own subparser: ``cli/preview.py``, ``cli/label.py``,
``cli/train.py``, ``cli/inspect_run.py`` and ``cli/bench.py`` here; ``sweep``, ``report`` and ``study``
in their packages' ``cli.py``.  This module only dispatches.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Optional, Sequence

os.environ.setdefault("MUJOCO_GL", "egl")

from rankrl.cli.train import build_train_config, cmd_train  # noqa: E402
from rankrl.errors import STORAGE_ERRNOS, ConfigError, RunFault  # noqa: E402

__all__ = ["build_train_config", "main", "make_parser"]


def make_parser() -> argparse.ArgumentParser:
    """The ``rankrl`` parser with every command's subparser."""
    from rankrl import __version__

    parser = argparse.ArgumentParser(
        prog="rankrl",
        description="Robot reward learning from vision-language-model rankings (Plackett-Luce / Bradley-Terry + SAC).",
    )
    parser.add_argument("--version", action="version", version=f"rankrl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    from rankrl.cli.bench import register_cli as register_bench
    from rankrl.cli.inspect_run import register_cli as register_inspect
    from rankrl.cli.label import register_cli as register_label
    from rankrl.cli.preview import register_cli as register_preview
    from rankrl.cli.train import register_cli as register_train
    from rankrl.report.cli import register_cli as register_report
    from rankrl.study.cli import register_cli as register_study
    from rankrl.sweep.cli import register_cli as register_sweep

    register_preview(sub)
    register_label(sub)
    register_train(sub)
    register_sweep(sub)
    register_report(sub)
    register_inspect(sub)
    register_bench(sub)
    register_study(sub)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run one ``rankrl`` command.

    Args:
        argv: the arguments after ``rankrl`` (default ``sys.argv[1:]``).

    Returns:
        The exit code: the command's, 2 for a configuration error or no command, 1 for a fault
        outside rankrl (a full disk, a teacher that cannot be reached), 130 on Ctrl-C.
    """
    parser = make_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args, extra = parser.parse_known_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    try:
        if args.func is cmd_train:
            return args.func(args, extra)
        if extra:
            parser.error(f"unrecognized arguments: {' '.join(extra)}")
        result = args.func(args)
        return int(result or 0)
    except ConfigError as err:
        print(f"rankrl {args.command}: error: {err}", file=sys.stderr)
        return 2
    except RunFault as err:
        print(f"rankrl {args.command}: error: {err}", file=sys.stderr)
        return 1
    except OSError as err:
        if err.errno not in STORAGE_ERRNOS:
            raise
        print(f"rankrl {args.command}: error: cannot write {err.filename or 'a file'}: {err.strerror}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
