"""Environments whose rendered frames a teacher can judge: the 50 Meta-World v3 tasks and CartPole.

:func:`make_env` imports MuJoCo and Meta-World on first use, so importing this
package (configuration validation does) stays cheap.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Optional

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering unless the user chose a backend

from rankrl.task_names import CARTPOLE, list_tasks, resolve_task

if TYPE_CHECKING:
    from rankrl.config import EnvConfig
    from rankrl.envs.base import RankEnv

__all__ = ["make_env", "resolve_task", "list_tasks"]


def make_env(
    task: str, seed: int, config: Optional["EnvConfig"] = None, pool_seed: Optional[int] = None
) -> "RankEnv":
    """Build the environment of a task.

    Args:
        task: a short or full Meta-World name (``"drawer-open"``, ``"drawer-open-v3"``) or ``"cartpole"``.
        seed: seeds the initial-state generator and the action and observation spaces.
        config: the frame size, camera, rotation, robot visibility, horizon, initial states and
            render settings (default ``EnvConfig(task=task)``); ``config.task`` is ignored in
            favour of ``task``.
        pool_seed: seeds the ``mt1`` position pool (default ``seed``); give a run's training and
            evaluation environments the same one so that they share the 50 positions.

    Returns:
        A :class:`~rankrl.envs.metaworld.MetaWorldEnv` or a :class:`~rankrl.envs.cartpole.CartPoleEnv`.

    Raises:
        ConfigError: ``task`` names no task, or ``config`` holds a value only the task can judge
            (an unknown camera, a ``start_position`` of the wrong length).  The choices a whole
            configuration is checked for (``init_states``, ...) are trusted here, checked once by
            :func:`rankrl.validation.validate`.
    """
    full = resolve_task(task)
    if full == CARTPOLE:
        from rankrl.envs.cartpole import CartPoleEnv

        return CartPoleEnv(seed, config)
    from rankrl.envs.metaworld import MetaWorldEnv

    return MetaWorldEnv(full, seed, config, pool_seed=pool_seed)
