"""PEBBLE's state-entropy intrinsic reward for the unsupervised warm-up (Algorithm 1).

The reward of a state is its distance to its k-th nearest neighbour among the
buffer's states (a particle estimate of state entropy: sparse regions give
large distances), divided by a running standard deviation of those distances.
As in PEBBLE the mean is tracked but not subtracted, so the reward stays
positive; unlike PEBBLE the running statistics use a correct parallel update
(Chan et al.), checked against numpy in ``tests/rl/test_entropy.py``.

No teacher, no reward model and no ground-truth reward are involved.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import torch
from torch import Tensor

if TYPE_CHECKING:
    from rankrl.buffer.replay import Batch, ReplayBuffer


class RunningMeanStd:
    """Mean and population variance of every value seen so far, merged batch by batch.

    The merge of two sets (a: seen so far, b: new batch) is exact:
    ``mean = mean_a + delta * n_b / n`` and ``M2 = M2_a + M2_b + delta^2 * n_a * n_b / n``
    with ``delta = mean_b - mean_a``.  Statistics live on the data's device in
    float64 and are never read back to the host while updating.
    """

    def __init__(self, device: torch.device | str = "cpu"):
        self.count = torch.zeros((), dtype=torch.float64, device=device)
        self.mean = torch.zeros((), dtype=torch.float64, device=device)
        self.m2 = torch.zeros((), dtype=torch.float64, device=device)

    def to(self, device: torch.device | str) -> RunningMeanStd:
        self.count, self.mean, self.m2 = (t.to(device) for t in (self.count, self.mean, self.m2))
        return self

    @torch.no_grad()
    def update(self, values: Tensor) -> None:
        """Merge a batch of values (any shape; every element counts once)."""
        x = values.detach().reshape(-1).to(torch.float64)
        n_b = x.numel()
        if n_b == 0:
            return
        mean_b = x.mean()
        m2_b = (x - mean_b).pow(2).sum()
        n = self.count + n_b
        delta = mean_b - self.mean
        self.mean = self.mean + delta * (n_b / n)
        self.m2 = self.m2 + m2_b + delta.pow(2) * (self.count * n_b / n)
        self.count = n

    @property
    def var(self) -> Tensor:
        """Population variance (0 before any data)."""
        return self.m2 / self.count.clamp(min=1.0)

    @property
    def std(self) -> Tensor:
        return self.var.sqrt()

    def state_dict(self) -> dict[str, Tensor]:
        return {"count": self.count.cpu(), "mean": self.mean.cpu(), "m2": self.m2.cpu()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        device = self.count.device
        self.count = torch.as_tensor(state["count"], dtype=torch.float64).to(device)
        self.mean = torch.as_tensor(state["mean"], dtype=torch.float64).to(device)
        self.m2 = torch.as_tensor(state["m2"], dtype=torch.float64).to(device)


@torch.no_grad()
def knn_distance(batch_obs: Tensor, buffer_obs: Tensor, k: int, chunk: int = 8192) -> Tensor:
    """Distance from each of ``batch_obs [B, D]`` to its k-th nearest neighbour in ``buffer_obs [N, D]``.

    The batch states are expected to be rows of the buffer, so the nearest
    "neighbour" at distance 0 is the point itself and is skipped: we take the
    (k+1)-th smallest distance, as PEBBLE does.  The buffer is scanned in
    chunks, keeping the k+1 smallest distances seen so far, so memory stays
    ``B x chunk`` instead of ``B x N``.  With fewer than k+1 buffer states the
    largest available neighbour rank is used.

    Args:
        batch_obs: [B, D] states (rows of the buffer).
        buffer_obs: [N, D] the reference states.
        k: which neighbour (PEBBLE: 5).
        chunk: buffer rows compared at a time.
    """
    return _knn(batch_obs, buffer_obs, k, chunk, with_rows=False)[0]


@torch.no_grad()
def knn_neighbour(batch_obs: Tensor, buffer_obs: Tensor, k: int, chunk: int = 8192) -> tuple[Tensor, Tensor]:
    """(distance, buffer row) of each batch state's k-th nearest neighbour, as :func:`knn_distance` picks it.

    The row lets an analysis ask *which* dimensions make a state novel
    (``scripts/warmup_exploration.py``).

    Args:
        batch_obs: [B, D] states (rows of the buffer).
        buffer_obs: [N, D] the reference states.
        k: which neighbour.
        chunk: buffer rows compared at a time.
    """
    distance, rows = _knn(batch_obs, buffer_obs, k, chunk, with_rows=True)
    assert rows is not None
    return distance, rows


def _knn(batch_obs: Tensor, buffer_obs: Tensor, k: int, chunk: int, with_rows: bool) -> tuple[Tensor, Tensor | None]:
    """The scan behind both: the k-th neighbour's distance, and its row only when asked
    (the warm-up's reward, called at every update, needs no rows)."""
    if batch_obs.ndim != 2 or buffer_obs.ndim != 2 or batch_obs.shape[1] != buffer_obs.shape[1]:
        raise ValueError(
            f"knn_distance needs batch_obs [B, D] and buffer_obs [N, D]; got {tuple(batch_obs.shape)} "
            f"and {tuple(buffer_obs.shape)}"
        )
    n = buffer_obs.shape[0]
    if n == 0:
        raise ValueError("knn_distance needs at least one buffer state")
    rank = min(k + 1, n)  # 1-based rank of the neighbour we want
    x = batch_obs.to(buffer_obs.dtype)
    best = x.new_full((x.shape[0], 0), float("inf"))
    best_rows = torch.zeros((x.shape[0], 0), dtype=torch.long, device=x.device) if with_rows else None
    for start in range(0, n, chunk):
        d = torch.cdist(x, buffer_obs[start : start + chunk])
        merged = torch.cat([best, d], dim=1)
        top = merged.topk(min(rank, merged.shape[1]), dim=1, largest=False, sorted=True)
        best = top.values
        if best_rows is not None:
            rows = torch.arange(start, start + d.shape[1], device=x.device).expand(x.shape[0], -1)
            best_rows = torch.cat([best_rows, rows], dim=1).gather(1, top.indices)
    return best[:, rank - 1], None if best_rows is None else best_rows[:, rank - 1]


class StateEntropyReward:
    """PEBBLE's intrinsic reward: k-NN distance to the buffer, divided by a running std.

    ``reward = knn_distance(batch_obs, buffer_obs, k) / max(std, eps)`` where
    ``std`` is the running standard deviation of all k-NN distances computed so
    far, this batch included (the statistics are updated first).
    """

    def __init__(self, k: int = 5, chunk: int = 8192, eps: float = 1e-8):
        if not isinstance(k, int) or isinstance(k, bool) or k < 1:
            raise ValueError(f"StateEntropyReward: k must be an integer >= 1, got {k!r}")
        if chunk < 1:
            raise ValueError(f"StateEntropyReward: chunk must be >= 1, got {chunk!r}")
        self.k = k
        self.chunk = chunk
        self.eps = eps
        self.stats = RunningMeanStd()

    @torch.no_grad()
    def __call__(self, batch_obs: Tensor, buffer_obs: Tensor) -> Tensor:
        """Intrinsic reward ``[B]`` (float32, on the inputs' device) for the batch states."""
        dist = knn_distance(batch_obs, buffer_obs, self.k, self.chunk)
        if self.stats.count.device != dist.device:
            self.stats.to(dist.device)
        self.stats.update(dist)
        return (dist / self.stats.std.clamp(min=self.eps).to(dist.dtype)).float()

    def state_dict(self) -> dict[str, Any]:
        return {"k": self.k, "stats": self.stats.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["k"] != self.k:
            raise ValueError(f"StateEntropyReward.load_state_dict: k={state['k']} in the state, {self.k} here")
        self.stats.load_state_dict(state["stats"])


def intrinsic_batch(
    buffer: ReplayBuffer, batch_size: int, generator: torch.Generator, entropy: StateEntropyReward
) -> Batch:
    """A warm-up minibatch: uniform from the buffer, rewarded by state entropy only.

    The reward of a transition is the entropy reward of the state it reaches
    (``next_obs``), measured against every ``next_obs`` in the buffer, so the
    sampled state is itself in the reference set and k+1 skips it exactly.
    The buffer's ground-truth and learned reward columns are not read.

    Args:
        buffer: the replay buffer.
        batch_size: transitions per batch.
        generator: the run's sampling generator.
        entropy: the running state-entropy reward.
    """
    batch = buffer.sample(batch_size, generator, reward="learned")
    return batch.with_reward(entropy(batch.next_obs, buffer.state_tensor()))
