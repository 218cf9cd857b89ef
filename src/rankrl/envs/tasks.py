"""Camera presets, fixed starts and ground-truth progress signals of the tasks.

The task names themselves live in :mod:`rankrl.task_names` (re-exported here).
This module imports no MuJoCo or Meta-World: the progress functions receive the
raw Meta-World environment and read its ``model``/``data``.

Progress is the ground truth the simulated teacher ranks by and the label
audit compares against.  It is always a float in [0, 1]:

* ``drawer-open``: how far the drawer is pulled out, ``-qpos(goal_slidey)``,
  over the env's ``maxDist`` (0.2 m).  Success (handle within 3 cm of the
  goal) happens near 0.82.
* ``door-close``: how far the door has swung shut.  ``qpos(doorjoint)`` is
  -pi/2 with the door open (reset) and 0 with it shut, so progress is
  ``1 + qpos / (pi/2)``.  Success happens near 0.89.
* ``button-press``: button depression ``-qpos(btnbox_joint)`` over the
  env's ``maxDist`` (0.0935 m).  Success happens near 0.79.
* every other task: ``1 - obj_to_target / obj_to_target_at_reset``, where
  ``obj_to_target`` is Meta-World's own distance of the task (object to goal,
  or hand to goal for the reach tasks).

The nominal joint ranges are exceeded in practice, so every value is clipped.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from rankrl.task_names import CARTPOLE, short_name

# --------------------------------------------------------------------------- cameras


@dataclass(frozen=True)
class FreeCamera:
    """A MuJoCo free camera: it looks at ``lookat`` from ``distance`` metres.

    ``azimuth`` and ``elevation`` are in degrees (MuJoCo's convention:
    azimuth 90 looks along +y, away from the robot base; negative elevation
    looks down).  Free cameras keep world +z up in the image.
    """

    lookat: tuple[float, float, float]
    distance: float
    azimuth: float
    elevation: float


# Tuned by eye for the paper tasks (docs/environments.md, "Cameras"): the whole
# drawer / door / button box stays in view from start to success at every seed.
CAMERA_PRESETS: dict[str, FreeCamera] = {
    "drawer-open": FreeCamera((0.0, 0.72, 0.08), 0.75, 135.0, -30.0),
    "door-close": FreeCamera((0.0, 0.75, 0.15), 1.05, 110.0, -40.0),
    "button-press": FreeCamera((0.0, 0.78, 0.12), 0.60, 135.0, -20.0),
}

# Tasks whose goal is a point in free space with nothing physical to show it:
# their goal marker (the site named "goal") stays visible, every other site is hidden.
GOAL_MARKER_TASKS: frozenset[str] = frozenset(
    {"reach", "reach-wall", "push", "push-wall", "push-back", "pick-place", "pick-place-wall", "pick-out-of-hole"}
)

GENERIC_AZIMUTH = 135.0
GENERIC_ELEVATION = -35.0
_DISTANCE_PER_SPAN = 1.25  # MuJoCo's 45 degree fovy needs ~1.2 m of distance per metre in view


def generic_camera(object_positions: np.ndarray, goal_positions: np.ndarray) -> FreeCamera:
    """An object-focused view from object and goal positions at reset (arrays [N, 3]).

    It looks at the middle of all the points from the robot's side of the
    table, far enough back to keep both the object and its goal in view
    (MuJoCo's default 45 degree field of view needs about 1.2 m of distance
    per metre of span, plus a fixed margin for the objects' own size).
    """
    points = np.concatenate([np.atleast_2d(object_positions), np.atleast_2d(goal_positions)], axis=0)
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2.0
    span = float(np.linalg.norm(hi - lo))
    lookat = (float(centre[0]), float(centre[1]), float(max(centre[2], 0.0) + 0.03))
    distance = float(np.clip(0.35 + _DISTANCE_PER_SPAN * span, 0.65, 1.4))
    return FreeCamera(lookat, distance, GENERIC_AZIMUTH, GENERIC_ELEVATION)


# --------------------------------------------------------------------------- fixed starts


@dataclass(frozen=True)
class FixedStart:
    """One task's fixed initial state: Meta-World's reset vector and, optionally, the hand's start.

    ``position`` is what Meta-World's ``_get_state_rand_vec`` would return: the
    object position, for some tasks followed by the goal.  ``hand`` None keeps
    Meta-World's own hand start.
    """

    position: tuple[float, ...]
    hand: tuple[float, float, float] | None = None


# RL-VLM-F's edited Meta-World task files pin the object and move the hand next to it
# (docs/environments.md, "Initial states"); the hand is used under env.hand_init = "rl-vlm-f",
# the object under env.init_states = "fixed".  RL-VLM-F does not pin Door Close: its door is
# drawn at every reset.  Door Close's fixed door is rankrl's own choice, the low corner of
# Meta-World's range (Door Open's pinned door), with Meta-World's hand start.
FIXED_STARTS: dict[str, FixedStart] = {
    "drawer-open": FixedStart((0.0, 0.9, 0.0), (0.0, 0.75, 0.15)),
    "button-press": FixedStart((0.0, 0.875, 0.115), (-0.025, 0.57, 0.2)),
    "door-open": FixedStart((0.0, 0.85, 0.15), (0.24, 0.6, 0.25)),
    "door-close": FixedStart((0.0, 0.85, 0.15)),
}


# --------------------------------------------------------------------------- progress


def _clip01(value: float) -> float:
    return min(max(float(value), 0.0), 1.0) + 0.0  # "+ 0.0" turns -0.0 into 0.0


class Progress(abc.ABC):
    """Ground-truth task progress in [0, 1] for one Meta-World environment.

    Call :meth:`reset` after every environment reset, then :meth:`__call__`
    after each step with Meta-World's ``info`` (``None`` right after reset).
    """

    def reset(self, env: Any, obs: np.ndarray) -> float:
        """Record what the signal needs from the reset state; return the progress there."""
        return self(env, None)

    @abc.abstractmethod
    def __call__(self, env: Any, info: dict[str, Any] | None) -> float:
        """Progress in [0, 1] of the current state."""


class JointProgress(Progress):
    """Normalised position of one joint between ``start`` (progress 0) and ``end`` (progress 1)."""

    def __init__(self, joint: str, start: float | Callable[[Any], float], end: float | Callable[[Any], float]):
        self.joint = joint
        self._start, self._end = start, end
        self._adr: int | None = None
        self._a = 0.0
        self._b = 1.0

    def reset(self, env: Any, obs: np.ndarray) -> float:
        if self._adr is None:
            self._adr = int(env.model.joint(self.joint).qposadr[0])
        self._a = float(self._start(env) if callable(self._start) else self._start)
        self._b = float(self._end(env) if callable(self._end) else self._end)
        return self(env, None)

    def __call__(self, env: Any, info: dict[str, Any] | None) -> float:
        assert self._adr is not None, "call reset() first"
        value = (float(env.data.qpos[self._adr]) - self._a) / (self._b - self._a)
        return _clip01(value)


class DistanceProgress(Progress):
    """Generic signal: ``1 - obj_to_target / obj_to_target_at_reset``."""

    def __init__(self) -> None:
        self._initial = 1.0
        self._current = 0.0

    def reset(self, env: Any, obs: np.ndarray) -> float:
        self._initial = max(_obj_to_target_now(env, obs), 1e-6)
        self._current = 0.0
        return 0.0

    def __call__(self, env: Any, info: dict[str, Any] | None) -> float:
        if info is not None:
            self._current = _clip01(1.0 - float(info["obj_to_target"]) / self._initial)
        return self._current


def _obj_to_target_now(env: Any, obs: np.ndarray) -> float:
    """Meta-World's ``obj_to_target`` for the current state, without side effects.

    ``evaluate_state`` caches a few values on the env the first time it runs
    in an episode (bin-picking's initial distance, for one); the attribute
    dict is restored so the episode's rewards stay exactly Meta-World's.
    """
    saved = dict(env.__dict__)
    try:
        _, info = env.evaluate_state(np.asarray(obs, dtype=np.float64), np.zeros(4, dtype=np.float32))
    finally:
        env.__dict__.clear()
        env.__dict__.update(saved)
    return float(info["obj_to_target"])


def _hand_closeness_to_button(states: np.ndarray) -> np.ndarray:
    """Minus the hand's distance to the button cap (observation[0:3] and [4:7] in Button Press)."""
    states = np.asarray(states, dtype=np.float64)
    return -np.linalg.norm(states[:, 0:3] - states[:, 4:7], axis=1)


def prompt_cue(task: str) -> Callable[[np.ndarray], np.ndarray] | None:
    """The ground truth of the rule a task's prompt gives for frames of equal progress, or None.

    Only Button Press's prompt names one: "Only when shaft lengths are visually
    tied, prefer the white-and-cyan fingertips closer to, aligned with, and
    pushing the red cap."  The returned function maps states [N, D] (the state
    after each step, as stored with the frame) to scores [N], higher is better.
    The simulated teacher uses it to stand in for a VLM that follows the prompt.
    """
    return _hand_closeness_to_button if short_name(task) == "button-press" else None


TASK_PROGRESS: dict[str, Callable[[], Progress]] = {
    "drawer-open": lambda: JointProgress("goal_slidey", 0.0, lambda env: -float(env.maxDist)),
    "door-close": lambda: JointProgress("doorjoint", -math.pi / 2, 0.0),
    "button-press": lambda: JointProgress("btnbox_joint", 0.0, lambda env: -float(env.maxDist)),
}
"""Meta-World tasks whose progress is the position of one joint; every other task uses
:class:`DistanceProgress` (Meta-World's own object-to-target distance)."""


def make_progress(task: str) -> Progress:
    """The progress signal of a Meta-World task (short or full name): :data:`TASK_PROGRESS` or the distance."""
    name = short_name(task)
    if name == CARTPOLE:
        raise ValueError("cartpole computes its own progress (rankrl.envs.cartpole)")
    return TASK_PROGRESS.get(name, DistanceProgress)()
