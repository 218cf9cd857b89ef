"""``rankrl preview``: check the camera before spending money on a VLM.

A scripted episode (Meta-World's expert policy, or the LQR balancer for
CartPole) runs twice from the same seed: once without rendering to find the
interesting steps, then again rendering only those steps (the environments
are deterministic, which the replay checks).  The strip shows four frames:

* **start**: the frame after reset;
* **middle**: halfway to the first success (halfway through the episode if
  the policy never succeeds);
* **success**: the first step with Meta-World's success flag (the step of
  highest progress, labelled ``best``, if it never succeeds);
* **end**: the last step of the episode.

Each frame is captioned with its step and ground-truth progress.
"""

from __future__ import annotations

import argparse
import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from rankrl.config import ROBOT_VISIBILITY, ROTATIONS, EnvConfig
from rankrl.errors import ConfigError
from rankrl.task_names import PAPER_TASKS, short_name

_BACKGROUND = (255, 255, 255)
_TEXT = (20, 20, 20)
_MIN_PANEL = 150  # captions need this many pixels of width


@dataclass
class Shot:
    """One captured frame of a scripted episode."""

    label: str
    step: int
    progress: float
    frame: np.ndarray


def _run(env: Any, seed: int, capture: Sequence[int] = ()) -> tuple[list[float], Optional[int], dict[int, np.ndarray]]:
    """One scripted episode: progress per step (index 0 = reset), first success step, frames at ``capture``."""
    wanted = set(capture)
    frames: dict[int, np.ndarray] = {}
    obs, info = env.reset(seed=seed)
    progress = [float(info["progress"])]
    if 0 in wanted:
        frames[0] = env.render_frame()
    first_success: Optional[int] = None
    for t in range(1, env.max_episode_steps + 1):
        obs, _, terminated, truncated, info = env.step(env.scripted_action(obs))
        progress.append(float(info["progress"]))
        if first_success is None and info["success"] >= 1.0:
            first_success = t
        if t in wanted:
            frames[t] = env.render_frame()
        if terminated or truncated:
            break
    return progress, first_success, frames


def scripted_shots(env: Any, seed: int, labels: Sequence[str] = ("start", "middle", "success", "end")) -> list[Shot]:
    """Frames of a scripted episode of ``env`` at the steps named by ``labels`` (see the module docstring)."""
    progress, first_success, _ = _run(env, seed)
    end = len(progress) - 1
    if first_success is not None:
        key = {"start": 0, "middle": first_success // 2, "success": first_success, "end": end}
        success_label = "success"
    else:
        key = {"start": 0, "middle": end // 2, "success": int(np.argmax(progress)), "end": end}
        success_label = "best (no success)"
    steps = [key[label] for label in labels]
    replay_progress, _, frames = _run(env, seed, capture=steps)
    if not np.allclose(replay_progress, progress):
        raise RuntimeError(f"{env.task}: the scripted episode did not replay identically from seed {seed}")
    return [
        Shot(success_label if label == "success" else label, step, progress[step], frames[step])
        for label, step in zip(labels, steps)
    ]


def _font(size: int) -> ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


def _panel(frame: np.ndarray, lines: Sequence[str], width: int, font_size: int) -> Image.Image:
    """A frame centred on a white panel with caption lines below it."""
    font = _font(font_size)
    line_h = font_size + 4
    h, w = frame.shape[:2]
    panel = Image.new("RGB", (width, h + line_h * len(lines) + 6), _BACKGROUND)
    panel.paste(Image.fromarray(frame), ((width - w) // 2, 0))
    draw = ImageDraw.Draw(panel)
    for i, line in enumerate(lines):
        draw.text((width // 2, h + 3 + i * line_h), line, fill=_TEXT, font=font, anchor="ma")
    return panel


def _strip(panels: Sequence[Image.Image], title: str, font_size: int) -> Image.Image:
    title_h = font_size + 10
    width = sum(p.width for p in panels)
    height = max(p.height for p in panels) + title_h
    out = Image.new("RGB", (width, height), _BACKGROUND)
    ImageDraw.Draw(out).text((6, 4), title, fill=_TEXT, font=_font(font_size))
    x = 0
    for p in panels:
        out.paste(p, (x, title_h))
        x += p.width
    return out


def preview(task: str, out_png: str | Path, seed: int = 0, config: Optional[EnvConfig] = None) -> Path:
    """Run a scripted episode of ``task`` and write its start/middle/success/end strip to ``out_png``."""
    from rankrl.envs import make_env

    cfg = copy.deepcopy(config) if config is not None else EnvConfig()
    env = make_env(task, seed, cfg)
    cfg.task = env.task
    try:
        shots = scripted_shots(env, seed)
    finally:
        env.close()
    size = shots[0].frame.shape[1]
    width = max(size, _MIN_PANEL)
    font_size = max(11, min(18, width // 14))
    panels = [
        _panel(s.frame, [s.label, f"step {s.step}", f"progress {s.progress:.2f}"], width, font_size) for s in shots
    ]
    title = f"{cfg.task}  seed {seed}"
    if env.short_name != "cartpole":
        title += f"  camera {cfg.camera}  robot {cfg.robot}"
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    _strip(panels, title, font_size).save(out)
    return out


def task_gallery(
    out_png: str | Path,
    tasks: Sequence[str] = PAPER_TASKS,
    seed: int = 0,
    config: Optional[EnvConfig] = None,
) -> Path:
    """The README picture: each task's start (top row) and first success (bottom row), as the teacher sees them."""
    from rankrl.envs import make_env

    base = copy.deepcopy(config) if config is not None else EnvConfig()
    columns: list[list[Shot]] = []
    for task in tasks:
        env = make_env(task, seed, base)
        try:
            columns.append(scripted_shots(env, seed, labels=("start", "success")))
        finally:
            env.close()
    width = max(columns[0][0].frame.shape[1], _MIN_PANEL)
    font_size = max(11, min(18, width // 16))
    grid: list[Image.Image] = []
    for task, shots in zip(tasks, columns):
        cells = [
            _panel(s.frame, [f"{short_name(task)}: {s.label}, progress {s.progress:.2f}"], width, font_size)
            for s in shots
        ]
        column = Image.new("RGB", (width, sum(c.height for c in cells)), _BACKGROUND)
        y = 0
        for c in cells:
            column.paste(c, (0, y))
            y += c.height
        grid.append(column)
    out_image = Image.new("RGB", (sum(c.width for c in grid), max(c.height for c in grid)), _BACKGROUND)
    x = 0
    for column in grid:
        out_image.paste(column, (x, 0))
        x += column.width
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    out_image.save(out)
    return out


# --------------------------------------------------------------------------- CLI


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
    p.set_defaults(func=cmd_preview)
    return p


def cmd_preview(args: argparse.Namespace) -> int:
    """``rankrl preview``: validate the flags, write the strip, print where it went."""
    if args.image_size < 16:
        raise ConfigError("env.image_size", args.image_size, "an integer >= 16")
    cfg = EnvConfig(
        task=args.task,
        image_size=args.image_size,
        camera=args.camera,
        rotation=args.rotation,
        robot=args.robot,
    )
    out = preview(cfg.task, args.out, seed=args.seed, config=cfg)
    print(f"wrote {out}")
    return 0
