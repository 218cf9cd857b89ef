"""Teachers rank frames: a simulated ranker over ground-truth progress, or a VLM over any
OpenAI-compatible API.  Both return :class:`TeacherResult` and keep the same counters."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

from rankrl.config import TEACHER_KINDS, ConfigError, TeacherConfig
from rankrl.teachers.base import Query, Teacher, TeacherResult, summarize
from rankrl.teachers.simulated import SimulatedTeacher
from rankrl.teachers.vlm import VLMTeacher


def make_teacher(config: TeacherConfig, task: str, seed: int, run_dir: Optional[Path] = None) -> Teacher:
    """The teacher ``config.kind`` names.  The VLM's cache lives in ``config.cache_dir``,
    else ``run_dir/teacher_cache`` (no cache without either, or when ``config.cache`` is off).

    A prompts or price file the configuration names is read here whatever the teacher,
    so a bad one is reported before the run starts rather than ignored.

    Raises:
        ConfigError: an unknown kind, or an unreadable prompts or price file.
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
        cache_dir: Optional[Path] = None
        if config.cache:
            if config.cache_dir is not None:
                cache_dir = Path(config.cache_dir)
            elif run_dir is not None:
                cache_dir = Path(run_dir) / "teacher_cache"
        return VLMTeacher(config, task, seed, cache_dir=cache_dir)
    raise ConfigError("teacher.kind", config.kind, f"one of {list(TEACHER_KINDS)}")


__all__ = [
    "Query",
    "SimulatedTeacher",
    "Teacher",
    "TeacherResult",
    "VLMTeacher",
    "make_teacher",
    "summarize",
]
