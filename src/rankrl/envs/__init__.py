"""Environments whose rendered frames a teacher can judge: the 50 Meta-World v3 tasks and CartPole.

``make_env`` imports MuJoCo and Meta-World on first use, so importing this
package (configuration validation does) stays cheap.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Optional

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering unless the user chose a backend

from rankrl.task_names import list_tasks, resolve_task

if TYPE_CHECKING:
    from rankrl.config import EnvConfig
    from rankrl.envs.metaworld import RankEnv

__all__ = ["make_env", "resolve_task", "list_tasks"]


def make_env(
    task: str, seed: int, config: Optional["EnvConfig"] = None, pool_seed: Optional[int] = None
) -> "RankEnv":
    """Build ``task`` (short or full Meta-World name, or ``cartpole``); see :func:`rankrl.envs.metaworld.make_env`."""
    from rankrl.envs.metaworld import make_env as _make_env

    return _make_env(task, seed, config, pool_seed=pool_seed)
