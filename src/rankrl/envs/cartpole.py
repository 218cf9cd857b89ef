"""A continuous-action CartPole with rendered frames: the paper's sanity check.

Dynamics, limits and the initial-state distribution are the classic ones
(Barto, Sutton and Anderson 1983, as in Gymnasium's ``CartPole-v1``); only the
action differs: a float in [-1, 1] scaled to a horizontal force of up to 10 N,
so SAC can drive it.

* **Termination.** The episode terminates (``terminated=True``) when the pole
  leans more than 12 degrees or the cart leaves the 2.4 m track, and truncates
  after ``max_episode_steps`` (500).
* **Reward** (the Oracle's ground truth): 1 for every step.
* **Success** = balanced for the whole episode: ``info["success"]`` is 1 on
  the last step of an episode that reached ``max_episode_steps`` without
  falling, 0 otherwise.
* **Progress** (what the simulated teacher ranks frames by, all visible in a
  frame): ``(1 - |angle| / 12 deg) * (1 - |x| / 2.4 m)``, in [0, 1].  It is 1
  for an upright pole on a centred cart and 0 when either limit is reached.
* **Frames** are drawn with Pillow: track, centre mark, cart, pole and axle;
  world up is image up.
"""

from __future__ import annotations

import math
from typing import Any, Optional

import gymnasium as gym
import numpy as np
from PIL import Image, ImageDraw

from rankrl.config import EnvConfig
from rankrl.envs.base import RankEnv

GRAVITY = 9.8
CART_MASS = 1.0
POLE_MASS = 0.1
POLE_HALF_LENGTH = 0.5
FORCE_MAX = 10.0
DT = 0.02
ANGLE_LIMIT = 12.0 * math.pi / 180.0
X_LIMIT = 2.4
INIT_RANGE = 0.05


def _dynamics(state: np.ndarray, force: float) -> np.ndarray:
    """One explicit-Euler step of the cart-pole equations of motion (state: x, x_dot, theta, theta_dot)."""
    x, x_dot, theta, theta_dot = state
    total_mass = CART_MASS + POLE_MASS
    pole_moment = POLE_MASS * POLE_HALF_LENGTH
    cos, sin = math.cos(theta), math.sin(theta)
    temp = (force + pole_moment * theta_dot**2 * sin) / total_mass
    theta_acc = (GRAVITY * sin - cos * temp) / (POLE_HALF_LENGTH * (4.0 / 3.0 - POLE_MASS * cos**2 / total_mass))
    x_acc = temp - pole_moment * theta_acc * cos / total_mass
    return np.array(
        [x + DT * x_dot, x_dot + DT * x_acc, theta + DT * theta_dot, theta_dot + DT * theta_acc], dtype=np.float64
    )


def _lqr_gain() -> np.ndarray:
    """State-feedback gain of an LQR controller for the upright linearisation (force = -K state)."""
    from scipy.linalg import solve_continuous_are

    total_mass = CART_MASS + POLE_MASS
    denom = POLE_HALF_LENGTH * (4.0 / 3.0 - POLE_MASS / total_mass)
    a_theta = GRAVITY / denom
    b_theta = -1.0 / (total_mass * denom)
    a_x = -POLE_MASS * POLE_HALF_LENGTH * a_theta / total_mass
    b_x = 1.0 / total_mass - POLE_MASS * POLE_HALF_LENGTH * b_theta / total_mass
    a = np.array([[0, 1, 0, 0], [0, 0, a_x, 0], [0, 0, 0, 1], [0, 0, a_theta, 0]], dtype=np.float64)
    b = np.array([[0], [b_x], [0], [b_theta]], dtype=np.float64)
    q = np.diag([1.0, 1.0, 10.0, 1.0])
    r = np.array([[0.1]])
    p = solve_continuous_are(a, b, q, r)
    return (np.linalg.solve(r, b.T @ p)).ravel()


class CartPoleEnv(RankEnv):
    """Continuous-action CartPole with RGB frames, progress and success (see the module docstring)."""

    reward_bound = 1.0

    def __init__(self, seed: int, config: Optional[EnvConfig] = None):
        cfg = config if config is not None else EnvConfig(task="cartpole")
        self.config = cfg
        self.task = "cartpole"
        self.short_name = "cartpole"
        self.max_episode_steps = int(cfg.max_episode_steps)
        self.image_size = int(cfg.image_size)
        high = np.array([2 * X_LIMIT, np.inf, 2 * ANGLE_LIMIT, np.inf], dtype=np.float32)
        self.observation_space = gym.spaces.Box(-high, high, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self._rng = np.random.default_rng(seed)
        self.action_space.seed(int(seed))
        self.observation_space.seed(int(seed))
        self._state = np.zeros(4, dtype=np.float64)
        self._steps = 0
        self._done = True
        self._gain: Optional[np.ndarray] = None

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._state = self._rng.uniform(-INIT_RANGE, INIT_RANGE, size=4)
        self._steps = 0
        self._done = False
        return self._state.astype(np.float32), {"success": 0.0, "progress": self.progress()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError("cartpole: call reset() before step() (and after each finished episode)")
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        self._state = _dynamics(self._state, FORCE_MAX * a)
        self._steps += 1
        x, _, theta, _ = self._state
        terminated = bool(abs(x) > X_LIMIT or abs(theta) > ANGLE_LIMIT)
        truncated = (not terminated) and self._steps >= self.max_episode_steps
        self._done = terminated or truncated
        info = {"success": float(truncated), "progress": self.progress()}
        return self._state.astype(np.float32), 1.0, terminated, truncated, info

    def progress(self) -> float:
        x, _, theta, _ = self._state
        upright = max(0.0, 1.0 - abs(theta) / ANGLE_LIMIT)
        centred = max(0.0, 1.0 - abs(x) / X_LIMIT)
        return float(upright * centred)

    def scripted_action(self, obs: np.ndarray) -> np.ndarray:
        """LQR balancer: force = -K state, as an action in [-1, 1]."""
        if self._gain is None:
            self._gain = _lqr_gain()
        force = -float(self._gain @ np.asarray(obs, dtype=np.float64))
        return np.array([np.clip(force / FORCE_MAX, -1.0, 1.0)], dtype=np.float32)

    def render_frame(self) -> np.ndarray:
        return draw_cartpole(self._state, self.image_size)

    def close(self) -> None:
        pass


def draw_cartpole(state: np.ndarray, size: int) -> np.ndarray:
    """Draw a cart-pole state as an upright uint8 RGB frame [size, size, 3]."""
    image = Image.new("RGB", (size, size), (245, 245, 240))
    draw = ImageDraw.Draw(image)
    scale = size / (2 * X_LIMIT * 1.1)  # pixels per metre; the whole track fits
    track_y = size * 0.7
    x = float(state[0])
    theta = float(state[2])
    cx = size / 2 + x * scale
    draw.line([(size / 2 - X_LIMIT * scale, track_y), (size / 2 + X_LIMIT * scale, track_y)], fill=(90, 90, 90),
              width=max(1, size // 150))  # fmt: skip
    draw.line([(size / 2, track_y - size * 0.02), (size / 2, track_y + size * 0.04)], fill=(200, 60, 60),
              width=max(1, size // 150))  # fmt: skip
    cart_w, cart_h = 0.5 * scale, 0.3 * scale
    draw.rectangle([cx - cart_w / 2, track_y - cart_h, cx + cart_w / 2, track_y], fill=(40, 70, 140))
    axle = (cx, track_y - cart_h)
    pole_len = 2 * POLE_HALF_LENGTH * scale
    half_w = max(1.0, 0.06 * scale)
    # Positive theta leans the pole towards +x (to the right in the frame).
    tip = (axle[0] + pole_len * math.sin(theta), axle[1] - pole_len * math.cos(theta))
    nx, ny = half_w * math.cos(theta), half_w * math.sin(theta)
    draw.polygon(
        [
            (axle[0] - nx, axle[1] - ny),
            (axle[0] + nx, axle[1] + ny),
            (tip[0] + nx, tip[1] + ny),
            (tip[0] - nx, tip[1] - ny),
        ],
        fill=(205, 150, 80),
    )
    r = max(1.0, 0.06 * scale)
    draw.ellipse([axle[0] - r, axle[1] - r, axle[0] + r, axle[1] + r], fill=(30, 30, 30))
    return np.asarray(image, dtype=np.uint8)
