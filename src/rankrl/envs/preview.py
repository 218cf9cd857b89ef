"""Preview strips of scripted episodes (``rankrl preview``: check the camera before spending money on a VLM).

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

:func:`init_states_preview` shows instead the first frames of a few resets
under one ``env.init_states`` mode (``rankrl preview --init-states MODE``), to
see where the episodes start.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from rankrl.config import EnvConfig, check_env
from rankrl.task_names import PAPER_TASKS, resolve_task, short_name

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
    """Frames of a scripted episode of ``env`` at the steps named by ``labels`` (see the module docstring).

    Args:
        env: the environment (rendered at each shot).
        seed: the scripted episode's reset seed.
        labels: which shots, of ``start``, ``middle``, ``success``, ``end``.
    """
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


def _grid(panels: Sequence[Image.Image], title: str, font_size: int, columns: Optional[int] = None) -> Image.Image:
    """Panels in rows of ``columns`` (default: one row) under a title line."""
    columns = columns or len(panels)
    rows = [panels[i : i + columns] for i in range(0, len(panels), columns)]
    title_h = font_size + 10
    row_h = [max(p.height for p in row) for row in rows]
    width = max(sum(p.width for p in row) for row in rows)
    out = Image.new("RGB", (width, title_h + sum(row_h)), _BACKGROUND)
    ImageDraw.Draw(out).text((6, 4), title, fill=_TEXT, font=_font(font_size))
    y = title_h
    for row, h in zip(rows, row_h):
        x = 0
        for p in row:
            out.paste(p, (x, y))
            x += p.width
        y += h
    return out


def preview(task: str, out_png: str | Path, seed: int = 0, config: Optional[EnvConfig] = None) -> Path:
    """Run a scripted episode of ``task`` and write its start/middle/success/end strip to ``out_png``.

    Args:
        task: the task.
        out_png: the strip to write.
        seed: the episode's seed.
        config: rendering settings (default ``EnvConfig()``).
    """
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
    _grid(panels, title, font_size).save(out)
    return out


def task_gallery(
    out_png: str | Path,
    tasks: Sequence[str] = PAPER_TASKS,
    seed: int = 0,
    config: Optional[EnvConfig] = None,
) -> Path:
    """The README picture: each task's start (top row) and first success (bottom row), as the teacher sees them.

    Args:
        out_png: the picture to write.
        tasks: the tasks, one column each.
        seed: the episodes' seed.
        config: rendering settings (default ``EnvConfig()``).
    """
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


def reset_shots(env: Any, resets: int, seed: int) -> list[Shot]:
    """The first frame of ``resets`` episodes of ``env``, reset with seeds ``seed, seed + 1, ...``.

    Args:
        env: a :class:`~rankrl.envs.base.RankEnv`.
        resets: how many episodes to start.
        seed: the first reset's seed.

    Returns:
        One shot per reset (step 0), labelled ``reset <i>``.
    """
    shots = []
    for i in range(resets):
        _, info = env.reset(seed=seed + i)
        shots.append(Shot(f"reset {i}", 0, float(info["progress"]), env.render_frame()))
    return shots


def init_states_preview(
    task: str,
    out_png: str | Path,
    mode: str,
    resets: int = 8,
    seed: int = 0,
    config: Optional[EnvConfig] = None,
) -> Path:
    """Write a grid of the first frames of ``resets`` episodes of ``task`` under one initial-state mode.

    Args:
        task: a short or full Meta-World name, or ``cartpole``.
        out_png: the PNG file to write (its directory is created).
        mode: ``env.init_states``: ``random``, ``mt1`` or ``fixed``.
        resets: how many episodes to start (four to a row).
        seed: the environment's seed and the first reset's.
        config: the camera, frame size and robot visibility (``init_states`` is set to ``mode``).

    Returns:
        The path written.

    Raises:
        ConfigError: ``task`` names no task, or ``mode`` is not an initial-state mode of it
            (CartPole has only ``random``).
    """
    from rankrl.envs import make_env

    cfg = dataclasses.replace(config if config is not None else EnvConfig(), task=resolve_task(task), init_states=mode)
    check_env(cfg)
    env = make_env(cfg.task, seed, cfg)
    try:
        shots = reset_shots(env, resets, seed)
    finally:
        env.close()
    width = max(shots[0].frame.shape[1], _MIN_PANEL)
    font_size = max(11, min(18, width // 14))
    panels = [_panel(s.frame, [s.label, f"progress {s.progress:.2f}"], width, font_size) for s in shots]
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    _grid(panels, f"{cfg.task}  init states {mode}  seed {seed}", font_size, columns=4).save(out)
    return out
