"""``rankrl preview`` and the README gallery."""

import argparse

import numpy as np
import pytest
from PIL import Image

from rankrl.config import EnvConfig
from rankrl.errors import ConfigError
from rankrl.envs import make_env
from rankrl.cli.preview import register_cli
from rankrl.envs.preview import preview, reset_shots, scripted_shots, task_gallery


def _read(path):
    image = np.asarray(Image.open(path).convert("RGB"))
    assert image.std() > 10  # frames and captions, not an empty canvas
    return image


@pytest.mark.parametrize("task", ["drawer-open", "push", "cartpole"])  # paper preset, generic camera, CartPole
def test_preview_writes_a_four_frame_strip(tmp_path, task):
    out = preview(task, tmp_path / "sub" / f"{task}.png", seed=1, config=EnvConfig(image_size=64))
    assert out.exists()
    image = _read(out)
    assert image.shape[1] == 4 * 150  # four panels, each widened to fit its caption
    assert image.shape[0] > 64


def test_scripted_shots_pick_start_middle_success_end():
    env = make_env("button-press", 0, EnvConfig(image_size=32))
    try:
        shots = scripted_shots(env, seed=0)
    finally:
        env.close()
    assert [s.label for s in shots] == ["start", "middle", "success", "end"]
    steps = [s.step for s in shots]
    assert steps[0] == 0 < steps[1] < steps[2] < steps[3] == 500
    assert steps[1] == steps[2] // 2
    assert shots[0].progress < 0.05 and shots[2].progress > 0.7
    assert not np.array_equal(shots[0].frame, shots[2].frame)


def test_preview_cli(tmp_path):
    parser = argparse.ArgumentParser()
    register_cli(parser.add_subparsers(dest="command"))
    out = tmp_path / "p.png"
    args = parser.parse_args(
        [
            "preview",
            "--task",
            "door-close-v3",
            "--out",
            str(out),
            "--seed",
            "2",
            "--image-size",
            "48",
            "--robot",
            "ghost",
        ]
    )
    assert args.func(args) == 0 and out.exists()
    _read(out)
    bad = parser.parse_args(["preview", "--task", "drawer-shut", "--out", str(out)])
    with pytest.raises(ConfigError, match="drawer-open"):
        bad.func(bad)
    small = parser.parse_args(["preview", "--task", "reach", "--out", str(out), "--image-size", "8"])
    with pytest.raises(ConfigError, match="image_size"):
        small.func(small)


def test_task_gallery(tmp_path):
    out = task_gallery(tmp_path / "tasks.png", tasks=("drawer-open", "door-close"), config=EnvConfig(image_size=48))
    image = _read(out)
    assert image.shape[1] == 2 * 150 and image.shape[0] > 2 * 48


@pytest.mark.parametrize("mode, identical", [("fixed", True), ("random", False)])
def test_reset_shots_show_the_init_states_mode(mode, identical):
    env = make_env("drawer-open", 0, EnvConfig(image_size=32, init_states=mode))
    try:
        shots = reset_shots(env, resets=3, seed=0)
    finally:
        env.close()
    assert [s.label for s in shots] == ["reset 0", "reset 1", "reset 2"]
    same = [np.array_equal(shots[0].frame, s.frame) for s in shots[1:]]
    assert all(same) if identical else not any(same)


def test_preview_cli_init_states(tmp_path):
    parser = argparse.ArgumentParser()
    register_cli(parser.add_subparsers(dest="command"))
    out = tmp_path / "starts.png"
    args = parser.parse_args(
        ["preview", "--task", "drawer-open", "--out", str(out), "--image-size", "32", "--init-states", "mt1", "--resets", "5"]
    )
    assert args.func(args) == 0
    image = _read(out)
    assert image.shape[1] == 4 * 150  # four panels to a row, two rows
    cartpole = parser.parse_args(["preview", "--task", "cartpole", "--out", str(out), "--init-states", "fixed"])
    with pytest.raises(ConfigError, match="init_states"):
        cartpole.func(cartpole)
