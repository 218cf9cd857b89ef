"""Meta-World v3 tasks as rankrl environments (:class:`MetaWorldEnv`).

Meta-World environments are built directly from their classes rather than
through ``gym.make("Meta-World/MT1")``:

* **Initial states** (``EnvConfig.init_states``).  ``random``: every reset
  draws a fresh object/goal position from the task's randomisation range with
  the env's own seeded generator (Meta-World's ``seeded_rand_vec`` mode, as in
  PEBBLE/BPref).  ``mt1``: every reset picks one of the 50 positions that
  Meta-World's MT1 benchmark pre-draws with the pool seed.  ``fixed``: one
  position and hand start per task (:data:`rankrl.envs.tasks.FIXED_STARTS`).
  ``reset(seed=s)`` reseeds the generator, so the same seed gives the same
  initial state (Meta-World itself ignores ``reset(seed=)``).
* **Observations** include the goal position (Meta-World's multi-task
  convention), because the scripted policies and a state-based SAC need it.
* **Horizon.** Episodes truncate after ``EnvConfig.max_episode_steps`` (500);
  Meta-World environments never terminate.
"""

from __future__ import annotations

import warnings
from typing import Any, Optional

import gymnasium as gym
import numpy as np

from rankrl.config import EnvConfig
from rankrl.envs.base import RankEnv
from rankrl.envs.tasks import (
    CAMERA_PRESETS,
    FIXED_STARTS,
    GOAL_MARKER_TASKS,
    FixedStart,
    FreeCamera,
    generic_camera,
    make_progress,
)
from rankrl.task_names import CARTPOLE
from rankrl.task_names import short_name as _short_name

_CAMERA_SEED = 12345
_CAMERA_RESETS = 4
_GENERIC_CAMERAS: dict[str, FreeCamera] = {}
_MT1_POOLS: dict[tuple[str, int], np.ndarray] = {}


def _reset_with_forward(env: Any) -> np.ndarray:
    """Reset a Meta-World env and return its first observation, recomputed after ``mj_forward``.

    A few tasks (window-open/close, dial-turn) move joints or bodies in
    ``reset_model`` without a forward pass, so Meta-World's reset observation,
    the first rendered frame and the reset distances would show stale positions.
    """
    import mujoco

    env.reset()
    mujoco.mj_forward(env.model, env.data)
    current = env._get_curr_obs_combined_no_goal()
    env._prev_obs = current.copy()  # Meta-World's frame stacking: the first observation repeats itself
    return np.concatenate([current, current, env._get_pos_goal()]).astype(np.float64)


def generic_camera_for(env: Any, task: str) -> FreeCamera:
    """The generic object-focused camera of ``task``, derived from a few seeded resets of ``env``.

    The view is the same for every seed and episode (frames from different
    episodes are compared in one query, so they must share a viewpoint); it
    is computed once per task and process.  Re-seed ``env`` afterwards.
    """
    if task not in _GENERIC_CAMERAS:
        env.seed(_CAMERA_SEED)
        objects, goals = [], []
        for _ in range(_CAMERA_RESETS):
            obs = _reset_with_forward(env)
            objects.append(np.asarray(obs[4:7], dtype=np.float64))
            goals.append(np.asarray(env._target_pos, dtype=np.float64))
        _GENERIC_CAMERAS[task] = generic_camera(np.stack(objects), np.stack(goals))
    return _GENERIC_CAMERAS[task]


def mt1_positions(task: str, seed: int) -> np.ndarray:
    """The 50 reset vectors Meta-World's ``MT1(task, seed)`` benchmark draws ([50, D]), cached per process."""
    key = (task, int(seed))
    if key not in _MT1_POOLS:
        import pickle

        import metaworld

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            benchmark = metaworld.MT1(task, seed=int(seed))
        _MT1_POOLS[key] = np.stack([pickle.loads(t.data)["rand_vec"] for t in benchmark.train_tasks])
    return _MT1_POOLS[key]


def fixed_position(task: str, env: Any, position: Optional[tuple] = None) -> tuple[float, ...]:
    """The fixed object position of ``task`` (Meta-World's reset vector): its :data:`FIXED_STARTS`
    entry, or the middle of the task's randomisation range, with ``position`` overriding.

    Raises:
        ConfigError: ``position`` does not have the length of the task's reset vector.
    """
    from rankrl.errors import ConfigError

    space = env._random_reset_space
    entry = FIXED_STARTS.get(_short_name(task))
    default = entry.position if entry is not None else tuple(float(v) for v in (space.low + space.high) / 2)
    position = tuple(position) if position is not None else default
    if len(position) != space.low.size:
        raise ConfigError(
            "env.start_position", position,
            f"{space.low.size} numbers for {_short_name(task)} (its reset range is {space.low.tolist()} to {space.high.tolist()})",
        )
    return tuple(float(v) for v in position)


def hand_start(task: str, hand_init: str, hand: Optional[tuple] = None) -> Optional[tuple[float, float, float]]:
    """Where the hand of ``task`` starts: ``hand`` if given, else RL-VLM-F's start for ``hand_init =
    "rl-vlm-f"`` where its task file has one; None keeps Meta-World's own start."""
    if hand is not None:
        return tuple(float(v) for v in hand)  # type: ignore[return-value]
    entry = FIXED_STARTS.get(_short_name(task))
    if hand_init == "rl-vlm-f" and entry is not None and entry.hand is not None:
        return entry.hand
    return None


class MetaWorldEnv(RankEnv):
    """One Meta-World v3 task with rankrl's camera, robot visibility, progress and seeding."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 80}  # 5 substeps of 2.5 ms per step

    reward_bound = 10.0
    """Meta-World's dense rewards lie in [0, 10]."""

    def __init__(self, task: str, seed: int, config: Optional[EnvConfig] = None, pool_seed: Optional[int] = None):
        """``task`` is a full name (:func:`make_env` resolves it).  ``pool_seed`` seeds the ``mt1``
        position pool (default ``seed``); give a run's training and evaluation envs the same pool
        seed so that they share the 50 positions."""
        from metaworld.env_dict import ALL_V3_ENVIRONMENTS

        from rankrl.envs.render import FrameRenderer, camera_id, camera_up_points_down, set_robot_visibility

        cfg = config if config is not None else EnvConfig(task=task)
        self.config = cfg
        self.task = task
        if self.task == CARTPOLE:
            raise ValueError("MetaWorldEnv is for Meta-World tasks; make_env('cartpole', ...) builds CartPole")
        self.short_name = _short_name(self.task)
        self.max_episode_steps = int(cfg.max_episode_steps)

        env = ALL_V3_ENVIRONMENTS[self.task]()
        # A task without set_task(): fresh seeded positions on every reset, goal in the observation.
        env._set_task_called = True
        env._freeze_rand_vec = False
        env.seeded_rand_vec = True
        env._partially_observable = False
        env.__dict__.pop("sawyer_observation_space", None)  # cached for the partially observable case
        env.max_path_length = self.max_episode_steps
        self._env = env

        space = env.sawyer_observation_space
        self.observation_space = gym.spaces.Box(
            space.low.astype(np.float32), space.high.astype(np.float32), dtype=np.float32
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)

        rotation = 0
        if cfg.camera == "task":
            camera: FreeCamera | int = CAMERA_PRESETS.get(self.short_name) or generic_camera_for(env, self.task)
        else:
            camera = camera_id(env.model, cfg.camera)
            if camera_up_points_down(env.model, env.data, camera):
                rotation = int(cfg.rotation)
        self.camera = camera
        self.rotation = rotation
        set_robot_visibility(env.model, cfg.robot)
        self._renderer = FrameRenderer(
            env.model,
            env.data,
            cfg.image_size,
            cfg.image_size,
            camera,
            rotation=rotation,
            fast=cfg.fast_render,
            visible_sites=("goal",) if self.short_name in GOAL_MARKER_TASKS else (),
        )
        self.init_states = cfg.init_states
        self._pool: Optional[np.ndarray] = None
        self.hand = hand_start(self.task, cfg.hand_init, cfg.hand_start)
        """The hand's start (x, y, z), or None for Meta-World's own."""
        if self.hand is not None:
            env.hand_init_pos = np.asarray(self.hand, dtype=np.float32)
        self.start: Optional[FixedStart] = None
        if cfg.init_states == "fixed":
            self.start = FixedStart(fixed_position(self.task, env, cfg.start_position), self.hand)
            env._freeze_rand_vec = True
            env._last_rand_vec = np.asarray(self.start.position, dtype=np.float64)
        elif cfg.init_states == "mt1":
            self._pool = mt1_positions(self.task, seed if pool_seed is None else pool_seed)
            env._freeze_rand_vec = True
        self._progress_fn = make_progress(self.task)
        self._progress = 0.0
        self._policy: Any = None
        self._needs_reset = True
        self._seed(seed)

    # ------------------------------------------------------------------ gymnasium API

    def _seed(self, seed: int) -> None:
        self._env.seed(int(seed))
        self.action_space.seed(int(seed))
        self.observation_space.seed(int(seed))

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode.  ``seed`` reseeds the initial-state generator (same seed, same state)."""
        if seed is not None:
            self._env.seed(int(seed))
        if self._pool is not None:
            self._env._last_rand_vec = self._pool[int(self._env.np_random.integers(len(self._pool)))]
        obs = _reset_with_forward(self._env)
        self._progress = self._progress_fn.reset(self._env, obs)
        self._needs_reset = False
        return obs.astype(np.float32), {"success": 0.0, "progress": self._progress}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError(f"{self.task}: call reset() before step() (and after each truncated episode)")
        action = np.clip(np.asarray(action, dtype=np.float32).reshape(4), -1.0, 1.0)
        obs, reward, _, truncated, info = self._env.step(action)
        self._progress = self._progress_fn(self._env, info)
        info = dict(info)
        info["success"] = float(info["success"])
        info["progress"] = self._progress
        self._needs_reset = bool(truncated)
        return obs.astype(np.float32), float(reward), False, bool(truncated), info

    # ------------------------------------------------------------------ rankrl API

    def render_frame(self) -> np.ndarray:
        if self._renderer is None:
            raise RuntimeError(f"{self.task}: render_frame() after close()")
        return self._renderer.render()

    def progress(self) -> float:
        return self._progress

    def scripted_action(self, obs: np.ndarray) -> np.ndarray:
        if self._policy is None:
            from metaworld.policies import ENV_POLICY_MAP

            self._policy = ENV_POLICY_MAP[self.task]()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "Constant(s) may be too high": the env clips anyway
            action = self._policy.get_action(np.asarray(obs, dtype=np.float64))
        return np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)

    @property
    def unwrapped_env(self) -> Any:
        """The underlying Meta-World environment (its ``model`` and ``data``)."""
        return self._env

    def close(self) -> None:
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None
        if getattr(self, "_env", None) is not None:
            self._env.close()
            self._env = None
