"""Fixtures for the human teacher: a teacher factory and a real headless Chromium."""

from __future__ import annotations

import dataclasses
import shutil
from typing import Any, Callable, Iterator

import pytest

from human_helpers import start_chromium
from rankrl.config import TeacherConfig
from rankrl.teachers import HumanTeacher


@pytest.fixture
def human_teacher() -> Iterator[Callable[..., HumanTeacher]]:
    """Makes HumanTeachers on a free loopback port (no cache unless given one); closes them after the test."""
    made: list[HumanTeacher] = []

    def make(cache_dir: Any = None, seed: int = 0, task: str = "door-close", **overrides: Any) -> HumanTeacher:
        config = dataclasses.replace(TeacherConfig(kind="human", label_timeout_s=20.0, cache=cache_dir is not None), **overrides)
        teacher = HumanTeacher(config, task, seed, cache_dir=cache_dir)
        made.append(teacher)
        return teacher

    yield make
    for teacher in made:
        teacher.close()


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    """Debian's headless Chromium driven by Selenium through Debian's chromedriver (offline)."""
    try:
        driver, profile = start_chromium()
    except FileNotFoundError as err:
        pytest.fail(str(err))
    driver.implicitly_wait(0)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)
