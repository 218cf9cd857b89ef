"""Replay buffer: FIFO wraparound, uids and slots, wrap-correct relabel, sampling, checkpoints."""

import numpy as np
import pytest
import torch

from rankrl.buffer.replay import Batch, ReplayBuffer
from rankrl.errors import ConfigError

OBS, ACT = 3, 2


def _fill(buf: ReplayBuffer, n: int, start: int = 0, terminated_every: int = 0) -> None:
    """Transition u has obs = u, next_obs = u + 0.5, progress = u / 1000, gt_reward = -u."""
    for u in range(start, start + n):
        buf.add(
            np.full(OBS, u, np.float32),
            np.full(ACT, u % 7, np.float32),
            np.full(OBS, u + 0.5, np.float32),
            bool(terminated_every and u % terminated_every == 0),
            u / 1000,
            -float(u),
        )


class RecordingFrameStore:
    """Stands in for rankrl.buffer.frames.FrameStore: records put() calls."""

    def __init__(self, capacity: int):
        self.frames = np.zeros((capacity, 4, 4, 3), np.uint8)
        self.calls: list[np.ndarray] = []

    def put(self, slots: np.ndarray, frames: np.ndarray) -> None:
        self.calls.append(np.asarray(slots).copy())
        self.frames[slots] = frames


def test_uids_slots_and_fifo_wraparound():
    buf = ReplayBuffer(10, OBS, ACT)
    assert buf.size == 0 and buf.total_added == 0
    uids = [buf.add(np.zeros(OBS), np.zeros(ACT), np.zeros(OBS), False, 0.0, 0.0) for _ in range(3)]
    assert uids == [0, 1, 2]
    _fill(buf, 22, start=3)  # 25 transitions into 10 slots
    assert buf.size == 10 and buf.total_added == 25 and len(buf) == 10
    np.testing.assert_array_equal(buf.valid_slots(), np.arange(10))
    # slot s holds the newest uid with uid % 10 == s: uids 15..24
    uids_now = buf.slot_to_uid(buf.valid_slots())
    np.testing.assert_array_equal(np.sort(uids_now), np.arange(15, 25))
    np.testing.assert_array_equal(buf.column("obs")[:, 0], uids_now.astype(np.float32))
    np.testing.assert_array_equal(buf.uid_to_slot(np.array([15, 24, 20])), [5, 4, 0])
    np.testing.assert_array_equal(buf.is_live(np.array([14, 15, 24, 25])), [False, True, True, False])
    with pytest.raises(ValueError, match=r"\[14\]"):
        buf.uid_to_slot(np.array([14, 15]))


def test_states_and_progress_describe_the_state_after_the_step():
    buf = ReplayBuffer(10, OBS, ACT)
    _fill(buf, 4)
    np.testing.assert_array_equal(buf.states(np.array([2, 0])), [[2.5] * OBS, [0.5] * OBS])
    np.testing.assert_allclose(buf.progress_of(np.array([3, 1])), [0.003, 0.001])
    torch.testing.assert_close(buf.state_tensor(), torch.tensor([[u + 0.5] * OBS for u in range(4)]))
    with pytest.raises(ValueError, match=r"\[0, 4\)"):
        buf.states(np.array([4]))


def test_relabel_covers_every_slot_after_wraparound():
    """Earlier codebases relabeled only [0, write index): after a wrap the older half kept stale rewards."""
    buf = ReplayBuffer(10, OBS, ACT)
    _fill(buf, 17)  # write index is 7; slots 7, 8, 9 hold the oldest transitions (uids 7, 8, 9)
    seen: list[np.ndarray] = []

    def reward_fn(slots: np.ndarray) -> np.ndarray:
        seen.append(slots)
        return buf.states(slots)[:, 0] * 2  # a function of what is stored in the slot

    assert buf.relabel(reward_fn, chunk=3) == 10
    np.testing.assert_array_equal(np.sort(np.concatenate(seen)), np.arange(10))
    assert max(len(s) for s in seen) <= 3
    np.testing.assert_allclose(buf.column("learned_reward"), buf.column("next_obs")[:, 0] * 2)
    assert (buf.column("learned_reward")[7:] != 0).all()  # the slots beyond the write index too


def test_relabel_accepts_torch_and_checks_length():
    buf = ReplayBuffer(8, OBS, ACT)
    _fill(buf, 5)
    buf.relabel(lambda s: torch.arange(len(s), dtype=torch.float64))
    np.testing.assert_array_equal(buf.column("learned_reward"), np.arange(5, dtype=np.float32))
    with pytest.raises(ValueError, match="returned 4 rewards for 5 slots"):
        buf.relabel(lambda s: np.zeros(len(s) - 1))


def test_sample_returns_device_tensors_and_reward_columns():
    buf = ReplayBuffer(50, OBS, ACT)
    _fill(buf, 30, terminated_every=3)
    buf.relabel(lambda s: s.astype(np.float32) + 100)
    gen = torch.Generator().manual_seed(0)
    batch = buf.sample(64, gen, reward="learned")
    assert isinstance(batch, Batch)
    assert batch.obs.shape == (64, OBS) and batch.next_obs.shape == (64, OBS)
    assert batch.action.shape == (64, ACT) and batch.reward.shape == (64,) and batch.not_done.shape == (64,)
    assert all(t.dtype == torch.float32 and t.device == buf.device for t in (batch.obs, batch.reward, batch.not_done))
    uid = batch.obs[:, 0]  # nothing wrapped: slot == uid
    torch.testing.assert_close(batch.slots.float(), uid)
    torch.testing.assert_close(batch.reward, uid + 100)
    torch.testing.assert_close(batch.next_obs, batch.obs + 0.5)
    gt = buf.sample(64, torch.Generator().manual_seed(0), reward="gt")
    torch.testing.assert_close(gt.reward, -gt.obs[:, 0])
    torch.testing.assert_close(gt.obs, batch.obs)  # same generator state, same rows
    with pytest.raises(ConfigError, match="'learned', 'gt'"):
        buf.sample(4, gen, reward="entropy")


def test_not_done_is_one_minus_terminated_so_truncation_bootstraps():
    buf = ReplayBuffer(20, OBS, ACT)
    _fill(buf, 20, terminated_every=4)  # terminated for uids 0, 4, 8, ...; a time-limit truncation is stored as False
    batch = buf.sample(200, torch.Generator().manual_seed(1))
    terminated = (batch.obs[:, 0].long() % 4 == 0).float()
    torch.testing.assert_close(batch.not_done, 1.0 - terminated)


def test_sampling_is_uniform_over_valid_slots_after_wrap():
    buf = ReplayBuffer(10, OBS, ACT)
    _fill(buf, 14)
    batch = buf.sample(20_000, torch.Generator().manual_seed(2))
    counts = np.bincount(batch.slots.numpy(), minlength=10)
    assert counts.min() > 1700 and counts.max() < 2300
    assert set(batch.obs[:, 0].long().tolist()) == set(range(4, 14))


def test_frames_go_to_the_frame_store_under_the_slot():
    store = RecordingFrameStore(4)
    buf = ReplayBuffer(4, OBS, ACT, frame_store=store)
    for u in range(6):
        frame = np.full((4, 4, 3), u, np.uint8)
        buf.add(np.zeros(OBS), np.zeros(ACT), np.zeros(OBS), False, 0.0, 0.0, frame=frame)
    assert [int(c[0]) for c in store.calls] == [0, 1, 2, 3, 0, 1]
    np.testing.assert_array_equal(store.frames[:, 0, 0, 0], [4, 5, 2, 3])
    with pytest.raises(ValueError, match="frame is required"):
        buf.add(np.zeros(OBS), np.zeros(ACT), np.zeros(OBS), False, 0.0, 0.0)


def test_bad_shapes_raise():
    buf = ReplayBuffer(4, OBS, ACT)
    with pytest.raises(ValueError, match=r"\(3,\)"):
        buf.add(np.zeros(OBS + 1), np.zeros(ACT), np.zeros(OBS), False, 0.0, 0.0)
    with pytest.raises(ValueError, match="action"):
        buf.add(np.zeros(OBS), np.zeros(ACT + 1), np.zeros(OBS), False, 0.0, 0.0)
    with pytest.raises(ValueError, match="empty"):
        buf.sample(2, torch.Generator())
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(0, OBS, ACT)
    with pytest.raises(ConfigError, match="auto"):
        ReplayBuffer(4, OBS, ACT, device="tpu")


def test_state_dict_round_trip_after_wrap():
    buf = ReplayBuffer(10, OBS, ACT)
    _fill(buf, 13, terminated_every=5)
    buf.relabel(lambda s: s * 1.5)
    state = buf.state_dict()
    other = ReplayBuffer(10, OBS, ACT)
    _fill(other, 3)  # stale content must be replaced
    other.load_state_dict(state)
    assert other.total_added == 13 and other.size == 10
    for name in ("obs", "action", "next_obs", "terminated", "progress", "gt_reward", "learned_reward"):
        np.testing.assert_array_equal(other.column(name), buf.column(name))
    a = buf.sample(16, torch.Generator().manual_seed(3))
    b = other.sample(16, torch.Generator().manual_seed(3))
    torch.testing.assert_close(a.obs, b.obs)
    assert buf.add(np.zeros(OBS), np.zeros(ACT), np.zeros(OBS), False, 0, 0) == other.add(
        np.zeros(OBS), np.zeros(ACT), np.zeros(OBS), False, 0, 0
    )
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(11, OBS, ACT).load_state_dict(state)


def test_staged_rows_beyond_capacity_keep_the_newest():
    buf = ReplayBuffer(5, OBS, ACT)
    _fill(buf, 12)  # staging flushes when full; the last rows overwrite the older ones
    np.testing.assert_array_equal(np.sort(buf.column("obs")[:, 0]), np.arange(7, 12, dtype=np.float32))
