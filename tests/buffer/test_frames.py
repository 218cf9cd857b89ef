"""FrameStore: JPEG round trips, reward-resolution frames, memory accounting, wraparound, checkpoints."""

import numpy as np
import pytest
import torch

from rankrl.buffer.frames import FrameStore, decode_jpegs, encode_jpeg, encode_jpegs

S, R = 48, 16
STORAGES = ["raw", "device", "jpeg"]
"""``device`` storage runs here on the CPU device (a torch tensor); on a GPU it is the same code."""


def _store(capacity, storage, **kwargs):
    return FrameStore(capacity, S, R, reward_storage=storage, reward_device="cpu" if storage == "device" else None, **kwargs)


def _np(frames):
    """Reward frames as numpy, whatever the storage returned."""
    return frames.cpu().numpy() if isinstance(frames, torch.Tensor) else frames


def _frames(n, size=S, seed=0):
    """Smooth, distinct test images (JPEG-friendly like rendered scenes), one per index."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:size, 0:size] / size
    out = np.empty((n, size, size, 3), np.uint8)
    for i in range(n):
        a, b, c = rng.uniform(0, 1, 3)
        out[i, ..., 0] = 255 * (0.5 + 0.5 * np.sin(6 * a * xx + 3 * yy + i))
        out[i, ..., 1] = 255 * (b * yy + (1 - b) * xx)
        out[i, ..., 2] = 255 * c * (xx * yy)
    return out


def test_encode_decode_round_trip():
    frames = _frames(6)
    jpegs = encode_jpegs(frames, quality=95)
    assert all(j[:2] == b"\xff\xd8" for j in jpegs) and jpegs[0] == encode_jpeg(frames[0], 95)
    back = decode_jpegs(jpegs)
    assert back.shape == frames.shape and back.dtype == np.uint8
    assert np.abs(back.astype(int) - frames.astype(int)).mean() < 3
    small = decode_jpegs(jpegs, size=R)
    assert small.shape == (6, R, R, 3)
    assert decode_jpegs([], size=R).shape == (0, R, R, 3)
    assert len(encode_jpeg(frames[0], 30)) < len(jpegs[0])  # quality is honoured


def test_decode_rejects_mixed_sizes_without_size_and_bad_frames():
    mixed = [encode_jpeg(_frames(1, 16)[0]), encode_jpeg(_frames(1, 24)[0])]
    with pytest.raises(ValueError, match="size"):
        decode_jpegs(mixed)
    assert decode_jpegs(mixed, size=8).shape == (2, 8, 8, 3)
    with pytest.raises(ValueError, match="uint8"):
        encode_jpeg(np.zeros((4, 4, 3), np.float32))


@pytest.mark.parametrize("storage", STORAGES)
def test_put_and_read_back(storage):
    store = _store(10, storage)
    frames = _frames(4)
    slots = np.array([7, 2, 9, 0])
    store.put(slots, frames)
    assert store.size == 4 and store.filled()[slots].all()
    assert store.jpegs(slots) == encode_jpegs(frames, 95)
    assert store.jpeg(9) == encode_jpeg(frames[2], 95)
    assert np.array_equal(store.frames(slots), decode_jpegs(encode_jpegs(frames, 95)))
    # The reward model sees exactly what decoding the teacher's JPEG at its resolution gives.
    assert np.array_equal(_np(store.reward_frames(slots)), decode_jpegs(store.jpegs(slots), size=R))
    assert store.reward_frames(slots[::-1]).shape == (4, R, R, 3)
    assert isinstance(store.reward_frames(slots), torch.Tensor) == (storage == "device")


def test_auto_storage_follows_the_memory_budget():
    assert FrameStore(100_000, 300, 300).reward_storage == "jpeg"  # 27 GB raw would not fit 3 GiB
    quick = FrameStore(30_000, 96, 64)
    assert quick.reward_storage == "raw"
    assert quick.memory()["reward_raw"] == 30_000 * 64 * 64 * 3
    assert FrameStore(30_000, 96, 64, memory_budget=10**8).reward_storage == "jpeg"
    paper = FrameStore(100_000, 300, 300)
    assert paper.memory()["total"] < 2 * 1024**2  # nothing but the slot index before frames arrive


def test_device_storage_is_chosen_only_for_a_gpu_and_counted_apart_from_host_memory():
    assert FrameStore(1_000, S, R, reward_device="cpu").reward_storage == "raw"  # a CPU device is host memory
    with pytest.raises(ValueError, match="reward_device"):
        FrameStore(10, S, R, reward_storage="device")
    store = _store(50, "device")
    store.put(np.arange(5), _frames(5))
    mem = store.memory()
    assert mem["reward_device"] == 50 * R * R * 3 and mem["reward_raw"] == 0
    assert mem["total"] == mem["jpeg_allocated"] + mem["index"]
    if torch.cuda.is_available():
        gpu = FrameStore(1_000, S, R, reward_device="cuda")
        assert gpu.reward_storage == "device" and gpu.reward_frames(np.arange(0)).device.type == "cuda"


def test_the_reward_model_scores_device_frames_like_decoded_ones():
    from rankrl.config import RewardConfig
    from rankrl.reward import RewardModel

    frames = _frames(12)
    model = RewardModel(RewardConfig(image_size=48, device="cpu"), seed=0)
    device, jpeg = FrameStore(12, S, 48, reward_storage="device", reward_device="cpu"), FrameStore(12, S, 48, reward_storage="jpeg")
    for store in (device, jpeg):
        store.put(np.arange(12), frames)
    model.calibrate(jpeg.reward_frames(np.arange(12)))
    slots = np.arange(12)[::-1].copy()
    np.testing.assert_array_equal(
        model.predict_batched(device.reward_frames, slots, 5), model.predict_batched(jpeg.reward_frames, slots, 5)
    )


def test_memory_accounting():
    store = FrameStore(50, S, R, reward_storage="raw", chunk_bytes=1)
    frames = _frames(20)
    store.put(np.arange(20), frames)
    mem = store.memory()
    assert mem["jpeg_live"] == sum(len(j) for j in encode_jpegs(frames, 95))
    assert mem["jpeg_allocated"] >= mem["jpeg_live"]
    assert mem["reward_raw"] == 50 * R * R * 3
    assert mem["total"] == mem["jpeg_allocated"] + mem["reward_raw"] + mem["index"] == store.nbytes


def test_fifo_wraparound_reuses_chunks_and_keeps_the_latest_frame_per_slot():
    capacity = 8
    store = FrameStore(capacity, S, R, chunk_bytes=1)  # chunks of 4 raw frames: a few JPEGs each
    frames = _frames(120)
    allocated = []
    for uid in range(120):
        store.put(np.array([uid % capacity]), frames[uid][None])
        allocated.append(store.memory()["jpeg_allocated"])
    latest = frames[112:120]  # uids 112..119 are the last ones in slots 0..7
    assert store.jpegs(np.arange(capacity)) == encode_jpegs(latest, 95)
    assert np.array_equal(store.reward_frames(np.arange(capacity)), decode_jpegs(encode_jpegs(latest, 95), size=R))
    chunk = store.chunk_bytes
    assert allocated[-1] == allocated[60]  # steady state: dead chunks are refilled, nothing new allocated
    assert allocated[-1] <= store.memory()["jpeg_live"] + 2 * chunk


def test_random_overwrites_stay_bounded_and_correct():
    capacity = 64
    store = FrameStore(capacity, S, R, chunk_bytes=1)
    frames = _frames(32)
    rng = np.random.default_rng(0)
    expected = {}
    for _ in range(150):
        slots = rng.choice(capacity, 8, replace=False)
        idx = rng.integers(0, len(frames), 8)
        store.put(slots, frames[idx])
        expected.update(zip(slots.tolist(), idx.tolist()))
    slots = np.array(sorted(expected))
    assert store.jpegs(slots) == encode_jpegs(frames[[expected[s] for s in slots]], 95)
    mem = store.memory()
    assert mem["jpeg_allocated"] <= 1.34 * mem["jpeg_live"] + 3 * store.chunk_bytes


def test_repeated_slot_in_one_batch_keeps_the_last_frame():
    store = FrameStore(4, S, R)
    frames = _frames(3)
    store.put(np.array([1, 1, 2]), frames)
    assert store.jpeg(1) == encode_jpeg(frames[1]) and store.size == 2
    assert store.memory()["jpeg_live"] == len(encode_jpeg(frames[1])) + len(encode_jpeg(frames[2]))


def test_bad_input_is_rejected():
    store = FrameStore(4, S, R)
    with pytest.raises(ValueError, match="uint8"):
        store.put(np.array([0]), _frames(1, size=S + 1))
    with pytest.raises(ValueError, match="uint8"):
        store.put(np.array([0, 1]), _frames(1))
    with pytest.raises(IndexError, match="slot 4"):
        store.put(np.array([4]), _frames(1))
    with pytest.raises(KeyError, match="slot 3"):
        store.jpegs(np.array([3]))
    with pytest.raises(KeyError):
        store.reward_frames(np.array([0]))
    with pytest.raises(ValueError, match="reward_storage"):
        FrameStore(4, S, R, reward_storage="png")


@pytest.mark.parametrize("storage", STORAGES)
def test_state_dict_round_trip(storage):
    store = _store(6, storage, chunk_bytes=1)
    frames = _frames(10)
    for uid in range(10):
        store.put(np.array([uid % 6]), frames[uid][None])
    state = store.state_dict()
    assert all(isinstance(v, np.ndarray) for v in state.values())
    other = _store(6, storage, chunk_bytes=1)
    other.load_state_dict(state)
    slots = np.arange(6)
    assert other.jpegs(slots) == store.jpegs(slots)
    assert np.array_equal(_np(other.reward_frames(slots)), _np(store.reward_frames(slots)))
    assert other.memory()["jpeg_live"] == store.memory()["jpeg_live"]
    # Writing goes on after a load, and the source store is not affected by it.
    other.put(np.array([0, 5]), frames[:2])
    assert other.jpeg(0) == encode_jpeg(frames[0]) and store.jpeg(0) == encode_jpeg(frames[6])
    with pytest.raises(ValueError, match="capacity"):
        FrameStore(7, S, R).load_state_dict(state)


def test_resumes_write_on_where_the_store_stopped():
    # Default 32 MiB-style chunks (here: room for many JPEGs): a resume must not start a new chunk.
    frames = _frames(60)
    uninterrupted = FrameStore(100, S, R)
    resumed = FrameStore(100, S, R)
    for store in (uninterrupted, resumed):
        store.put(np.arange(20), frames[:20])
    for part in (range(20, 40), range(40, 60)):  # two resumes, each loading the last checkpoint's state
        again = FrameStore(100, S, R)
        again.load_state_dict(resumed.state_dict())
        resumed = again
        slots = np.array(list(part))
        resumed.put(slots, frames[slots])
        uninterrupted.put(slots, frames[slots])
    assert len(resumed.state_dict()) == len(uninterrupted.state_dict())  # as many chunks, so state.pt stays as big
    assert resumed.memory()["jpeg_allocated"] == uninterrupted.memory()["jpeg_allocated"]
    for key in ("chunk", "offset", "length", "cursor"):
        assert np.array_equal(resumed.state_dict()[key], uninterrupted.state_dict()[key]), key
    assert resumed.jpegs(np.arange(60)) == uninterrupted.jpegs(np.arange(60))
    # a state saved before the cursor existed still loads: its writes start in a fresh chunk
    legacy = {k: v for k, v in uninterrupted.state_dict().items() if k != "cursor"}
    old = FrameStore(100, S, R)
    old.load_state_dict(legacy)
    old.put(np.array([60]), frames[:1])
    assert old.jpeg(60) == encode_jpeg(frames[0]) and old.jpegs(np.arange(60)) == uninterrupted.jpegs(np.arange(60))
