"""``rankrl preview``: write a strip of frames from a scripted episode, to check the camera.

With ``--init-states MODE`` it shows instead the first frames of several resets under
that initial-state mode.  The pictures come from :mod:`rankrl.envs.preview`.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rankrl.config import INIT_STATES, ROBOT_VISIBILITY, ROTATIONS, EnvConfig
from rankrl.errors import ConfigError
from rankrl.envs.preview import init_states_preview, preview
from rankrl.task_names import resolve_task


def register_cli(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``rankrl preview`` to an argparse subparsers object."""
    defaults = EnvConfig()
    p = subparsers.add_parser(
        "preview",
        help="write a strip of frames from a scripted episode, to check the camera",
        description=(
            "Run a scripted episode (Meta-World's expert policy; an LQR balancer for CartPole) and write its "
            "start, middle, success and end frames, captioned with step and ground-truth progress, as one PNG."
        ),
    )
    p.add_argument("--task", required=True, help="Meta-World task (short or -v3 name) or cartpole")
    p.add_argument("--out", required=True, type=Path, help="PNG file to write")
    p.add_argument("--seed", type=int, default=0, help="environment seed (default: 0)")
    p.add_argument("--image-size", type=int, default=defaults.image_size, help="frame side in pixels (default: 300)")
    p.add_argument("--robot", choices=ROBOT_VISIBILITY, default=defaults.robot, help="robot arm visibility")
    p.add_argument("--camera", default=defaults.camera, help="'task' (object-focused) or a Meta-World camera name")
    p.add_argument("--rotation", type=int, choices=ROTATIONS, default=defaults.rotation,
                   help="degrees applied to XML cameras whose up-vector points down (default: 180)")  # fmt: skip
    p.add_argument(
        "--init-states",
        choices=INIT_STATES,
        default=None,
        metavar="MODE",
        help=f"instead of an episode, show the first frames of several resets under this mode ({', '.join(INIT_STATES)})",
    )
    p.add_argument("--resets", type=int, default=8, help="with --init-states: how many resets (default: 8)")
    p.set_defaults(func=cmd_preview)
    return p


def cmd_preview(args: argparse.Namespace) -> int:
    """``rankrl preview``: validate the flags, write the picture, print where it went."""
    if args.image_size < 16:
        raise ConfigError("env.image_size", args.image_size, "an integer >= 16")
    if args.resets < 1:
        raise ConfigError("--resets", args.resets, "an integer >= 1")
    cfg = EnvConfig(
        task=resolve_task(args.task),
        image_size=args.image_size,
        camera=args.camera,
        rotation=args.rotation,
        robot=args.robot,
    )
    if args.init_states is not None:
        out = init_states_preview(cfg.task, args.out, args.init_states, args.resets, seed=args.seed, config=cfg)
    else:
        out = preview(cfg.task, args.out, seed=args.seed, config=cfg)
    print(f"wrote {out}")
    return 0
