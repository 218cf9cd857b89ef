"""Teachers rank frames: a simulated ranker over ground-truth progress, a VLM over any
OpenAI-compatible API, or a person at a local web page.  All return :class:`TeacherResult`
and keep the same counters.

:data:`TEACHERS` names them: ``teacher.kind``'s allowed values, the ``--teacher`` choices and
the error for an unknown kind all come from it.  Each class is imported only when a run asks
for it, so that ``rankrl --help`` never loads an HTTP client.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Optional

from rankrl.config import TeacherConfig
from rankrl.errors import lookup
from rankrl.lazy import lazy_exports
from rankrl.teachers.base import Query, Teacher, TeacherResult, summarize

TEACHERS: dict[str, str] = {
    "sim": "rankrl.teachers.simulated:SimulatedTeacher",
    "openai": "rankrl.teachers.vlm:VLMTeacher",
    "human": "rankrl.teachers.human:HumanTeacher",
}
"""``teacher.kind`` -> ``module:class`` of a :class:`Teacher` subclass (built by its ``from_config``)."""


def check_teacher_kind(kind: str) -> str:
    """``kind`` if :data:`TEACHERS` names it; else :class:`ConfigError` listing the kinds (imports nothing)."""
    lookup(TEACHERS, kind, "teacher.kind")
    return kind


def teacher_class(kind: str) -> type[Teacher]:
    """The class of the teacher ``kind`` names, imported now."""
    module, name = TEACHERS[check_teacher_kind(kind)].split(":")
    return getattr(importlib.import_module(module), name)


def cache_dir_for(config: TeacherConfig, run_dir: Optional[Path]) -> Optional[Path]:
    """Where the response cache lives: ``config.cache_dir``, else ``run_dir/teacher_cache``;
    None without either, or when ``config.cache`` is off."""
    if not config.cache:
        return None
    if config.cache_dir is not None:
        return Path(config.cache_dir)
    return Path(run_dir) / "teacher_cache" if run_dir is not None else None


def make_teacher(config: TeacherConfig, task: str, seed: int, run_dir: Optional[Path] = None) -> Teacher:
    """The teacher ``config.kind`` names, for a validated ``config`` (:func:`rankrl.validation.validate`
    has read the prompts and price files it names).

    Args:
        config: the teacher configuration.
        task: the run's task.
        seed: the run's seed.
        run_dir: the run directory (the VLM and human teachers keep their response cache there).

    Returns:
        An instance of the class :data:`TEACHERS` names for ``config.kind``.

    Raises:
        ConfigError: ``config.kind`` is not a teacher kind, or the teacher cannot start.
    """
    return teacher_class(config.kind).from_config(config, task, seed, cache_dir_for(config, run_dir))


__getattr__, __dir__, _lazy_names = lazy_exports(
    __name__,
    {
        "rankrl.teachers.human": ("HumanTeacher",),
        "rankrl.teachers.simulated": ("SimulatedTeacher",),
        "rankrl.teachers.vlm": ("VLMTeacher",),
    },
)

__all__ = [
    "TEACHERS",
    "Query",
    "Teacher",
    "TeacherResult",
    "check_teacher_kind",
    "make_teacher",
    "summarize",
    "teacher_class",
    *_lazy_names,
]
