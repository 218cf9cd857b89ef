"""Preference losses: Plackett-Luce over rankings, Bradley-Terry over pairs, rank breaking.

All three are pure tensor functions (no I/O, no host synchronisation), vectorised
over the batch of queries.

Conventions
-----------
* ``scores[b, i]`` is the predicted reward of item ``i`` of query ``b``.
* ``ranking[b]`` lists item indices of query ``b`` from best to worst, so
  ``scores.gather(1, ranking)`` is the query's scores in ranked order.
* Bradley-Terry ``label`` is the probability that ``a`` is preferred:
  1 (a preferred), 0 (b preferred), 0.5 (the teacher called them equal).

Plackett-Luce: with ranked scores ``s_1 ≻ ... ≻ s_K`` the likelihood is
``prod_k exp(s_k) / sum_{j>=k} exp(s_j)``, hence

    NLL = sum_{k=1}^{K-1} [ logsumexp(s_k, ..., s_K) - s_k ].

The suffix log-sum-exps are one reverse cumulative ``logcumsumexp``, which is
max-shifted internally and therefore stable for any score magnitude.  The last
term (``k = K``) is identically zero and is left out.

Weak orders (ties).  A teacher may answer with tied groups ("tiers"):
``tiers[b, k]`` is the tier of the item at rank position ``k``, non-decreasing
from 0, with equal values for tied items (a strict ranking is ``0, 1, ..., K-1``).
Plackett-Luce then uses Breslow's approximation, the standard one for tied
event times in Cox regression: every item of a tier is chosen from the same
set, its own tier and all the tiers below it,

    NLL = sum_k [ logsumexp(s_j : tier_j >= tier_k) - s_k ],

which for a strict ranking is the formula above.  Bradley-Terry over a weak
order (:func:`rank_break` with ``tiers``) keeps only the pairs of different
tiers: two tied frames say nothing about which is better.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal, Optional

import torch
import torch.nn.functional as F

from rankrl.errors import lookup

Reduction = Literal["mean", "sum", "none"]
_REDUCTIONS = ("mean", "sum", "none")


def _reduce(values: torch.Tensor, reduction: str) -> torch.Tensor:
    if reduction == "mean":
        return values.mean()
    if reduction == "sum":
        return values.sum()
    if reduction == "none":
        return values
    raise ValueError(f"invalid reduction {reduction!r} (expected one of {list(_REDUCTIONS)})")


def _check_ranking(scores: torch.Tensor, ranking: torch.Tensor) -> None:
    if scores.ndim != 2 or ranking.shape != scores.shape:
        raise ValueError(
            f"scores and ranking must both be [B, K] of the same shape, got {tuple(scores.shape)} "
            f"and {tuple(ranking.shape)}"
        )
    if scores.shape[1] < 2:
        raise ValueError(f"a ranking needs K >= 2 items, got K = {scores.shape[1]}")
    if ranking.dtype != torch.long:
        raise ValueError(f"ranking must be a long (int64) tensor of item indices, got {ranking.dtype}")


def _tier_starts(tiers: torch.Tensor) -> torch.Tensor:
    """long [B, K]: for each rank position, the first position of its tier."""
    k = tiers.shape[1]
    positions = torch.arange(k, device=tiers.device).expand_as(tiers)
    new_tier = torch.ones_like(tiers, dtype=torch.bool)
    new_tier[:, 1:] = tiers[:, 1:] != tiers[:, :-1]
    return torch.where(new_tier, positions, torch.zeros_like(positions)).cummax(dim=1).values


def plackett_luce_log_prob(
    scores: torch.Tensor, ranking: torch.Tensor, tiers: torch.Tensor | None = None
) -> torch.Tensor:
    """Log-probability of each ranking under Plackett-Luce.

    ``ranking`` must hold a permutation of ``0..K-1`` per row and ``tiers`` (if
    given) non-decreasing tier indices per rank position; neither is checked
    here (it would need a host sync); :class:`PreferenceDataset` validates
    labels when they are added.

    Args:
        scores: float [B, K], predicted rewards of the K items of each query.
        ranking: long [B, K], item indices of each query from best to worst.
        tiers: optional long [B, K], the tier of each rank position (Breslow ties); None: strict.

    Returns:
        float [B], the log-probability of each query's ranking (<= 0).

    Raises:
        ValueError: ``scores`` and ``ranking`` (and ``tiers``) are not all [B, K] with K >= 2, or ``ranking`` is not long.
    """
    _check_ranking(scores, ranking)
    ordered = scores.gather(1, ranking)
    suffix_lse = torch.logcumsumexp(ordered.flip(1), dim=1).flip(1)
    if tiers is None:
        return (ordered - suffix_lse)[:, :-1].sum(dim=1)
    if tiers.shape != ranking.shape:
        raise ValueError(f"tiers must be [B, K] like ranking, got {tuple(tiers.shape)} and {tuple(ranking.shape)}")
    return (ordered - suffix_lse.gather(1, _tier_starts(tiers))).sum(dim=1)


def plackett_luce_nll(
    scores: torch.Tensor, ranking: torch.Tensor, reduction: Reduction = "mean", tiers: torch.Tensor | None = None
) -> torch.Tensor:
    """Negative log-likelihood of full rankings under Plackett-Luce.

    Args:
        scores: float [B, K], predicted rewards of the K items of each query.
        ranking: long [B, K], item indices of each query from best to worst.
        reduction: ``mean`` (default: mean over queries), ``sum`` or ``none`` ([B]).
        tiers: optional long [B, K], the tier of each rank position for weak orders
            (see the module docstring); None is a strict ranking.

    Returns:
        The NLL: a scalar for ``mean`` and ``sum``, float [B] for ``none``.

    Raises:
        ValueError: mismatched shapes (as :func:`plackett_luce_log_prob`) or an unknown ``reduction``.
    """
    return _reduce(-plackett_luce_log_prob(scores, ranking, tiers), reduction)


def bradley_terry_nll(
    score_a: torch.Tensor, score_b: torch.Tensor, label: torch.Tensor | float, reduction: Reduction = "mean"
) -> torch.Tensor:
    """Bradley-Terry cross-entropy with ``P(a ≻ b) = sigmoid(score_a - score_b)``.

    Args:
        score_a, score_b: float [B].
        label: [B] (or a scalar) in [0, 1]: 1 when a is preferred, 0 when b is, 0.5 for a tie.
        reduction: ``mean`` (default), ``sum`` or ``none``.

    Returns:
        The cross-entropy: a scalar for ``mean`` and ``sum``, float [B] for ``none``.

    Raises:
        ValueError: ``score_a`` and ``score_b`` differ in shape, or an unknown ``reduction``.
    """
    if score_a.shape != score_b.shape:
        raise ValueError(f"score_a and score_b differ in shape: {tuple(score_a.shape)} vs {tuple(score_b.shape)}")
    target = torch.as_tensor(label, dtype=score_a.dtype, device=score_a.device).expand_as(score_a)
    values = F.binary_cross_entropy_with_logits(score_a - score_b, target, reduction="none")
    return _reduce(values, reduction)


def rank_break(ranking: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The C(K, 2) pairwise relations implied by each ranking.

    Args:
        ranking: long [B, K], item indices best to worst.

    Returns:
        ``(winner, loser)``, each long [B, K(K-1)/2]: item indices such that
        ``winner[b, p]`` is ranked above ``loser[b, p]``.  Pairs are listed in
        the order (1st, 2nd), (1st, 3rd), ..., (2nd, 3rd), ... of rank positions.

    Raises:
        ValueError: ``ranking`` is not [B, K] with K >= 2.
    """
    if ranking.ndim != 2 or ranking.shape[1] < 2:
        raise ValueError(f"ranking must be [B, K] with K >= 2, got shape {tuple(ranking.shape)}")
    k = ranking.shape[1]
    upper, lower = torch.triu_indices(k, k, offset=1, device=ranking.device)
    return ranking[:, upper], ranking[:, lower]


def strict_pairs(tiers: torch.Tensor) -> torch.Tensor:
    """bool [B, K(K-1)/2]: which of :func:`rank_break`'s pairs join different tiers (are real preferences)."""
    k = tiers.shape[1]
    upper, lower = torch.triu_indices(k, k, offset=1, device=tiers.device)
    return tiers[:, upper] != tiers[:, lower]


# --------------------------------------------------------------------------- the reward losses

RankingLoss = Callable[[torch.Tensor, torch.Tensor, Optional[torch.Tensor]], torch.Tensor]
"""``(scores [B, K], ranking [B, K], tiers [B, K] | None) -> loss terms [n]``: how a method learns
from rankings (pairs are always Bradley-Terry, which for K = 2 is every loss here)."""


def plackett_luce_terms(scores: torch.Tensor, ranking: torch.Tensor, tiers: Optional[torch.Tensor]) -> torch.Tensor:
    """One Plackett-Luce NLL per ranking (PL).

    Args:
        scores: [B, K] the items' scores.
        ranking: [B, K] item positions, best first.
        tiers: [B, K] tier per rank position, or None for strict rankings.
    """
    return plackett_luce_nll(scores, ranking, reduction="none", tiers=tiers)


def rank_broken_bradley_terry_terms(
    scores: torch.Tensor, ranking: torch.Tensor, tiers: Optional[torch.Tensor]
) -> torch.Tensor:
    """One Bradley-Terry NLL per pair a ranking orders: its C(K, 2) pairs less the tied ones (BT-Kwise).

    Args:
        scores: [B, K] the items' scores.
        ranking: [B, K] item positions, best first.
        tiers: [B, K] tier per rank position, or None for strict rankings.
    """
    winner, loser = rank_break(ranking)
    values = bradley_terry_nll(scores.gather(1, winner), scores.gather(1, loser), 1.0, reduction="none")
    return values if tiers is None else values[strict_pairs(tiers)]


REWARD_LOSSES: dict[str, RankingLoss] = {
    "pl": plackett_luce_terms,
    "bt": rank_broken_bradley_terry_terms,
}
"""The reward losses by name; a method's ``train_mode`` (:mod:`rankrl.methods`) is one of these keys."""


def reward_loss(name: str) -> RankingLoss:
    """The loss ``name`` names; an unknown one raises :class:`ConfigError` listing the others."""
    return lookup(REWARD_LOSSES, name, "reward loss")
