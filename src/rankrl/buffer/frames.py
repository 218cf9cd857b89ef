"""JPEG frame storage for up to 100,000 frames (the paper's replay buffer).

Every frame is kept once as a JPEG (quality 95, Pillow's default 4:2:0 chroma
subsampling).  Those bytes are what the teacher is sent and what the
preference dataset copies.  The reward model's input (a square frame at its
own resolution) is produced from the same JPEG by :func:`decode_jpegs`, so
the frames it trains on (decoded from the dataset's copies) and the frames it
scores at relabel time (read from this store) are identical pixel for pixel.

Where the reward-model frames live depends on memory:

* ``raw``: decoded once at ``put`` and kept as ``uint8[capacity, r, r, 3]``;
  reads are a plain gather.  Chosen when the raw array plus the expected JPEG
  bytes fit the memory budget (3 GiB by default); e.g. 30,000 frames at 64x64
  take 369 MB.
* ``device``: like ``raw``, but a torch ``uint8`` tensor on the reward
  model's device, so relabeling reads frames without decoding or copying
  them to the device.  Chosen when that device is a GPU and the frames take
  at most half its free memory: the paper's 100,000 frames at 300x300 take
  27 GB, which fits an 80 GB card.  Reads return torch tensors on the device.
* ``jpeg``: decoded from the JPEG on every read (threads; Pillow releases the
  GIL, and JPEG DCT scaling makes downscaled decodes cheap).  Chosen otherwise,
  e.g. the paper's 100,000 frames at 300x300 would need 27 GB raw in host memory.

The JPEG bytes live in a chunked byte arena: fixed-size ``uint8`` chunks
(32 MiB by default) filled front to back, with a chunk id, offset and length
per slot.  Overwriting a slot only marks its old bytes dead; a chunk whose
bytes are all dead goes back to a free list and is refilled.  With the replay
buffer's FIFO slots (``uid % capacity``) whole chunks die in order, so the
arena holds the live bytes plus at most about two chunks.  Other write
patterns are handled by moving the live bytes of the emptiest chunks to the
end when dead bytes exceed a quarter of the arena.
"""

from __future__ import annotations

import io
import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Optional, Sequence

import numpy as np
import torch
from PIL import Image

from rankrl.devices import to_device_async

GIB = 1024**3
DEFAULT_MEMORY_BUDGET = 3 * GIB
DEFAULT_CHUNK_BYTES = 32 * 1024**2
JPEG_BYTES_PER_PIXEL = 0.35
"""Conservative size of a quality-95 JPEG of a Meta-World frame (measured: 0.23-0.32 bytes per pixel at 300x300)."""
REWARD_STORAGES = ("auto", "raw", "device", "jpeg")
DEVICE_MEMORY_FRACTION = 0.5
"""``auto`` keeps reward frames on a GPU when they take at most this share of its free memory."""
_PARALLEL_MIN = 4  # batches smaller than this are coded inline

_POOL: Optional[ThreadPoolExecutor] = None


def _pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max_workers=max(1, min(8, os.cpu_count() or 1)), thread_name_prefix="rankrl-jpeg")
    return _POOL


def _map(fn: Any, items: Sequence[Any] | range) -> list[Any]:
    if len(items) < _PARALLEL_MIN:
        return [fn(x) for x in items]
    return list(_pool().map(fn, items))


# --------------------------------------------------------------------------- JPEG coding


def encode_jpeg(frame: np.ndarray, quality: int = 95) -> bytes:
    """One uint8 [H, W, 3] frame as JPEG bytes."""
    frame = np.asarray(frame)
    if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
        raise ValueError(f"expected a uint8 [H, W, 3] frame, got {frame.dtype} {frame.shape}")
    buf = io.BytesIO()
    Image.fromarray(frame).save(buf, format="JPEG", quality=int(quality))
    return buf.getvalue()


def encode_jpegs(frames: np.ndarray, quality: int = 95) -> list[bytes]:
    """A batch uint8 [N, H, W, 3] as a list of JPEG bytes (threads for larger batches)."""
    frames = np.asarray(frames)
    if frames.ndim != 4:
        raise ValueError(f"expected a uint8 [N, H, W, 3] batch, got shape {frames.shape}")
    return _map(lambda f: encode_jpeg(f, quality), list(frames))


def _open(data: bytes, size: Optional[int]) -> Image.Image:
    """A lazily decoded JPEG, set up to decode at (or just above) ``size`` when that is smaller."""
    image = Image.open(io.BytesIO(data))
    if size is not None and (image.width, image.height) != (size, size):
        # DCT-domain downscaling (1/2, 1/4, 1/8) to the smallest image at least `size` wide: deterministic and fast.
        image.draft("RGB", (size, size))
    return image


def _decode_into(out: np.ndarray, i: int, image: Image.Image, size: Optional[int]) -> None:
    if image.mode != "RGB":
        image = image.convert("RGB")
    if size is not None and image.size != (size, size):
        image = image.resize((size, size), Image.Resampling.BILINEAR)
    out[i] = np.asarray(image)


def decode_jpegs(jpegs: Sequence[bytes], size: Optional[int] = None) -> np.ndarray:
    """Decode JPEGs into uint8 [N, h, w, 3]; ``size`` resizes each to ``size x size`` (the reward model's input).

    Without ``size`` all images must share one shape.
    """
    images = [_open(b, size) for b in jpegs]  # headers only; pixels are decoded in _decode_into
    if size is None:
        shapes = {im.size for im in images}
        if len(shapes) > 1:
            raise ValueError(f"JPEGs of different sizes {sorted(shapes)}; pass size= to resize them")
        w, h = shapes.pop() if shapes else (0, 0)
    else:
        w = h = size
    out = np.empty((len(images), h, w, 3), dtype=np.uint8)
    _map(lambda i: _decode_into(out, i, images[i], size), range(len(images)))
    return out


# --------------------------------------------------------------------------- the store


def _device_has_room(device: Optional[torch.device], nbytes: int) -> bool:
    """Whether ``device`` is a GPU whose free memory holds ``nbytes`` within :data:`DEVICE_MEMORY_FRACTION`."""
    if device is None or device.type != "cuda" or not torch.cuda.is_available():
        return False
    free, _ = torch.cuda.mem_get_info(device)
    return nbytes <= DEVICE_MEMORY_FRACTION * free


class FrameStore:
    """Frames by slot: JPEG bytes for the teacher, reward-resolution frames for the reward model.

    Args:
        capacity: number of slots (the replay buffer's capacity).
        frame_size: side of the square frames put in (the teacher's resolution).
        reward_size: side of the frames :meth:`reward_frames` returns.
        jpeg_quality: JPEG quality (paper: 95).
        memory_budget: host bytes the store may use; decides ``reward_storage="auto"``.
        reward_storage: ``auto``, ``raw`` (keep decoded reward frames), ``device`` (keep them
            on ``reward_device``) or ``jpeg`` (decode on read).
        chunk_bytes: size of one arena chunk.
        reward_device: the reward model's device; ``auto`` picks ``device`` storage on a GPU
            with room for the frames.
    """

    def __init__(
        self,
        capacity: int,
        frame_size: int,
        reward_size: int,
        jpeg_quality: int = 95,
        *,
        memory_budget: int = DEFAULT_MEMORY_BUDGET,
        reward_storage: str = "auto",
        chunk_bytes: int = DEFAULT_CHUNK_BYTES,
        reward_device: str | torch.device | None = None,
    ) -> None:
        if capacity < 1 or frame_size < 1 or reward_size < 1:
            raise ValueError(
                f"capacity, frame_size and reward_size must be >= 1, got {capacity}, {frame_size}, {reward_size}"
            )
        if not 1 <= jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must be in [1, 100], got {jpeg_quality}")
        if reward_storage not in REWARD_STORAGES:
            raise ValueError(f"reward_storage must be one of {list(REWARD_STORAGES)}, got {reward_storage!r}")
        self.capacity = int(capacity)
        self.frame_size = int(frame_size)
        self.reward_size = int(reward_size)
        self.jpeg_quality = int(jpeg_quality)
        self.memory_budget = int(memory_budget)
        self.chunk_bytes = int(max(chunk_bytes, 4 * frame_size * frame_size * 3))
        self.reward_device = torch.device(reward_device) if reward_device is not None else None
        if reward_storage == "device" and self.reward_device is None:
            raise ValueError("reward_storage='device' needs a reward_device")
        raw = self.capacity * self.reward_size**2 * 3
        if reward_storage == "auto":
            jpeg = self.capacity * self.frame_size**2 * JPEG_BYTES_PER_PIXEL
            if _device_has_room(self.reward_device, raw):
                reward_storage = "device"
            else:
                reward_storage = "raw" if raw + jpeg <= self.memory_budget else "jpeg"
        self.reward_storage = reward_storage

        self._chunks: list[np.ndarray] = []
        self._chunk_live = np.zeros(0, dtype=np.int64)
        self._chunk_free = np.zeros(0, dtype=bool)
        self._cur = -1
        self._pos = 0
        self._chunk = np.full(self.capacity, -1, dtype=np.int32)
        self._offset = np.zeros(self.capacity, dtype=np.int64)
        self._length = np.zeros(self.capacity, dtype=np.int32)
        shape = (self.capacity, self.reward_size, self.reward_size, 3)
        self._reward: Optional[np.ndarray] = np.zeros(shape, dtype=np.uint8) if self.reward_storage == "raw" else None
        self._reward_on_device: Optional[torch.Tensor] = (
            torch.zeros(shape, dtype=torch.uint8, device=self.reward_device) if self.reward_storage == "device" else None
        )

    # ------------------------------------------------------------------ writes

    def put(self, slots: np.ndarray, frames: np.ndarray) -> None:
        """Store ``frames`` (uint8 [N, H, W, 3]) in ``slots`` (int [N]); a repeated slot keeps its last frame."""
        slots = np.asarray(slots, dtype=np.int64).reshape(-1)
        frames = np.asarray(frames)
        expected = (len(slots), self.frame_size, self.frame_size, 3)
        if frames.shape != expected or frames.dtype != np.uint8:
            raise ValueError(f"expected frames uint8 {expected}, got {frames.dtype} {frames.shape}")
        self._check_slots(slots)
        if len(np.unique(slots)) != len(slots):
            _, last = np.unique(slots[::-1], return_index=True)
            keep = np.sort(len(slots) - 1 - last)
            slots, frames = slots[keep], frames[keep]
        jpegs = encode_jpegs(frames, self.jpeg_quality)
        self._release(slots)
        self._append(slots, jpegs)
        self._store_reward_frames(slots, jpegs)
        self._maybe_compact()

    def _store_reward_frames(self, slots: np.ndarray, jpegs: Sequence[bytes]) -> None:
        """Decode ``jpegs`` once at the reward resolution into the raw or device array, if there is one."""
        if self._reward is not None:
            self._reward[slots] = decode_jpegs(jpegs, size=self.reward_size)
        elif self._reward_on_device is not None:
            frames = torch.from_numpy(decode_jpegs(jpegs, size=self.reward_size))
            self._reward_on_device[self._device_index(slots)] = to_device_async(frames, self.reward_device)

    def _check_slots(self, slots: np.ndarray) -> None:
        if slots.size and (slots.min() < 0 or slots.max() >= self.capacity):
            bad = slots[(slots < 0) | (slots >= self.capacity)][0]
            raise IndexError(f"slot {bad} out of range [0, {self.capacity})")

    def _release(self, slots: np.ndarray) -> None:
        """Mark the bytes held by ``slots`` dead; chunks left without live bytes become free."""
        held = slots[self._chunk[slots] >= 0]
        if held.size == 0:
            return
        chunks = self._chunk[held]
        np.subtract.at(self._chunk_live, chunks, self._length[held].astype(np.int64))
        self._chunk[held] = -1
        self._length[held] = 0
        emptied = np.unique(chunks[self._chunk_live[chunks] == 0])
        emptied = emptied[emptied != self._cur]
        self._chunk_free[emptied] = True

    def _next_chunk(self, min_bytes: int) -> None:
        """Continue writing in a free chunk of at least ``min_bytes`` (allocating one if none is free)."""
        if self._cur >= 0 and self._chunk_live[self._cur] == 0:
            self._chunk_free[self._cur] = True
        free = np.flatnonzero(self._chunk_free)
        fits = [c for c in free if self._chunks[c].size >= min_bytes]
        if fits:
            self._cur = int(fits[0])
            self._chunk_free[self._cur] = False
        else:
            self._chunks.append(np.empty(max(self.chunk_bytes, min_bytes), dtype=np.uint8))
            self._chunk_live = np.append(self._chunk_live, 0)
            self._chunk_free = np.append(self._chunk_free, False)
            self._cur = len(self._chunks) - 1
        self._pos = 0

    def _append(self, slots: np.ndarray, jpegs: Sequence[bytes]) -> None:
        """Write JPEGs at the arena's end, one contiguous copy per chunk touched."""
        lengths = np.fromiter((len(b) for b in jpegs), dtype=np.int64, count=len(jpegs))
        i = 0
        while i < len(jpegs):
            room = self._chunks[self._cur].size - self._pos if self._cur >= 0 else 0
            ends = np.cumsum(lengths[i:])
            n = int(np.searchsorted(ends, room, side="right"))
            if n == 0:
                self._next_chunk(int(lengths[i]))
                continue
            total = int(ends[n - 1])
            block = np.frombuffer(b"".join(jpegs[i : i + n]), dtype=np.uint8)
            self._chunks[self._cur][self._pos : self._pos + total] = block
            batch = slots[i : i + n]
            self._chunk[batch] = self._cur
            self._offset[batch] = self._pos + ends[:n] - lengths[i : i + n]
            self._length[batch] = lengths[i : i + n]
            self._chunk_live[self._cur] += total
            self._pos += total
            i += n

    def _maybe_compact(self) -> None:
        """Move live bytes out of the emptiest chunks while dead bytes exceed a quarter of the arena."""
        for _ in range(len(self._chunks)):
            allocated = sum(c.size for c in self._chunks)
            live = int(self._chunk_live.sum())
            spare = allocated - live - sum(self._chunks[c].size for c in np.flatnonzero(self._chunk_free))
            if spare <= max(allocated // 4, 2 * self.chunk_bytes):
                return
            candidates = [c for c in range(len(self._chunks)) if c != self._cur and not self._chunk_free[c]]
            if not candidates:
                return
            victim = min(candidates, key=lambda c: self._chunk_live[c])
            movers = np.flatnonzero(self._chunk == victim)
            jpegs = self.jpegs(movers)
            self._release(movers)
            self._append(movers, jpegs)

    # ------------------------------------------------------------------ reads

    def _device_index(self, slots: np.ndarray) -> torch.Tensor:
        return to_device_async(torch.from_numpy(np.ascontiguousarray(slots, dtype=np.int64)), self.reward_device)

    def _check_filled(self, slots: np.ndarray) -> None:
        self._check_slots(slots)
        empty = slots[self._length[slots] == 0]
        if empty.size:
            raise KeyError(f"slot {int(empty[0])} holds no frame")

    def jpeg(self, slot: int) -> bytes:
        """The JPEG bytes of one slot."""
        return self.jpegs(np.array([slot]))[0]

    def jpegs(self, slots: np.ndarray) -> list[bytes]:
        """The JPEG bytes of each slot."""
        slots = np.asarray(slots, dtype=np.int64).reshape(-1)
        self._check_filled(slots)
        chunks, offsets, lengths = self._chunk[slots], self._offset[slots], self._length[slots]
        return [
            self._chunks[c][o : o + n].tobytes() for c, o, n in zip(chunks.tolist(), offsets.tolist(), lengths.tolist())
        ]

    def frames(self, slots: np.ndarray) -> np.ndarray:
        """Decoded frames at the teacher's resolution, uint8 [N, H, W, 3]."""
        slots = np.asarray(slots, dtype=np.int64).reshape(-1)
        if slots.size == 0:
            return np.zeros((0, self.frame_size, self.frame_size, 3), dtype=np.uint8)
        return decode_jpegs(self.jpegs(slots))

    def reward_frames(self, slots: np.ndarray) -> np.ndarray | torch.Tensor:
        """Frames at the reward model's resolution, uint8 [N, r, r, 3] (identical to ``decode_jpegs(jpegs, r)``).

        A numpy array, or with ``device`` storage a torch tensor on :attr:`reward_device`.
        """
        slots = np.asarray(slots, dtype=np.int64).reshape(-1)
        if self._reward is not None:
            self._check_filled(slots)
            return self._reward[slots]
        if self._reward_on_device is not None:
            self._check_filled(slots)
            return self._reward_on_device[self._device_index(slots)]
        return decode_jpegs(self.jpegs(slots), size=self.reward_size)

    # ------------------------------------------------------------------ accounting

    @property
    def size(self) -> int:
        """Number of slots holding a frame."""
        return int(np.count_nonzero(self._length))

    def filled(self) -> np.ndarray:
        """Boolean mask over slots: which hold a frame."""
        return self._length > 0

    def memory(self) -> dict[str, int]:
        """Host bytes held (JPEG arena allocated and live, raw reward frames, slot index, total), and device bytes."""
        arena = int(sum(c.nbytes for c in self._chunks))
        reward = 0 if self._reward is None else int(self._reward.nbytes)
        on_device = 0 if self._reward_on_device is None else self._reward_on_device.numel()
        index = int(self._chunk.nbytes + self._offset.nbytes + self._length.nbytes)
        return {
            "jpeg_allocated": arena,
            "jpeg_live": int(self._chunk_live.sum()),
            "reward_raw": reward,
            "index": index,
            "total": arena + reward + index,
            "reward_device": int(on_device),
        }

    @property
    def nbytes(self) -> int:
        return self.memory()["total"]

    # ------------------------------------------------------------------ checkpoints

    def state_dict(self) -> dict[str, Any]:
        """Numpy arrays only.  The arena chunks are returned as they are (no copy); treat them as read-only.

        Raw reward frames are not saved: they are decoded again from the JPEGs on load.
        """
        state: dict[str, Any] = {
            "meta": np.array([self.capacity, self.frame_size, self.reward_size, self.jpeg_quality], dtype=np.int64),
            "chunk": self._chunk.copy(),
            "offset": self._offset.copy(),
            "length": self._length.copy(),
            "num_chunks": np.array(len(self._chunks), dtype=np.int64),
            "cursor": np.array([self._cur, self._pos], dtype=np.int64),  # where the next JPEG goes
        }
        for i, c in enumerate(self._chunks):
            state[f"chunk_{i:05d}"] = c
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore from :meth:`state_dict` (arrays are copied)."""
        meta = tuple(int(x) for x in np.asarray(state["meta"]))
        mine = (self.capacity, self.frame_size, self.reward_size, self.jpeg_quality)
        if meta != mine:
            raise ValueError(
                f"frame store state has (capacity, frame_size, reward_size, quality) {meta}, this store {mine}"
            )
        self._chunks = [np.array(state[f"chunk_{i:05d}"], dtype=np.uint8) for i in range(int(state["num_chunks"]))]
        self._chunk = np.array(state["chunk"], dtype=np.int32)
        self._offset = np.array(state["offset"], dtype=np.int64)
        self._length = np.array(state["length"], dtype=np.int32)
        held = self._chunk >= 0
        self._chunk_live = np.bincount(
            self._chunk[held], weights=self._length[held], minlength=len(self._chunks)
        ).astype(np.int64)
        self._chunk_free = self._chunk_live == 0
        # Writing on where the saved store stopped keeps the arena (and state.pt) the size of an
        # uninterrupted run's; a state saved without its cursor starts a free or fresh chunk.
        cur, pos = (int(x) for x in np.asarray(state.get("cursor", (-1, 0))))
        if 0 <= cur < len(self._chunks) and 0 <= pos <= self._chunks[cur].size:
            self._cur, self._pos = cur, pos
            self._chunk_free[cur] = False
        else:
            self._cur, self._pos = -1, 0
        if self._reward is not None or self._reward_on_device is not None:
            if self._reward is not None:
                self._reward[:] = 0
            else:
                self._reward_on_device.zero_()
            filled = np.flatnonzero(held)
            for start in range(0, filled.size, 4096):  # bounded memory while decoding
                batch = filled[start : start + 4096]
                self._store_reward_frames(batch, self.jpegs(batch))
