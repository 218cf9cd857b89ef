"""Teachers rank frames: a simulated ranker over ground-truth progress, a VLM over any
OpenAI-compatible API, or a person at a local web page.  All return :class:`TeacherResult`
and keep the same counters."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

from rankrl.config import TEACHER_KINDS, TeacherConfig
from rankrl.errors import ConfigError
from rankrl.teachers.base import Query, Teacher, TeacherResult, summarize
from rankrl.teachers.human import HumanTeacher
from rankrl.teachers.simulated import SimulatedTeacher
from rankrl.teachers.vlm import VLMTeacher


def cache_dir_for(config: TeacherConfig, run_dir: Optional[Path]) -> Optional[Path]:
    """Where the response cache lives: ``config.cache_dir``, else ``run_dir/teacher_cache``;
    None without either, or when ``config.cache`` is off."""
    if not config.cache:
        return None
    if config.cache_dir is not None:
        return Path(config.cache_dir)
    return Path(run_dir) / "teacher_cache" if run_dir is not None else None


def make_teacher(config: TeacherConfig, task: str, seed: int, run_dir: Optional[Path] = None) -> Teacher:
    """The teacher ``config.kind`` names.

    A prompts or price file the configuration names is read here whatever the teacher,
    so a bad one is reported before the run starts rather than ignored.

    Args:
        config: the teacher configuration.
        task: the run's task.
        seed: the run's seed.
        run_dir: the run directory (the VLM and human teachers keep their response cache there).

    Returns:
        A :class:`SimulatedTeacher`, :class:`VLMTeacher` or :class:`HumanTeacher`.

    Raises:
        ConfigError: ``config.kind`` is not a teacher kind, a prompts or price file is
            unreadable, or the teacher cannot start.
    """
    from rankrl.teachers.pricing import load_prices
    from rankrl.teachers.prompts import load_prompts

    if config.prompts_file is not None:
        load_prompts(config.prompts_file, task, config.task_description)
    if config.prices_file is not None:
        load_prices(config.prices_file)
    if config.kind == "sim":
        return SimulatedTeacher(config, seed)
    if config.kind == "openai":
        return VLMTeacher(config, task, seed, cache_dir=cache_dir_for(config, run_dir))
    if config.kind == "human":
        return HumanTeacher(config, task, seed, cache_dir=cache_dir_for(config, run_dir))
    raise ConfigError("teacher.kind", config.kind, f"one of {list(TEACHER_KINDS)}")


__all__ = [
    "HumanTeacher",
    "Query",
    "SimulatedTeacher",
    "Teacher",
    "TeacherResult",
    "VLMTeacher",
    "make_teacher",
    "summarize",
]
