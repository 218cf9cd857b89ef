"""Atomic checkpoints: the pointer moves only once a checkpoint is complete."""

from __future__ import annotations

import pytest
import torch

from rankrl.checkpoint import checkpoint_dir, latest_checkpoint, load_checkpoint, save_checkpoint


def test_latest_points_at_the_newest_complete_checkpoint(tmp_path):
    assert latest_checkpoint(tmp_path) is None
    save_checkpoint(tmp_path, 2, {"x": torch.tensor([1.0])})
    save_checkpoint(tmp_path, 4, {"x": torch.tensor([2.0])}, extra_writer=lambda d: (d / "extra.txt").write_text("hi"))
    latest = latest_checkpoint(tmp_path)
    assert latest.name == "ckpt-00004"
    assert load_checkpoint(latest)["x"].item() == 2.0
    assert (latest / "extra.txt").read_text() == "hi"
    assert sorted(p.name for p in checkpoint_dir(tmp_path).iterdir()) == ["LATEST", "ckpt-00004"]


def test_a_write_that_dies_leaves_the_previous_checkpoint(tmp_path):
    save_checkpoint(tmp_path, 2, {"x": torch.tensor([1.0])})

    def dies(directory):
        (directory / "half.bin").write_bytes(b"\0" * 10)
        raise KeyboardInterrupt  # as a kill during the write would

    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(tmp_path, 4, {"x": torch.tensor([2.0])}, extra_writer=dies)
    latest = latest_checkpoint(tmp_path)
    assert latest.name == "ckpt-00002" and load_checkpoint(latest)["x"].item() == 1.0
    # the next checkpoint clears the half-written one
    save_checkpoint(tmp_path, 4, {"x": torch.tensor([3.0])})
    assert load_checkpoint(latest_checkpoint(tmp_path))["x"].item() == 3.0
    assert not list(checkpoint_dir(tmp_path).glob("*.tmp"))


def test_pointer_to_a_missing_checkpoint_counts_as_none(tmp_path):
    save_checkpoint(tmp_path, 2, {"x": 1})
    (checkpoint_dir(tmp_path) / "LATEST").write_text("ckpt-00099\n")
    assert latest_checkpoint(tmp_path) is None
