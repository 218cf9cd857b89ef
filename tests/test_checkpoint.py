"""Atomic, verified checkpoints: the pointer moves only once a checkpoint is complete; a cut-short one is skipped."""

from __future__ import annotations

import pytest
import torch

from disk_faults import fault_state_writes
from rankrl.checkpoint import (
    MANIFEST_FILE,
    STATE_FILE,
    CheckpointWriteError,
    checkpoint_dir,
    latest_checkpoint,
    load_checkpoint,
    resume_point,
    save_checkpoint,
    verify,
)


def test_latest_points_at_the_newest_complete_checkpoint(tmp_path):
    assert latest_checkpoint(tmp_path) is None
    save_checkpoint(tmp_path, 2, {"x": torch.tensor([1.0])})
    save_checkpoint(tmp_path, 4, {"x": torch.tensor([2.0])}, extra_writer=lambda d: (d / "extra.txt").write_text("hi"))
    latest = latest_checkpoint(tmp_path)
    assert latest.name == "ckpt-00004"
    assert load_checkpoint(latest)["x"].item() == 2.0
    assert (latest / "extra.txt").read_text() == "hi"
    assert sorted(p.name for p in checkpoint_dir(tmp_path).iterdir()) == ["LATEST", "ckpt-00002", "ckpt-00004"]
    save_checkpoint(tmp_path, 6, {"x": torch.tensor([3.0])})  # the two newest are kept
    assert sorted(p.name for p in checkpoint_dir(tmp_path).iterdir()) == ["LATEST", "ckpt-00004", "ckpt-00006"]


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


@pytest.mark.parametrize("damage", ["truncate", "flip", "delete-extra"])
def test_a_checkpoint_cut_short_is_skipped_for_the_previous_one(tmp_path, damage):
    save_checkpoint(tmp_path, 2, {"x": torch.arange(1000.0)}, extra_writer=lambda d: (d / "extra.txt").write_text("a"))
    newest = save_checkpoint(tmp_path, 4, {"x": torch.arange(2000.0)}, extra_writer=lambda d: (d / "extra.txt").write_text("b"))
    state = newest / STATE_FILE
    if damage == "truncate":  # a power loss while the file was written
        data = state.read_bytes()
        state.write_bytes(data[: len(data) // 3])
    elif damage == "flip":  # same size, other bytes
        data = bytearray(state.read_bytes())
        data[-100] ^= 0xFF
        state.write_bytes(bytes(data))
    else:
        (newest / "extra.txt").unlink()
    assert verify(newest) is not None
    ckpt, skipped = resume_point(tmp_path)
    assert ckpt.name == "ckpt-00002" and load_checkpoint(ckpt)["x"].shape == (1000,)
    assert len(skipped) == 1 and skipped[0].startswith("ckpt-00004: ")
    assert latest_checkpoint(tmp_path) == ckpt


def test_no_complete_checkpoint_means_none(tmp_path):
    assert resume_point(tmp_path) == (None, [])
    only = save_checkpoint(tmp_path, 2, {"x": 1})
    (only / STATE_FILE).write_bytes(b"")
    ckpt, skipped = resume_point(tmp_path)
    assert ckpt is None and "state.pt has 0 of" in skipped[0]


def test_a_checkpoint_without_its_manifest_is_not_trusted(tmp_path):
    save_checkpoint(tmp_path, 2, {"x": torch.arange(1000.0)})
    newest = save_checkpoint(tmp_path, 4, {"x": torch.arange(2000.0)})
    (newest / MANIFEST_FILE).unlink()
    state = newest / STATE_FILE
    state.write_bytes(state.read_bytes()[:500])
    assert verify(newest) == "MANIFEST.json is missing"
    ckpt, skipped = resume_point(tmp_path)
    assert ckpt.name == "ckpt-00002" and skipped == ["ckpt-00004: MANIFEST.json is missing"]
    assert load_checkpoint(ckpt)["x"].shape == (1000,)


def test_a_full_disk_removes_the_half_written_checkpoint_and_names_the_intact_one(tmp_path, monkeypatch):
    save_checkpoint(tmp_path, 2, {"x": torch.arange(1000.0)})
    fault_state_writes(monkeypatch, "full")
    with pytest.raises(CheckpointWriteError) as err:
        save_checkpoint(tmp_path, 4, {"x": torch.arange(100_000.0)})
    assert str(err.value) == (
        f"cannot write checkpoint ckpt-00004 in {checkpoint_dir(tmp_path)}: No space left on device; "
        "its files were removed and ckpt-00002 is intact"
    )
    assert sorted(p.name for p in checkpoint_dir(tmp_path).iterdir()) == ["LATEST", "ckpt-00002"]
    ckpt, skipped = resume_point(tmp_path)
    assert ckpt.name == "ckpt-00002" and skipped == [] and load_checkpoint(ckpt)["x"].shape == (1000,)


def test_ctrl_c_during_the_write_waits_for_the_checkpoint_and_a_second_stops_it(tmp_path, monkeypatch, capfd):
    save_checkpoint(tmp_path, 2, {"x": torch.arange(1000.0)})
    fault_state_writes(monkeypatch, "interrupt")
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(tmp_path, 4, {"x": torch.arange(100_000.0)})
    assert "finishing the checkpoint being written first" in capfd.readouterr().err
    ckpt, skipped = resume_point(tmp_path)  # the interrupted write completed first
    assert ckpt.name == "ckpt-00004" and skipped == [] and load_checkpoint(ckpt)["x"].shape == (100_000,)

    fault_state_writes(monkeypatch, "interrupt", times=2)
    with pytest.raises(KeyboardInterrupt) as err:  # a plain KeyboardInterrupt, not torch's RuntimeError
        save_checkpoint(tmp_path, 6, {"x": torch.arange(100_000.0)})
    assert type(err.value) is KeyboardInterrupt and err.value.__suppress_context__
    assert sorted(p.name for p in checkpoint_dir(tmp_path).iterdir()) == ["LATEST", "ckpt-00002", "ckpt-00004"]
    assert resume_point(tmp_path)[0].name == "ckpt-00004"
