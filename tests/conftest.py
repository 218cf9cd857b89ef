"""Shared test setup: headless MuJoCo rendering and small, deterministic torch."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _torch_threads():
    """One intra-op thread and a fixed seed per test.

    The test networks are small, so a second OpenMP thread buys nothing, while
    its spin-waiting collides with MuJoCo's llvmpipe render threads and with
    pytest's own work on a 2-core machine (measured: a 32x32 SAC update took
    38 ms with 2 threads under load, 3 ms with 1).
    """
    import torch

    torch.set_num_threads(1)
    torch.manual_seed(0)
    yield
