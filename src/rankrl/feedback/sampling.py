"""Which frames to ask about: query sampling over the replay buffer.

Every sampler returns an int array ``[M, K]`` of distinct buffer slots per row.

* ``uniform`` (the paper): each query draws K distinct slots uniformly from
  the whole buffer, independently across queries.
* ``state-diverse`` (paper appendix): each query spans different stages of
  progress.  A candidate pool is ordered by a *stage score* and cut into K
  quantile bins; the query takes one slot from each bin.  The stage score is
  the current reward model's prediction once one exists, and before that the
  projection of the state on its first principal component.  Ground-truth
  progress is never used.
* ``disagreement``: among candidate groups, the M whose predicted ranking the
  ensemble members disagree on most (std over members of the probability each
  member gives to the ensemble-mean ordering, the listwise analogue of
  B-Pref's pairwise disagreement).
* ``entropy``: among candidate groups, the M with the highest entropy of the
  Plackett-Luce distribution over orderings under the ensemble-mean scores.
"""

from __future__ import annotations

import itertools
from typing import Callable, Optional

import numpy as np

from rankrl.config import SAMPLINGS
from rankrl.errors import ConfigError

ScoreFn = Callable[[np.ndarray], np.ndarray]
"""Maps buffer slots [N] to member scores [E, N] (the reward ensemble's raw outputs)."""


def uniform_groups(valid_slots: np.ndarray, m: int, k: int, rng: np.random.Generator) -> np.ndarray:
    """M independent groups of K distinct slots, uniformly over ``valid_slots``."""
    if len(valid_slots) < k:
        raise ValueError(f"the buffer holds {len(valid_slots)} frames, fewer than K={k}")
    # Sorting random keys per row gives K distinct items per row with no Python loop.
    keys = rng.random((m, len(valid_slots)))
    picks = np.argpartition(keys, k - 1, axis=1)[:, :k]
    return valid_slots[picks]


def state_diverse_groups(
    pool_slots: np.ndarray,
    m: int,
    k: int,
    rng: np.random.Generator,
    stage_score: np.ndarray | None = None,
    states: np.ndarray | None = None,
) -> np.ndarray:
    """Groups whose K frames come from K different quantile bins of a stage score over a candidate pool.

    ``stage_score`` holds one value per pool slot (reward-model predictions); without it the
    pool's ``states`` are projected on their first principal component.
    """
    if len(pool_slots) < k:
        raise ValueError(f"the candidate pool holds {len(pool_slots)} frames, fewer than K={k}")
    if stage_score is not None:
        score = np.asarray(stage_score, dtype=np.float64)
    elif states is not None:
        x = np.asarray(states, dtype=np.float64)
        x = x - x.mean(axis=0, keepdims=True)
        # First principal direction by SVD of the pool (a thousand x D: cheap).
        _, _, vt = np.linalg.svd(x, full_matrices=False)
        score = x @ vt[0]
    else:
        raise ValueError("state-diverse sampling needs reward scores or states")
    order = pool_slots[np.argsort(score, kind="stable")]
    bins = np.array_split(order, k)
    groups = np.empty((m, k), dtype=np.int64)
    for j, b in enumerate(bins):  # a loop over the K bins, not over items
        groups[:, j] = rng.choice(b, size=m, replace=len(b) < m)
    # Shuffle within rows so the bin order does not leak into the shown positions.
    return np.take_along_axis(groups, rng.random((m, k)).argsort(axis=1), axis=1)


def _log_pl_prob(scores: np.ndarray, order: np.ndarray) -> np.ndarray:
    """log P(order) under Plackett-Luce for scores [..., K] and an ordering [..., K] (best first)."""
    s = np.take_along_axis(scores, order, axis=-1)
    # reverse cumulative log-sum-exp
    rev = np.flip(s, axis=-1)
    lse = np.flip(np.logaddexp.accumulate(rev, axis=-1), axis=-1)
    return (s - lse).sum(axis=-1)


def pl_entropy(scores: np.ndarray) -> np.ndarray:
    """Entropy of the Plackett-Luce distribution over all K! orderings, for scores [G, K].

    Exact enumeration (K! <= 720 for K <= 6), vectorised over groups and orderings.
    """
    g, k = scores.shape
    if k > 6:
        raise ValueError(f"exact PL entropy is enumerated for K <= 6, got K={k}")
    perms = np.array(list(itertools.permutations(range(k))), dtype=np.int64)  # [P, K]
    s = np.broadcast_to(scores[:, None, :], (g, len(perms), k))
    o = np.broadcast_to(perms[None], (g, len(perms), k))
    logp = _log_pl_prob(s, o)  # [G, P]
    return -(np.exp(logp) * logp).sum(axis=1)


def ensemble_disagreement(member_scores: np.ndarray) -> np.ndarray:
    """Std over members of the PL probability of the ensemble-mean ordering; member_scores [E, G, K]."""
    mean_order = np.argsort(-member_scores.mean(axis=0), axis=-1)  # [G, K]
    order = np.broadcast_to(mean_order[None], member_scores.shape)
    probs = np.exp(_log_pl_prob(member_scores, order))  # [E, G]
    return probs.std(axis=0)


def active_groups(
    valid_slots: np.ndarray,
    m: int,
    k: int,
    rng: np.random.Generator,
    pool: int,
    member_scores: ScoreFn,
    criterion: str,
) -> np.ndarray:
    """The M highest-scoring of ``pool // K`` random candidate groups, by disagreement or entropy."""
    n_groups = max(m, pool // k)
    candidates = uniform_groups(valid_slots, n_groups, k, rng)  # [G, K]
    scores = member_scores(candidates.reshape(-1)).reshape(-1, n_groups, k)  # [E, G, K]
    if criterion == "disagreement":
        value = ensemble_disagreement(scores)
    elif criterion == "entropy":
        value = pl_entropy(scores.mean(axis=0))
    else:
        raise ConfigError("loop.sampling", criterion, "'disagreement' or 'entropy'")
    best = np.argsort(-value, kind="stable")[:m]
    return candidates[best]


def sample_queries(
    sampling: str,
    valid_slots: np.ndarray,
    m: int,
    k: int,
    rng: np.random.Generator,
    *,
    pool: int = 1024,
    member_scores: Optional[ScoreFn] = None,
    states: Optional[Callable[[np.ndarray], np.ndarray]] = None,
) -> np.ndarray:
    """Dispatch to the configured sampler; the active ones fall back to uniform until a reward model exists."""
    if sampling not in SAMPLINGS:
        raise ConfigError("loop.sampling", sampling, f"one of {list(SAMPLINGS)}")
    if sampling == "uniform":
        return uniform_groups(valid_slots, m, k, rng)
    if sampling == "state-diverse":
        pool_slots = rng.choice(valid_slots, size=min(pool, len(valid_slots)), replace=False)
        if member_scores is not None:
            return state_diverse_groups(pool_slots, m, k, rng, stage_score=member_scores(pool_slots).mean(axis=0))
        if states is None:
            raise ValueError("state-diverse sampling needs a reward model or a states function")
        return state_diverse_groups(pool_slots, m, k, rng, states=states(pool_slots))
    if member_scores is None:
        return uniform_groups(valid_slots, m, k, rng)
    if sampling == "entropy" and k > 6:
        raise ConfigError("loop.k", k, "K <= 6 for entropy sampling (exact enumeration of K! orderings)")
    return active_groups(valid_slots, m, k, rng, pool, member_scores, sampling)

