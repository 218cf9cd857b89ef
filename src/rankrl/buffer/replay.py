"""The replay buffer: transitions on the training device, FIFO wraparound, wrap-correct relabeling.

Every stored transition gets a frame uid, the number of transitions added
before it (0, 1, 2, ...).  Its slot is ``uid % capacity``: once the buffer is
full the oldest transition is overwritten.  Because the buffer is filled in
uid order, the valid slots are always ``0 .. size-1``, whether or not it has
wrapped.

Columns (one row per slot), kept as torch tensors on the buffer's device so
that sampling makes no host copies:

* ``obs``, ``action``, ``next_obs``: the transition (``action`` in the
  environment's own scale, as it was applied);
* ``terminated``: 1 for a true terminal state; a time-limit truncation is
  *not* terminal, so ``not_done = 1 - terminated`` keeps bootstrapping;
* ``progress``, ``gt_reward``: ground truth after the step (the Oracle's
  reward, logging and audits only);
* ``learned_reward``: written by :meth:`ReplayBuffer.relabel` with the
  current reward model.

The frame rendered after the step goes to the :class:`~rankrl.buffer.frames.FrameStore`
under the same slot.  ``add`` only stages rows on the host; they are copied
to the device in one go before the next read (``sample``, ``relabel``, ...),
so an environment step costs no device copy of its own.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import Tensor

from rankrl.devices import resolve_device, to_device_async
from rankrl.errors import ConfigError

if TYPE_CHECKING:  # frames.py is another part; the buffer only calls FrameStore.put
    from rankrl.buffer.frames import FrameStore

REWARD_COLUMNS = ("learned", "gt")
"""Which reward column :meth:`ReplayBuffer.sample` returns."""


@dataclass(frozen=True)
class Batch:
    """A sampled minibatch; every field is a torch tensor on the buffer's device."""

    obs: Tensor
    """[B, D]"""
    action: Tensor
    """[B, A] in the environment's action scale."""
    reward: Tensor
    """[B]"""
    next_obs: Tensor
    """[B, D]"""
    not_done: Tensor
    """[B]: ``1 - terminated``; truncation does not stop bootstrapping."""
    slots: Tensor | None = None
    """[B] int64: the buffer slots the rows came from."""

    def with_reward(self, reward: Tensor) -> Batch:
        """The same batch with another reward (e.g. the warm-up's state entropy)."""
        return replace(self, reward=reward)


class ReplayBuffer:
    """Fixed-capacity FIFO buffer of transitions (see the module docstring)."""

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        act_dim: int,
        frame_store: FrameStore | None = None,
        device: str | torch.device = "cpu",
    ):
        for name, value in (("capacity", capacity), ("obs_dim", obs_dim), ("act_dim", act_dim)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"ReplayBuffer: {name} must be an integer >= 1, got {value!r}")
        self.capacity = int(capacity)
        self.obs_dim = int(obs_dim)
        self.act_dim = int(act_dim)
        self.frame_store = frame_store
        self.device = resolve_device(device, "buffer device")
        widths = {
            "obs": self.obs_dim,
            "action": self.act_dim,
            "next_obs": self.obs_dim,
            "terminated": 0,
            "progress": 0,
            "gt_reward": 0,
            "learned_reward": 0,
        }
        self._columns: dict[str, Tensor] = {
            name: torch.zeros((self.capacity, w) if w else (self.capacity,), dtype=torch.float32, device=self.device)
            for name, w in widths.items()
        }
        self.total_added = 0
        self._staged: list[tuple[int, tuple[Any, ...]]] = []  # (uid, row) not yet on the device

    # ------------------------------------------------------------------ writing

    def add(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        next_obs: np.ndarray,
        terminated: bool,
        progress: float,
        gt_reward: float,
        frame: np.ndarray | None = None,
        learned_reward: float = 0.0,
    ) -> int:
        """Store one transition (and its frame, if the buffer has a frame store); return its uid.

        ``learned_reward`` is 0 until the next :meth:`relabel` unless given.

        Args:
            obs: the state before the step [D].
            action: the action taken, in the environment's scale [A].
            next_obs: the state after the step [D] (what the frame and ``progress`` describe).
            terminated: the episode ended in a terminal state (a time-limit truncation is not one).
            progress: task progress after the step, in [0, 1] (ground truth for the teacher and the audit).
            gt_reward: the environment's reward for the step.
            frame: the frame rendered after the step (uint8 [H, W, 3]); needs a frame store.
            learned_reward: the learned reward, if already known.
        """
        obs = np.asarray(obs, dtype=np.float32)
        next_obs = np.asarray(next_obs, dtype=np.float32)
        action = np.asarray(action, dtype=np.float32)
        if obs.shape != (self.obs_dim,) or next_obs.shape != (self.obs_dim,):
            raise ValueError(
                f"ReplayBuffer.add: obs and next_obs must have shape ({self.obs_dim},); "
                f"got {obs.shape} and {next_obs.shape}"
            )
        if action.shape != (self.act_dim,):
            raise ValueError(f"ReplayBuffer.add: action must have shape ({self.act_dim},); got {action.shape}")
        uid = self.total_added
        slot = uid % self.capacity
        if self.frame_store is not None:
            if frame is None:
                raise ValueError("ReplayBuffer.add: this buffer has a frame store, so a frame is required")
            self.frame_store.put(np.array([slot], dtype=np.int64), np.asarray(frame)[None])
        row = (obs, action, next_obs, float(terminated), float(progress), float(gt_reward), float(learned_reward))
        self._staged.append((uid, row))
        self.total_added += 1
        if len(self._staged) >= self.capacity:
            self._flush()
        return uid

    def _flush(self) -> None:
        """Copy the staged rows to the device, one copy per column."""
        if not self._staged:
            return
        staged = self._staged[-self.capacity :]  # older staged rows are already overwritten
        self._staged = []
        slots = self._to_device(torch.as_tensor([uid % self.capacity for uid, _ in staged], dtype=torch.int64))
        rows = list(zip(*(row for _, row in staged)))
        for (name, column), values in zip(self._columns.items(), rows):
            column.index_copy_(0, slots, self._to_device(torch.from_numpy(np.asarray(values, dtype=np.float32))))

    def _to_device(self, host: Tensor) -> Tensor:
        return to_device_async(host, self.device)

    # ------------------------------------------------------------------ reading

    @property
    def size(self) -> int:
        """Number of valid transitions (at most ``capacity``)."""
        return min(self.total_added, self.capacity)

    def __len__(self) -> int:
        return self.size

    def valid_slots(self) -> np.ndarray:
        """All slots holding a transition: ``0 .. size-1`` (int64), wrapped or not."""
        return np.arange(self.size, dtype=np.int64)

    def slot_to_uid(self, slots: np.ndarray) -> np.ndarray:
        """The uid of the transition currently stored in each slot."""
        slots = self._check_slots(slots)
        last = self.total_added - 1
        return slots + self.capacity * ((last - slots) // self.capacity)

    def uid_to_slot(self, uids: np.ndarray) -> np.ndarray:
        """Slots of uids still in the buffer; raises for uids evicted or never added."""
        uids = np.asarray(uids, dtype=np.int64)
        oldest = self.total_added - self.size
        bad = (uids < oldest) | (uids >= self.total_added)
        if bad.any():
            raise ValueError(
                f"ReplayBuffer.uid_to_slot: uids {uids[bad][:10].tolist()} are not in the buffer "
                f"(it holds uids {oldest} .. {self.total_added - 1})"
            )
        return uids % self.capacity

    def is_live(self, uids: np.ndarray) -> np.ndarray:
        """Whether each uid is still stored (not yet overwritten)."""
        uids = np.asarray(uids, dtype=np.int64)
        return (uids >= self.total_added - self.size) & (uids < self.total_added)

    def _check_slots(self, slots: np.ndarray) -> np.ndarray:
        slots = np.asarray(slots, dtype=np.int64)
        if slots.size and (slots.min() < 0 or slots.max() >= self.size):
            raise ValueError(f"ReplayBuffer: slots must lie in [0, {self.size}); got {slots.min()} .. {slots.max()}")
        return slots

    def column(self, name: str, slots: np.ndarray | None = None) -> np.ndarray:
        """A column as numpy, for the valid slots (default) or the given ones."""
        if name not in self._columns:
            raise ValueError(f"ReplayBuffer.column: unknown column {name!r}; valid: {list(self._columns)}")
        self._flush()
        data = self._columns[name][: self.size]
        if slots is not None:
            data = data[torch.as_tensor(self._check_slots(slots), device=self.device)]
        return data.cpu().numpy()

    def states(self, slots: np.ndarray) -> np.ndarray:
        """The state each slot's frame and progress describe: the state *after* the step (``next_obs``)."""
        return self.column("next_obs", slots)

    def progress_of(self, slots: np.ndarray) -> np.ndarray:
        """Ground-truth progress after the step, per slot."""
        return self.column("progress", slots)

    def state_tensor(self) -> Tensor:
        """The ``next_obs`` of every valid slot, ``[size, D]``, a view on the device (for state entropy)."""
        self._flush()
        return self._columns["next_obs"][: self.size]

    def sample(self, batch_size: int, generator: torch.Generator, reward: str = "learned") -> Batch:
        """``batch_size`` transitions drawn uniformly with replacement from the valid slots.

        ``generator`` may live on the buffer's device (no copy) or on the CPU
        (the indices are then moved: one small copy).

        Args:
            batch_size: transitions per batch.
            generator: a ``torch.Generator`` on the buffer's device or the CPU.
            reward: which reward column the batch carries: ``"learned"`` or ``"gt"``.
        """
        if reward not in REWARD_COLUMNS:
            raise ConfigError("reward", reward, f"one of {list(REWARD_COLUMNS)}")
        if self.size == 0:
            raise ValueError("ReplayBuffer.sample: the buffer is empty")
        self._flush()
        idx = torch.randint(self.size, (batch_size,), generator=generator, device=generator.device)
        if idx.device != self.device:
            idx = self._to_device(idx)
        c = self._columns
        rewards = c["learned_reward"] if reward == "learned" else c["gt_reward"]
        return Batch(
            obs=c["obs"][idx],
            action=c["action"][idx],
            reward=rewards[idx],
            next_obs=c["next_obs"][idx],
            not_done=1.0 - c["terminated"][idx],
            slots=idx,
        )

    # ------------------------------------------------------------------ relabeling

    def relabel(self, reward_fn: Callable[[np.ndarray], Any], chunk: int = 8192) -> int:
        """Overwrite the learned reward of every valid slot with ``reward_fn(slots)``.

        ``reward_fn`` maps an int64 array of slots to float32 rewards of the same
        length (numpy or torch).  All ``size`` slots are relabeled, also after the
        buffer has wrapped.  Returns the number of slots relabeled.
        """
        if chunk < 1:
            raise ValueError(f"ReplayBuffer.relabel: chunk must be >= 1, got {chunk!r}")
        self._flush()
        column = self._columns["learned_reward"]
        for start in range(0, self.size, chunk):
            slots = np.arange(start, min(start + chunk, self.size), dtype=np.int64)
            values = torch.as_tensor(reward_fn(slots), dtype=torch.float32).to(self.device).reshape(-1)
            if values.shape[0] != len(slots):
                raise ValueError(
                    f"ReplayBuffer.relabel: reward_fn returned {values.shape[0]} rewards for {len(slots)} slots"
                )
            column[start : start + len(slots)] = values
        return self.size

    # ------------------------------------------------------------------ checkpoints

    def state_dict(self) -> dict[str, Any]:
        """Everything but the frames (the FrameStore saves those), as CPU tensors."""
        self._flush()
        return {
            "capacity": self.capacity,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "total_added": self.total_added,
            "columns": {name: col[: self.size].cpu().clone() for name, col in self._columns.items()},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for key in ("capacity", "obs_dim", "act_dim"):
            if state[key] != getattr(self, key):
                raise ValueError(f"ReplayBuffer.load_state_dict: {key}={state[key]} in the state, {getattr(self, key)} here")
        self._staged = []
        self.total_added = int(state["total_added"])
        for name, col in self._columns.items():
            col.zero_()
            col[: self.size] = state["columns"][name].to(self.device)
