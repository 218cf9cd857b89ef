"""Task names: the 50 Meta-World v3 tasks and CartPole, resolution and short names.

Names only (no MuJoCo or Meta-World import), so configuration validation can
resolve a task.  A run resolves its task once, in :func:`rankrl.validation.validate`;
everything after that receives the full name (``drawer-open-v3``).
"""

from __future__ import annotations

import re

from rankrl.errors import ConfigError

# The 50 Meta-World v3 tasks in metaworld 3.1.1's order (tests check this against metaworld.env_dict).
TASKS: tuple[str, ...] = (
    "assembly", "basketball", "bin-picking", "box-close", "button-press-topdown",
    "button-press-topdown-wall", "button-press", "button-press-wall", "coffee-button", "coffee-pull",
    "coffee-push", "dial-turn", "disassemble", "door-close", "door-lock",
    "door-open", "door-unlock", "hand-insert", "drawer-close", "drawer-open",
    "faucet-open", "faucet-close", "hammer", "handle-press-side", "handle-press",
    "handle-pull-side", "handle-pull", "lever-pull", "pick-place-wall", "pick-out-of-hole",
    "pick-place", "plate-slide", "plate-slide-side", "plate-slide-back", "plate-slide-back-side",
    "peg-insert-side", "peg-unplug-side", "soccer", "stick-push", "stick-pull",
    "push", "push-wall", "push-back", "reach", "reach-wall",
    "shelf-place", "sweep-into", "sweep", "window-open", "window-close",
)  # fmt: skip
CARTPOLE = "cartpole"
PAPER_TASKS: tuple[str, ...] = ("drawer-open", "door-close", "button-press")


def list_tasks() -> list[str]:
    """The 50 short Meta-World names, then ``"cartpole"``."""
    return [*TASKS, CARTPOLE]


def resolve_task(name: str) -> str:
    """Map a short (``drawer-open``) or full (``drawer-open-v3``) name to the full name.

    ``"cartpole"`` maps to itself.  Anything else raises :class:`ConfigError`
    listing the valid short names.
    """
    if isinstance(name, str):
        key = name.strip().lower()
        if key == CARTPOLE:
            return CARTPOLE
        short = key.removesuffix("-v3")
        if short in TASKS:
            return f"{short}-v3"
    raise ConfigError("env.task", name, f"one of {list_tasks()} (optionally with the suffix -v3)")


def short_name(task: str) -> str:
    """``drawer-open-v3`` -> ``drawer-open``; ``cartpole`` -> ``cartpole``.

    It only drops a version suffix and does not check the name: names from
    prompt files and old run directories go through it too.
    """
    return re.sub(r"-v\d+$", "", task.strip().lower())
