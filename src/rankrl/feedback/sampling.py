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
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from rankrl.errors import ConfigError, lookup

ScoreFn = Callable[[np.ndarray], np.ndarray]
"""Maps buffer slots [N] to member scores [E, N] (the reward ensemble's raw outputs)."""


def uniform_groups(valid_slots: np.ndarray, m: int, k: int, rng: np.random.Generator) -> np.ndarray:
    """M independent groups of K distinct slots, uniformly over ``valid_slots``.

    Args:
        valid_slots: the buffer slots to draw from.
        m: queries.
        k: frames per query.
        rng: the run's generator.
    """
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

    Args:
        pool_slots: the candidate pool's slots.
        m: queries.
        k: frames per query (and bins).
        rng: the run's generator.
        stage_score: one score per pool slot (the reward model's predictions), or None.
        states: the pool's states [P, D], used when there is no ``stage_score``.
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
    criterion: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """The M highest-scoring of ``pool // K`` random candidate groups.

    Args:
        valid_slots: the buffer slots to draw from.
        m: queries to return.
        k: frames per query.
        rng: the run's generator.
        pool: candidate frames (``pool // K`` groups, at least M).
        member_scores: the reward ensemble's raw scores of slots.
        criterion: member scores [E, G, K] -> one value per group [G]; the largest are kept.
    """
    n_groups = max(m, pool // k)
    candidates = uniform_groups(valid_slots, n_groups, k, rng)  # [G, K]
    scores = member_scores(candidates.reshape(-1)).reshape(-1, n_groups, k)  # [E, G, K]
    best = np.argsort(-criterion(scores), kind="stable")[:m]
    return candidates[best]


# --------------------------------------------------------------------------- the samplings by name


@dataclass(frozen=True)
class Candidates:
    """What a sampling may draw from: the buffer's frames and, once fitted, the reward model."""

    valid_slots: np.ndarray
    m: int
    """Queries to return."""
    k: int
    """Frames per query."""
    rng: np.random.Generator
    pool: int = 1024
    """Candidate frames the non-uniform samplings choose from (``loop.candidate_pool``)."""
    member_scores: Optional[ScoreFn] = None
    """The reward ensemble's raw scores of slots; None until a reward model is fitted."""
    states: Optional[Callable[[np.ndarray], np.ndarray]] = None
    """The states of slots (state-diverse sampling before a reward model exists)."""


Sampling = Callable[[Candidates], np.ndarray]
"""Candidates -> int [M, K]: K distinct buffer slots per query."""


def sample_uniform(c: Candidates) -> np.ndarray:
    """The paper's sampling: K distinct frames drawn uniformly, independently per query."""
    return uniform_groups(c.valid_slots, c.m, c.k, c.rng)


def sample_state_diverse(c: Candidates) -> np.ndarray:
    """One frame from each of K stage bins of a candidate pool (reward scores, else the states' first PC)."""
    pool_slots = c.rng.choice(c.valid_slots, size=min(c.pool, len(c.valid_slots)), replace=False)
    if c.member_scores is not None:
        return state_diverse_groups(pool_slots, c.m, c.k, c.rng, stage_score=c.member_scores(pool_slots).mean(axis=0))
    if c.states is None:
        raise ValueError("state-diverse sampling needs a reward model or a states function")
    return state_diverse_groups(pool_slots, c.m, c.k, c.rng, states=c.states(pool_slots))


def sample_disagreement(c: Candidates) -> np.ndarray:
    """The candidate groups whose ordering the ensemble members disagree on most (uniform before a fit)."""
    if c.member_scores is None:
        return sample_uniform(c)
    return active_groups(c.valid_slots, c.m, c.k, c.rng, c.pool, c.member_scores, ensemble_disagreement)


def sample_entropy(c: Candidates) -> np.ndarray:
    """The candidate groups of highest Plackett-Luce entropy under the ensemble mean (uniform before a fit)."""
    if c.member_scores is None:
        return sample_uniform(c)
    if c.k > 6:
        raise ConfigError("loop.k", c.k, "K <= 6 for entropy sampling (exact enumeration of K! orderings)")
    return active_groups(
        c.valid_slots, c.m, c.k, c.rng, c.pool, c.member_scores, lambda scores: pl_entropy(scores.mean(axis=0))
    )


SAMPLINGS: dict[str, Sampling] = {
    "uniform": sample_uniform,
    "state-diverse": sample_state_diverse,
    "disagreement": sample_disagreement,
    "entropy": sample_entropy,
}
"""The query samplings by name: ``loop.sampling``'s allowed values (see the module docstring)."""


def sampling(name: str) -> Sampling:
    """The sampling ``name`` names; an unknown one raises :class:`ConfigError` listing the others."""
    return lookup(SAMPLINGS, name, "loop.sampling")


def sample_queries(
    name: str,
    valid_slots: np.ndarray,
    m: int,
    k: int,
    rng: np.random.Generator,
    *,
    pool: int = 1024,
    member_scores: Optional[ScoreFn] = None,
    states: Optional[Callable[[np.ndarray], np.ndarray]] = None,
) -> np.ndarray:
    """M queries of K distinct buffer slots, by the sampling ``name`` (a key of :data:`SAMPLINGS`).

    Args:
        name: the sampling (``loop.sampling``).
        valid_slots: the buffer slots to draw from.
        m: queries to return.
        k: frames per query.
        rng: the run's generator.
        pool: candidate frames the non-uniform samplings choose from.
        member_scores: the reward ensemble's raw scores of slots, once a reward model is fitted;
            the active samplings fall back to uniform without it.
        states: the states of slots (state-diverse sampling before a reward model exists).

    Returns:
        int [M, K] buffer slots.
    """
    return sampling(name)(Candidates(valid_slots, m, k, rng, pool, member_scores, states))
