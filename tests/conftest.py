"""Shared test setup: headless MuJoCo rendering and small, deterministic torch."""

import os
import signal
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import pytest  # noqa: E402

import rankrl  # noqa: E402

# The tests start `python -m rankrl ...` in subprocesses; those must run the rankrl
# imported here (e.g. a checkout on PYTHONPATH), not another copy installed elsewhere.
os.environ["PYTHONPATH"] = os.pathsep.join(
    p for p in (str(Path(rankrl.__file__).resolve().parents[1]), os.environ.get("PYTHONPATH")) if p
)


@pytest.fixture(autouse=True)
def _ctrl_c_raises_keyboard_interrupt():
    """Every test sees Python's own Ctrl-C handling, however the suite was started.

    A suite started in the background by a non-interactive shell (``cmd &``, ``nohup``)
    inherits SIGINT ignored, and Python keeps it ignored; the tests that press Ctrl-C in
    this process or in a child then failed or passed by how the suite was launched.
    """
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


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


@pytest.fixture(scope="session")
def finished_tiny_run(tmp_path_factory) -> tuple[Path, Path]:
    """(a finished tiny PL run on Reach, its config file for --config); read-only: copy it to change it.

    Four 100-step iterations, two of them warm-up, evaluated after iterations 2 and 4, with
    a checkpoint after every one.  Shared by the tests that need a real finished run.
    """
    from loop_configs import SMALL_RUN, tiny_config
    from rankrl.loop import train

    root = tmp_path_factory.mktemp("finished")
    cfg = tiny_config(**SMALL_RUN)
    config_file = root / "tiny.json"
    cfg.save(config_file)
    train(cfg, root / "run")
    return root / "run", config_file
