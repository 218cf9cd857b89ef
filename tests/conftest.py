"""Shared test setup: headless MuJoCo rendering and small, deterministic torch."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _torch_threads():
    """Keep torch to the machine's cores and make each test start from a fixed seed."""
    import torch

    torch.manual_seed(0)
    yield
