"""``rankrl train``: one run of the paper's Algorithms 1-4 from a preset, a config file or a resumed run."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Sequence

from rankrl.config import DEVICES, PRESETS, TrainConfig, get_preset
from rankrl.errors import ConfigError, parse_error_line
from rankrl.methods import METHODS
from rankrl.teachers import TEACHERS
from rankrl.validation import validate

TRAIN_EPILOG = """\
Every configuration field can be set with a dotted flag after the shortcuts, for example
  rankrl train --preset quickstart --loop.sampling state-diverse --reward.ensemble-size 5 --teacher.beta 10
  rankrl train --preset quickstart --teacher human --teacher.label-timeout-s 600
Extend a finished run to more steps (it continues from its last checkpoint):
  rankrl train --resume runs/drawer-open-pl-k4-m4-s0 --steps 150000
List them all with: rankrl train --preset paper --help-fields
"""


def register_cli(sub: Any) -> argparse.ArgumentParser:
    """Add ``rankrl train`` to an argparse subparsers object."""
    p = sub.add_parser(
        "train",
        help="train a policy on a learned reward (or the Oracle on the true reward)",
        description="Run the paper's Algorithms 1-4: warm-up, feedback iterations, reward learning, SAC.",
        epilog=TRAIN_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--preset", choices=sorted(PRESETS), default=None, help="hyperparameter preset (default: paper)")
    p.add_argument("--config", type=Path, help="start from a saved config.json instead of a preset")
    p.add_argument("--resume", type=Path, metavar="RUN_DIR", help="continue a killed run from its last checkpoint; with a larger --steps, extend a run")
    p.add_argument("--task", help="Meta-World task (short or -v3 name) or cartpole")
    p.add_argument("--method", choices=METHODS)
    p.add_argument("--k", type=int, help="frames per ranking query (PL, BT-Kwise)")
    p.add_argument("--m", type=int, help="queries per feedback iteration")
    p.add_argument(
        "--teacher",
        choices=list(TEACHERS),
        help="sim (ground-truth progress), openai (any compatible API) or human (you, at a local web page)",
    )
    p.add_argument("--seed", type=int)
    p.add_argument("--out", type=Path, help="run directory (one that holds another run is refused)")
    p.add_argument("--overwrite", action="store_true",
                   help="if --out holds another run, move it aside to OUT.old-TIME (never deleted) and start afresh")
    p.add_argument("--steps", type=int, help="total environment steps")
    p.add_argument("--base-url", help="OpenAI-compatible endpoint, e.g. http://localhost:8000/v1")
    p.add_argument("--model", help="VLM model name")
    p.add_argument("--device", choices=DEVICES, help="device for SAC and the reward model")
    p.add_argument("--wandb", action="store_true", help="also log to Weights & Biases")
    p.add_argument("--no-progress", action="store_true", help="no live progress bar")
    p.add_argument("--help-fields", action="store_true", help="list every configuration field and exit")
    p.set_defaults(func=cmd_train)
    return p


def build_train_config(args: argparse.Namespace, extra: Sequence[str]) -> TrainConfig:
    """Preset (or saved config) -> shortcut flags -> dotted field overrides, then validation."""
    import tyro

    if args.config is not None and args.preset is not None:
        raise ConfigError("--config", str(args.config), "either --config or --preset, not both")
    cfg = _load_config_file(args.config) if args.config is not None else get_preset(args.preset or "paper")
    shortcuts = {
        ("env", "task"): args.task,
        ("loop", "method"): args.method,
        ("loop", "k"): args.k,
        ("loop", "m"): args.m,
        ("teacher", "kind"): args.teacher,
        ("loop", "seed"): args.seed,
        ("loop", "total_steps"): args.steps,
        ("teacher", "base_url"): args.base_url,
        ("teacher", "model"): args.model,
    }
    for (section, name), value in shortcuts.items():
        if value is not None:
            setattr(getattr(cfg, section), name, value)
    if args.device is not None:
        cfg.sac.device = cfg.reward.device = args.device
    if args.wandb:
        cfg.log.wandb = True
    if args.out is not None:
        cfg.log.out = str(args.out)
    if args.no_progress:
        cfg.log.progress_bar = False
    if extra:
        cfg = tyro.cli(TrainConfig, default=cfg, args=list(extra), prog="rankrl train")
    return validate(cfg)


def _load_config_file(path: Path) -> TrainConfig:
    """A config.json named by --config, with one-line errors for a missing or malformed file."""
    import json

    if not path.is_file():
        raise ConfigError("--config", str(path), "an existing config.json file (no such file)")
    try:
        return TrainConfig.load(path)
    except json.JSONDecodeError as err:
        raise ConfigError("--config", str(path), f"a JSON file ({parse_error_line(err)})") from None
    except ConfigError as err:
        raise ConfigError(f"--config {path}: {err.field_name}", err.value, err.expected) from None
    except (TypeError, AttributeError) as err:
        raise ConfigError("--config", str(path), f"a rankrl config.json ({err})") from None


RESUME_FORBIDDEN = ("preset", "config")


def cmd_train(args: argparse.Namespace, extra: Sequence[str] = ()) -> int:
    """Run ``rankrl train`` (``extra``: the dotted field overrides argparse left); returns the exit code."""
    if args.help_fields:
        import tyro

        tyro.cli(TrainConfig, default=get_preset(args.preset or "paper"), args=["--help"], prog="rankrl train")
        return 0
    if args.resume is not None:
        from rankrl.rundir import RunDirError, config_differences, describe_run, extension_of, load_run_config, run_state

        run_dir = args.resume
        clash = [f"--{k}" for k in RESUME_FORBIDDEN if getattr(args, k) is not None]
        if args.overwrite:
            clash.append("--overwrite")
        if args.out is not None and Path(args.out).resolve() != Path(run_dir).resolve():
            clash.append("--out")
        if clash:
            raise RunDirError(run_dir, f"--resume takes the run's own config.json; drop {', '.join(clash)}")
        stored = load_run_config(run_dir)
        args.config, args.out = run_dir / "config.json", None
        cfg = build_train_config(args, extra)  # the run's config.json with this command's options, validated
        longer = extension_of(stored, cfg)
        if longer is not None:
            stored.loop.total_steps = longer[1]  # --steps beyond the run's length extends it
        diffs = config_differences(stored, cfg)
        if diffs:
            raise RunDirError(
                run_dir,
                f"these options contradict its config.json: {'; '.join(diffs)} (a resumed run keeps its settings; "
                "only --steps may grow, to extend it)",
            )
        if longer is None and run_state(run_dir) == "finished":
            print(f"{run_dir}: already finished ({describe_run(run_dir)}); nothing to do.")
            return 0
    else:
        cfg = build_train_config(args, extra)
    # torch and MuJoCo load only now, so that a bad option is reported at once
    from rankrl.loop import default_run_dir, train
    from rankrl.progress import print_run_summary

    if args.resume is not None:
        summary = train(cfg, run_dir, resume=True)
    else:
        run_dir = Path(cfg.log.out) if cfg.log.out else default_run_dir(cfg)
        summary = train(cfg, run_dir, overwrite=args.overwrite)
    print_run_summary(run_dir, summary)
    return 0
