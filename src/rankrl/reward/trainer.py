"""One trainer for every method: fit an ensemble on all accumulated labels.

Protocol (paper defaults from :class:`~rankrl.config.RewardConfig`):

1. Every label is one *query*: a ranking (K frames) or a pair.  A fraction
   ``val_fraction`` (0.2) of the queries is held out for validation, before
   any resampling, so no member ever trains on a validation query.
2. Each member draws its own bootstrap resample (with replacement, as many
   draws as there are training queries) of the remaining queries.
3. Each member trains with its own Adam (lr 3e-4) on batches of
   ``batch_size`` (40) queries, for up to ``epochs`` (25) epochs, stopping
   after ``patience`` (5) epochs without a lower validation loss; the
   parameters of its best validation epoch are kept.

Mode ``"pl"``: rankings contribute their Plackett-Luce NLL (one term per
query).  Mode ``"bt"``: rankings are rank-broken (:func:`rank_break`) into
their C(K, 2) pairs and contribute the Bradley-Terry NLL of each pair (one
term per pair).  Pairs (with 0/1 or soft 0.5 labels) contribute the BT NLL in
either mode, which for K = 2 *is* the PL NLL.  A batch is 40 queries in both
modes, so PL and BT-Kwise take the same number of gradient steps.

Batches hold queries of one kind and size, so rankings of different K (a
resumed run with a new K) and pairs can share one dataset.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from rankrl.buffer.frames import decode_jpegs
from rankrl.config import RewardConfig
from rankrl.reward.dataset import PreferenceDataset
from rankrl.reward.losses import REWARD_LOSSES, bradley_terry_nll, rank_break, strict_pairs


def kendall_tau(
    pred: Sequence[float] | np.ndarray, progress: Sequence[float] | np.ndarray, resolution: float = 1e-6
) -> float:
    """Kendall's tau between predicted reward and ground-truth progress, over the pairs progress orders.

    ``(concordant - discordant) / (pairs whose progress differs)``: 1 when the
    reward orders every such pair like progress, -1 when it reverses them all,
    about 0 for an unrelated reward; pairs the reward ties count as neither.
    Progress is snapped to multiples of ``resolution`` first, so the
    simulator's float noise at rest (1e-14) is a tie, not an order.

    Why not tau-b: its denominator also counts pairs of *equal* progress that
    the reward separates.  Buffers hold many frames at progress 0 (different
    episodes, different object positions, so different rewards), and tau-b of
    even a perfect continuous reward is then capped at
    sqrt(1 - tied pairs / all pairs), e.g. 0.75 at 45 % tied pairs.  This is
    Somers' D of reward given progress, and it matches the label audit's
    Kendall tau, (C - D) / (C + D), whenever the reward has no ties.  Computed
    in O(N log N) from scipy's tau-b.  NaN when no pair has different progress.

    Args:
        pred: predicted rewards [N].
        progress: ground-truth progress [N].
        resolution: progress differences below this are ties.
    """
    from scipy.stats import kendalltau

    a = np.asarray(pred, dtype=np.float64).reshape(-1)
    b = np.asarray(progress, dtype=np.float64).reshape(-1)
    if a.shape != b.shape:
        raise ValueError(f"pred and progress differ in length: {a.shape[0]} vs {b.shape[0]}")
    if not resolution > 0:
        raise ValueError(f"resolution must be positive, got {resolution!r}")
    b = np.round(b / resolution)
    n = a.shape[0]
    pairs = n * (n - 1) / 2
    tied = lambda x: float(sum(c * (c - 1) / 2 for c in np.unique(x, return_counts=True)[1]))
    ordered_by_progress = pairs - tied(b)
    ordered_by_pred = pairs - tied(a)
    if ordered_by_progress == 0:
        return float("nan")
    if ordered_by_pred == 0:
        return 0.0
    tau_b = float(kendalltau(a, b).statistic)  # (C - D) / sqrt(ordered_by_pred * ordered_by_progress)
    return tau_b * math.sqrt(ordered_by_pred * ordered_by_progress) / ordered_by_progress


# --------------------------------------------------------------------------- input cache


class InputCache:
    """The decoded inputs of labelled frames, keyed by uid, kept on the training device.

    Images are kept as HWC uint8 at the reward resolution, decoded once (not
    once per epoch) with the frame store's :func:`~rankrl.buffer.frames.decode_jpegs`,
    so training sees the same pixels relabeling does; states as float32.  Frame uids are unique within a run, so
    an entry never goes stale; the cache only grows.
    """

    def __init__(self, kind: str, device: torch.device, image_size: int | None = None, obs_dim: int | None = None):
        self.kind = kind
        self.device = device
        self.image_size = image_size
        self.obs_dim = obs_dim
        self._sorted_uids = np.zeros(0, np.int64)
        self._sorted_rows = np.zeros(0, np.int64)
        self._data: torch.Tensor | None = None
        self._size = 0
        self._uid_rank = np.zeros(0, np.int64)

    def __len__(self) -> int:
        return self._size

    @property
    def data(self) -> torch.Tensor:
        """All cached inputs, rows 0..len-1."""
        assert self._data is not None, "the cache is empty"
        return self._data[: self._size]

    def update(self, dataset: PreferenceDataset, chunk: int = 512) -> int:
        """Decode and add the dataset's frames not cached yet; returns how many were added."""
        uids = dataset.uids()
        new = uids[~np.isin(uids, self._sorted_uids)]
        for start in range(0, len(new), chunk):
            part = new[start : start + chunk]
            raw = dataset.inputs(part)
            if self.kind == "image":
                arr = torch.from_numpy(decode_jpegs(raw, self.image_size))  # type: ignore[arg-type]
            else:
                arr = torch.from_numpy(np.asarray(raw, np.float32))
            self._append(part, arr.to(self.device))
        return len(new)

    def rows(self, uids: np.ndarray) -> np.ndarray:
        """Cache rows of ``uids`` (int64, same shape); every uid must be cached."""
        flat = np.asarray(uids, dtype=np.int64).reshape(-1)
        pos = np.searchsorted(self._sorted_uids, flat)
        pos = np.minimum(pos, max(len(self._sorted_uids) - 1, 0))
        if len(self._sorted_uids) == 0 or not np.array_equal(self._sorted_uids[pos], flat):
            missing = flat[(len(self._sorted_uids) == 0) | (self._sorted_uids[pos] != flat)]
            raise KeyError(f"uids not in the input cache: {missing[:10].tolist()}")
        return self._sorted_rows[pos].reshape(np.shape(uids))

    def _append(self, uids: np.ndarray, values: torch.Tensor) -> None:
        n = len(uids)
        if self._data is None or self._size + n > self._data.shape[0]:
            capacity = max(2 * (self._data.shape[0] if self._data is not None else 0), self._size + n, 64)
            grown = torch.empty((capacity, *values.shape[1:]), dtype=values.dtype, device=self.device)
            if self._data is not None:
                grown[: self._size] = self._data[: self._size]
            self._data = grown
        self._data[self._size : self._size + n] = values
        all_uids = np.concatenate([self._sorted_uids, uids])
        all_rows = np.concatenate([self._sorted_rows, np.arange(self._size, self._size + n)])
        order = np.argsort(all_uids, kind="stable")
        self._sorted_uids, self._sorted_rows = all_uids[order], all_rows[order]
        self._size += n
        self._uid_rank = np.empty(self._size, np.int64)
        self._uid_rank[self._sorted_rows] = np.arange(self._size)

    def in_uid_order(self, rows: torch.Tensor) -> torch.Tensor:
        """``rows`` sorted by their frames' uids.

        A resumed run rebuilds its cache in one pass, so its rows are laid out
        differently from the uninterrupted run's; a batch put in uid order is the same
        batch in both, and so scores to the same bits.
        """
        rank = torch.as_tensor(self._uid_rank[rows.cpu().numpy()])
        return rows[torch.argsort(rank).to(rows.device)]


# --------------------------------------------------------------------------- queries


@dataclass
class QueryGroup:
    """Queries of one kind and size, as cache rows on the device."""

    kind: str  # "ranking" or "pair"
    rows: torch.Tensor  # long [n, K]: cache rows of the items, in the order shown
    ranking: torch.Tensor  # long [n, K]: item positions best -> worst (pairs: [0, 1])
    label: torch.Tensor | None  # float [n]: P(first item preferred), pairs only
    tiers: torch.Tensor | None = None  # long [n, K]: tier per rank position, rankings only

    def __post_init__(self) -> None:
        k = self.ranking.shape[1]
        self.strict = self.tiers is None or bool((self.tiers == torch.arange(k, device=self.tiers.device)).all())

    def __len__(self) -> int:
        return self.rows.shape[0]


def build_groups(dataset: PreferenceDataset, cache: InputCache) -> list[QueryGroup]:
    """The dataset's rankings (one group per K) and pairs, mapped to cache rows."""
    device = cache.device
    as_long = lambda a: torch.as_tensor(np.asarray(a, np.int64), device=device)
    groups = [
        QueryGroup("ranking", as_long(cache.rows(t.uids)), as_long(t.order), None, as_long(t.tiers))
        for _, t in sorted(dataset.ranking_tables().items())
    ]
    pairs = dataset.pair_table()
    if len(pairs.label):
        n = len(pairs.label)
        groups.append(
            QueryGroup(
                "pair",
                as_long(cache.rows(pairs.uids)),
                as_long(np.tile([0, 1], (n, 1))),
                torch.as_tensor(pairs.label, dtype=torch.float32, device=device),
            )
        )
    return groups


def query_loss(
    group: QueryGroup, idx: torch.Tensor, scores: torch.Tensor, mode: str, logit_scale: float = 1.0
) -> tuple[torch.Tensor, int]:
    """(sum of loss terms, number of terms) for queries ``idx`` of ``group`` with item scores [B, K].

    The likelihoods see ``logit_scale * scores`` (``reward.logit_scale``).

    Args:
        group: queries of one kind and size.
        idx: which of the group's queries.
        scores: [B, K] the items' scores, in the order shown.
        mode: the reward loss, a key of :data:`~rankrl.reward.losses.REWARD_LOSSES` (rankings only).
        logit_scale: factor on the scores inside the likelihood (``reward.logit_scale``).
    """
    if logit_scale != 1.0:
        scores = scores * logit_scale
    if group.kind == "pair":
        assert group.label is not None
        values = bradley_terry_nll(scores[:, 0], scores[:, 1], group.label[idx], reduction="none")
    else:
        values = REWARD_LOSSES[mode](scores, group.ranking[idx], _tiers(group, idx))
    return values.sum(), values.numel()


def _tiers(group: QueryGroup, idx: torch.Tensor) -> torch.Tensor | None:
    """The tiers of queries ``idx``, or None when the whole group is strict (the fast path)."""
    if group.tiers is None or group.strict:
        return None
    return group.tiers[idx]


def pairwise_accuracy(groups: list[QueryGroup], ids: np.ndarray, row_scores: torch.Tensor) -> float:
    """Fraction of labelled pairwise relations (all C(K,2) of a ranking; non-tie pairs) the scores agree with.

    ``row_scores[r]`` is the score of cache row ``r``; equal scores count as half right.

    Args:
        groups: the dataset's query groups.
        ids: global query ids to score.
        row_scores: [cache rows] the member's (or ensemble's) score of each cached frame.
    """
    offsets = _offsets(groups)
    correct = torch.zeros((), dtype=torch.float64, device=row_scores.device)
    total = 0
    for g, local in _split_by_group(ids, offsets):
        group = groups[g]
        idx = torch.as_tensor(local, device=row_scores.device)
        scores = row_scores[group.rows[idx]]
        if group.kind == "ranking":
            winner, loser = rank_break(group.ranking[idx])
            diff = scores.gather(1, winner) - scores.gather(1, loser)
            tiers = _tiers(group, idx)
            if tiers is not None:
                diff = diff[strict_pairs(tiers)]
        else:
            assert group.label is not None
            label = group.label[idx]
            keep = label != 0.5
            diff = torch.where(label > 0.5, 1.0, -1.0)[keep] * (scores[keep, 0] - scores[keep, 1])
        correct = correct + (diff > 0).sum() + 0.5 * (diff == 0).sum()
        total += diff.numel()
    return float(correct / total) if total else float("nan")


def _offsets(groups: list[QueryGroup]) -> np.ndarray:
    return np.concatenate([[0], np.cumsum([len(g) for g in groups])]).astype(np.int64)


def _split_by_group(ids: np.ndarray, offsets: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """Global query ids -> [(group, local indices)], keeping the ids' order within each group."""
    group_of = np.searchsorted(offsets, ids, side="right") - 1
    return [
        (g, ids[group_of == g] - offsets[g]) for g in range(len(offsets) - 1) if (group_of == g).any()
    ]


def _validation_size_bounds(n: int, val_fraction: float) -> tuple[int, int]:
    """The fewest and most of ``n`` queries the validation side may hold: one query on each
    side when there are two or more and ``val_fraction > 0``, else none in validation."""
    if n < 1:
        raise ValueError("the preference dataset has no labels to fit")
    return (1, n - 1) if val_fraction > 0 and n >= 2 else (0, 0)


def split_queries(n: int, val_fraction: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(train ids, val ids): a random ``val_fraction`` of ``n`` queries, at least one each when n >= 2 and fraction > 0.

    Args:
        n: queries in the dataset.
        val_fraction: the share held out for validation.
        rng: the fit's generator.
    """
    low, high = _validation_size_bounds(n, val_fraction)
    n_val = min(max(round(val_fraction * n), low), high)
    perm = rng.permutation(n)
    return np.sort(perm[n_val:]), np.sort(perm[:n_val])


def fixed_split(groups: Sequence[QueryGroup], val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(train ids, val ids) that never move: query ``i`` of a group draws ``u_i`` from a stream of its own.

    Every (kind, K) group has its own stream, seeded by ``seed``, and its queries only
    ever get appended, so a query keeps its ``u`` and its side as the dataset grows: the
    validation set of a later fit contains that of an earlier one.  At least one query
    lands on each side when there are two or more.

    Args:
        groups: the dataset's query groups.
        val_fraction: the share held out for validation.
        seed: seeds each group's stream (the model's seed).
    """
    draws = [
        np.random.default_rng([seed, 0 if g.kind == "ranking" else 1, int(g.rows.shape[1])]).random(len(g.rows))
        for g in groups
    ]
    u = np.concatenate(draws) if draws else np.zeros(0)
    low, high = _validation_size_bounds(len(u), val_fraction)
    is_val = (u < val_fraction) if high > 0 else np.zeros(len(u), dtype=bool)
    if is_val.sum() < low:  # the queries with the smallest draws join it first
        is_val[int(np.argmin(u))] = True
    if is_val.sum() > high:  # and those with the largest leave it first
        is_val[int(np.argmax(u))] = False
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)


# --------------------------------------------------------------------------- training


@dataclass
class MemberResult:
    train_loss: float
    val_loss: float
    epochs: int
    best_epoch: int


Preprocess = Callable[[torch.Tensor], torch.Tensor]


def score_rows(member: nn.Module, cache: InputCache, rows: torch.Tensor, preprocess: Preprocess, chunk: int) -> torch.Tensor:
    """Scores of cache ``rows`` [n] (no grad), in chunks of ``chunk`` frames.

    Args:
        member: one reward network.
        cache: the decoded inputs of the labelled frames.
        rows: cache rows to score.
        preprocess: cache entries -> the network's input.
        chunk: frames per forward pass.
    """
    with torch.inference_mode():
        parts = [member(preprocess(cache.data[rows[i : i + chunk]])) for i in range(0, len(rows), chunk)]
    return torch.cat(parts) if parts else torch.zeros(0, device=cache.device)


@torch.inference_mode()
def evaluate_loss(
    member: nn.Module, groups: list[QueryGroup], ids: np.ndarray, mode: str, cache: InputCache,
    preprocess: Preprocess, chunk: int, logit_scale: float = 1.0,
) -> float:
    """Mean loss term over queries ``ids``, scoring each distinct frame once.

    Args:
        member: one reward network.
        groups: the dataset's query groups.
        ids: global query ids to evaluate.
        mode: the reward loss (see :func:`query_loss`).
        cache: the decoded inputs of the labelled frames.
        preprocess: cache entries -> the network's input.
        chunk: frames per forward pass.
        logit_scale: factor on the scores inside the likelihood.
    """
    split = _split_by_group(ids, _offsets(groups))
    device = cache.device
    needed = cache.in_uid_order(
        torch.unique(torch.cat([groups[g].rows[torch.as_tensor(l, device=device)].reshape(-1) for g, l in split])))
    row_scores = torch.zeros(len(cache), device=device)
    row_scores[needed] = score_rows(member, cache, needed, preprocess, chunk)
    total, count = torch.zeros((), device=device), 0
    for g, local in split:
        idx = torch.as_tensor(local, device=device)
        s, c = query_loss(groups[g], idx, row_scores[groups[g].rows[idx]], mode, logit_scale)
        total, count = total + s, count + c
    return float(total / count)


def train_member(
    member: nn.Module,
    groups: list[QueryGroup],
    train_ids: np.ndarray,
    val_ids: np.ndarray,
    mode: str,
    config: RewardConfig,
    cache: InputCache,
    preprocess: Preprocess,
    rng: np.random.Generator,
    eval_chunk: int | None = None,
) -> MemberResult:
    """Train one member on ``train_ids`` (a bootstrap resample, repeats allowed) with early stopping on ``val_ids``.

    Leaves ``member`` with the parameters of its best validation epoch (the
    last epoch when there is no validation set).  ``eval_chunk``: frames per
    forward pass when scoring validation frames (default ``inference_batch_size``).

    Args:
        member: the reward network to train (in place).
        groups: the dataset's query groups.
        train_ids: the member's bootstrap resample of the training queries.
        val_ids: the validation queries (early stopping).
        mode: the reward loss (see :func:`query_loss`).
        config: batch size, learning rate, epochs, patience.
        cache: the decoded inputs of the labelled frames.
        preprocess: cache entries -> the network's input.
        rng: shuffles the batches.
        eval_chunk: frames per forward pass when validating (default ``config.inference_batch_size``).
    """
    device = cache.device
    offsets = _offsets(groups)
    optimizer = torch.optim.Adam(member.parameters(), lr=config.lr)
    best = MemberResult(math.nan, math.inf, 0, 0)
    best_state = None
    stale = 0
    epoch = 0
    for epoch in range(1, config.epochs + 1):
        member.train()
        batches = [
            (g, torch.as_tensor(local[i : i + config.batch_size], device=device))
            for g, local in _split_by_group(rng.permutation(train_ids), offsets)
            for i in range(0, len(local), config.batch_size)
        ]
        epoch_sum, epoch_count = torch.zeros((), device=device), 0
        for b in rng.permutation(len(batches)):
            g, idx = batches[b]
            rows = groups[g].rows[idx]
            scores = member(preprocess(cache.data[rows.reshape(-1)])).view(rows.shape)
            loss_sum, count = query_loss(groups[g], idx, scores, mode, config.logit_scale)
            optimizer.zero_grad(set_to_none=True)
            (loss_sum / count).backward()
            optimizer.step()
            epoch_sum, epoch_count = epoch_sum + loss_sum.detach(), epoch_count + count
        train_loss = float(epoch_sum / epoch_count)  # one host sync per epoch

        member.eval()
        if len(val_ids) == 0:
            best = MemberResult(train_loss, math.nan, epoch, epoch)
            continue
        chunk = eval_chunk or config.inference_batch_size
        val_loss = evaluate_loss(member, groups, val_ids, mode, cache, preprocess, chunk, config.logit_scale)
        if val_loss < best.val_loss:
            best = MemberResult(train_loss, val_loss, epoch, epoch)
            best_state = {k: v.detach().clone() for k, v in member.state_dict().items()}
            stale = 0
        else:
            stale += 1
            if stale >= config.patience:
                break
    if best_state is not None:
        member.load_state_dict(best_state)
    member.eval()
    return MemberResult(best.train_loss, best.val_loss, epoch, best.best_epoch)


def fit_ensemble(
    members: Sequence[nn.Module],
    dataset: PreferenceDataset,
    mode: str,
    config: RewardConfig,
    cache: InputCache,
    preprocess: Preprocess,
    rng: np.random.Generator,
    eval_chunk: int | None = None,
    split_seed: int = 0,
) -> tuple[dict, list[QueryGroup], np.ndarray]:
    """Fit every member (own bootstrap resample) on all labels.  Returns (metrics, groups, val ids).

    ``config.val_split`` picks the validation queries: ``resample`` from ``rng``, ``fixed``
    with :func:`fixed_split` and ``split_seed``.

    Args:
        members: the reward networks (trained in place).
        dataset: all labels so far.
        mode: the reward loss (see :func:`query_loss`).
        config: the reward settings (``val_fraction``, ``val_split``, training).
        cache: the decoded inputs of the labelled frames (updated here).
        preprocess: cache entries -> the network's input.
        rng: the fit's generator (split, bootstraps, batches).
        eval_chunk: frames per forward pass when validating.
        split_seed: seeds the ``fixed`` validation split.
    """
    start = time.perf_counter()
    cache.update(dataset)
    groups = build_groups(dataset, cache)
    n = int(_offsets(groups)[-1])
    if config.val_split == "fixed":
        train_ids, val_ids = fixed_split(groups, config.val_fraction, split_seed)
    else:
        train_ids, val_ids = split_queries(n, config.val_fraction, rng)
    results = []
    for member in members:
        boot = rng.choice(train_ids, size=len(train_ids), replace=True)
        results.append(train_member(member, groups, boot, val_ids, mode, config, cache, preprocess, rng, eval_chunk))
    metrics = {
        "mode": mode,
        "train_loss": float(np.mean([r.train_loss for r in results])),
        "val_loss": float(np.mean([r.val_loss for r in results])) if len(val_ids) else math.nan,
        "epochs": max(r.epochs for r in results),
        "member_epochs": [r.epochs for r in results],
        "best_epochs": [r.best_epoch for r in results],
        "num_train": len(train_ids),
        "num_val": len(val_ids),
        "num_frames": len(cache),
        "train_seconds": time.perf_counter() - start,
    }
    return metrics, groups, val_ids
