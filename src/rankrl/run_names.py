"""The names of configurations and runs, built in one place.

A configuration's key (``pl-k4-m4``, ``bt-pairwise-m4``, ``oracle``,
``pl-k3-m1-state-diverse``) names what a method was run with; the axes a method
lacks are left out (K for the pairwise methods; K, M and the sampling for the
Oracle), so one key stands for one configuration.  A run's default directory, a
sweep's run ids, a report's configuration column and its comparisons all use it.
"""

from __future__ import annotations

import re
from typing import Optional

from rankrl.config import TrainConfig
from rankrl.errors import ConfigError
from rankrl.feedback.sampling import SAMPLINGS
from rankrl.methods import METHOD_SPECS, METHODS, method_spec
from rankrl.task_names import short_name


def config_key(method: str, k: Optional[int], m: Optional[int], sampling: str = "uniform") -> str:
    """The configuration part of a run's name: ``pl-k4-m4``, ``bt-pairwise-m4``, ``oracle``, ``pl-k3-m1-state-diverse``.

    Args:
        method: a key of :data:`rankrl.methods.METHOD_SPECS`.
        k: frames per query (kept for the listwise methods only).
        m: queries per feedback iteration (kept for the methods that ask a teacher).
        sampling: the query sampling (named unless ``uniform``, for the methods that ask a teacher).
    """
    parts = [method]
    spec = method_spec(method)
    if spec.listwise and k is not None:
        parts.append(f"k{k}")
    if spec.uses_teacher:
        if m is not None:
            parts.append(f"m{m}")
        if sampling != "uniform":
            parts.append(sampling)
    return "-".join(parts)


def run_key(cfg: TrainConfig) -> str:
    """:func:`config_key` of a run's configuration."""
    lp = cfg.loop
    return config_key(lp.method, lp.k, lp.m, lp.sampling)


def run_name(cfg: TrainConfig) -> str:
    """A run's name: task, configuration key and seed, ``door-close-pl-k4-m8-s0`` or ``door-close-oracle-s0``."""
    return f"{short_name(cfg.env.task)}-{run_key(cfg)}-s{cfg.loop.seed}"


def listwise_methods() -> list[str]:
    """The methods with a K axis, for error messages."""
    return [m for m, spec in METHOD_SPECS.items() if spec.listwise]


def parse_config_key(key: str) -> tuple[str, Optional[int], Optional[int], str]:
    """Inverse of :func:`config_key`: ``"pl-k3-m1-state-diverse"`` -> ``("pl", 3, 1, "state-diverse")``."""
    method = next((m for m in sorted(METHODS, key=len, reverse=True) if key == m or key.startswith(m + "-")), None)
    if method is None:
        raise ConfigError("configuration", key, f"a key starting with one of {list(METHODS)}, e.g. 'pl-k4-m4'")
    rest = key[len(method) + 1 :]
    k = m = None
    sampling = "uniform"
    match = re.fullmatch(r"(?:k(\d+))?-?(?:m(\d+))?-?(.*)", rest)
    if match is None:  # pragma: no cover - the pattern matches every string
        raise ConfigError("configuration", key, "method[-kK][-mM][-sampling]")
    k_text, m_text, sampling_text = match.groups()
    spec = METHOD_SPECS[method]
    if k_text is not None:
        if not spec.listwise:
            raise ConfigError("configuration", key, f"K only for the listwise methods {listwise_methods()}")
        k = int(k_text)
    if m_text is not None:
        m = int(m_text)
    if sampling_text:
        if sampling_text not in SAMPLINGS:
            raise ConfigError("configuration", key, f"a sampling suffix from {list(SAMPLINGS)}")
        sampling = sampling_text
    if not spec.uses_teacher and (m is not None or sampling != "uniform"):
        raise ConfigError("configuration", key, f"{method!r} with no K, M or sampling")
    return method, k, m, sampling
