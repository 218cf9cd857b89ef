"""Fixtures for the human teacher: a teacher factory and a real headless Chromium."""

from __future__ import annotations

import dataclasses
import shutil
import tempfile
from typing import Any, Callable, Iterator

import pytest

from rankrl.config import TeacherConfig
from rankrl.teachers import HumanTeacher

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1280,1000",
)


@pytest.fixture
def human_teacher(tmp_path) -> Iterator[Callable[..., HumanTeacher]]:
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
    missing = [path for path in (CHROMIUM, CHROMEDRIVER) if shutil.which(path) is None]
    if missing:
        pytest.fail(f"{missing} not installed: run `bash scripts/setup.sh --dev` (apt: chromium chromium-driver)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="rankrl-chromium-")
    options.add_argument(f"--user-data-dir={profile}")
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.implicitly_wait(0)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)
