"""Fixtures for teacher tests: a real local OpenAI-compatible server and queries it can judge."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Iterator

import pytest

from fake_server import FakeVLMServer
from rankrl.config import TeacherConfig

TEST_KEY_ENV = "RANKRL_TEST_VLM_KEY"


@pytest.fixture(scope="module")
def _server() -> Iterator[FakeVLMServer]:
    with FakeVLMServer() as server:
        yield server


@pytest.fixture
def server(_server: FakeVLMServer) -> Iterator[FakeVLMServer]:
    """The module's server, reset before each test (no faults, no latency, counters at 0)."""
    _server.reset()
    _server.latency_s = 0.0
    _server.gate = None
    _server.slow_s = 1.0
    _server.retry_after = None
    yield _server
    _server.reset()


@pytest.fixture
def vlm_config(server: FakeVLMServer, monkeypatch: pytest.MonkeyPatch) -> Callable[..., TeacherConfig]:
    """A TeacherConfig pointing at the server, with short timeouts; keyword arguments override fields."""
    monkeypatch.setenv(TEST_KEY_ENV, "test-key")

    def make(**overrides: Any) -> TeacherConfig:
        base = TeacherConfig(
            kind="openai",
            base_url=server.base_url,
            model="gpt-4o",
            api_key_env=TEST_KEY_ENV,
            timeout_s=0.4,
            max_retries=2,
            workers=4,
            requests_per_minute=1e6,
            cache=False,
        )
        return dataclasses.replace(base, **overrides)

    return make
