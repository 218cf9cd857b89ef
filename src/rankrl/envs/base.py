"""The environment contract every rankrl task follows (:class:`RankEnv`).

Meta-World tasks (:mod:`rankrl.envs.metaworld`) and CartPole
(:mod:`rankrl.envs.cartpole`) both derive from it; :func:`rankrl.envs.make_env`
picks one by task name.
"""

from __future__ import annotations

import abc

import gymnasium as gym
import numpy as np


class RankEnv(gym.Env, abc.ABC):
    """A Gymnasium environment with what rankrl needs on top (docs/architecture.md, section envs).

    On top of ``reset``/``step``/``close`` it gives a rendered frame for the
    teacher (:meth:`render_frame`, called only when a frame is needed, never
    inside ``step``), the ground-truth progress of the current state
    (:meth:`progress`, also in ``info["progress"]``) and a scripted policy
    (:meth:`scripted_action`) for previews and tests.

    Attributes:
        task: the full task name (``"drawer-open-v3"``, ``"cartpole"``).
        short_name: the task name without the ``-v3`` suffix.
        max_episode_steps: episodes truncate after this many steps.
        reward_bound: the largest ``|reward|`` one step can earn.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    render_mode = "rgb_array"
    task: str
    short_name: str
    max_episode_steps: int
    reward_bound: float
    """The largest |reward| a step can earn (``loop.reward_scale = "bound"`` divides by it)."""

    @abc.abstractmethod
    def render_frame(self) -> np.ndarray:
        """Render the current state.

        Returns:
            An upright uint8 RGB frame ``[H, W, 3]``.

        Raises:
            RuntimeError: the environment was closed.
        """

    @abc.abstractmethod
    def progress(self) -> float:
        """Ground-truth task progress of the current state.

        Returns:
            A float in [0, 1] (what the simulated teacher ranks frames by).
        """

    @abc.abstractmethod
    def scripted_action(self, obs: np.ndarray) -> np.ndarray:
        """A scripted controller's action (Meta-World's expert policies; a balancer for CartPole).

        Args:
            obs: the current observation.

        Returns:
            An action inside ``action_space``.
        """

    def render(self) -> np.ndarray:
        """Gymnasium's ``render`` (``rgb_array`` mode): the same frame as :meth:`render_frame`."""
        return self.render_frame()
