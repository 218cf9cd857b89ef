"""Simulated teacher: ranks frames by their ground-truth progress, with B-Pref-style noise for lists.

Noise models, applied in this order (each off unless configured):

1. **skip** (``skip_threshold``): abstain when no frame's progress exceeds the threshold.
2. **equal** (``equal_threshold``): when two frames' progress differs by less than the
   threshold, a pair query becomes a tie (label 0.5) and a list query (or an RL-VLM-F
   query, whose -1 means "no preference") abstains, because a complete strict ranking
   would be a guess.  For lists the test is on any two frames (adjacent in the true order).
3. **rational** (``beta`` is None): sort by progress, best first; frames of equal progress
   (up to the audit's tolerance, 1e-6) are ordered by the prompt's cue where the task's
   prompt names one and ``prompt_cues`` is on (Button Press: fingertips closer to the
   button first, see :func:`rankrl.envs.tasks.prompt_cue`).  Frames still equal are
   *tied*, and ``ties`` decides: ``weak`` answers a weak order (tied frames share a tier;
   a pair becomes a tie; a list, or an RL-VLM-F pair, whose frames all tie abstains),
   ``random`` breaks ties at random, ``abstain`` abstains.
   **stochastic** (``beta`` set): sample a strict ranking from Plackett-Luce with scores
   ``beta * progress`` (Gumbel-max trick); ``beta = 0`` is uniformly random.
4. **mistake** (``mistake_prob`` = epsilon): with probability epsilon corrupt the ranking
   by swapping one uniformly chosen pair of neighbouring tiers in it (``corruption="swap"``;
   in a strict ranking every frame is its own tier), or by reversing it
   (``corruption="reverse"``).  Both are B-Pref's label flip when K = 2; the swap is the
   smallest change that makes the answer wrong, so the mistake rate is exactly the rate
   of answers that differ from the noiseless one.  Pair ties are not corrupted.

Randomness comes from a generator seeded by ``(seed, query_id)``: the same query gets the
same answer in any order, batch or resumed run.  ``requests`` counts the calls a VLM would
have needed (2 for RL-VLM-F), so a request cap behaves as with a VLM; tokens and cost stay 0.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path
from typing import Any, Optional

import numpy as np

from rankrl.config import TeacherConfig
from rankrl.errors import ConfigError
from rankrl.teachers.audit import PROGRESS_TOL
from rankrl.teachers.base import Query, Teacher, TeacherResult

CORRUPTIONS = ("swap", "reverse")


def query_rng(seed: int, query_id: str) -> np.random.Generator:
    """A generator that depends only on the teacher seed and the query id."""
    digest = int.from_bytes(hashlib.sha256(query_id.encode()).digest()[:8], "little")
    return np.random.default_rng([int(seed), digest])


def rational_order(
    progress: np.ndarray, rng: np.random.Generator, cue: Optional[np.ndarray] = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(ranking, tiers)``: best-first positions by progress, then by ``cue`` (higher first).

    Values equal up to ``PROGRESS_TOL`` count as equal; frames equal on both keys
    share a tier and are listed in random order.  ``tiers`` is ``0..K-1`` when
    nothing ties.

    Args:
        progress: [K] the frames' progress.
        rng: breaks ties in the listed order.
        cue: [K] the prompt's tie-break cue, or None.
    """
    keys = [-np.round(np.asarray(progress, np.float64) / PROGRESS_TOL)]
    if cue is not None:
        keys.insert(0, -np.round(np.asarray(cue, np.float64) / PROGRESS_TOL))
    ranking = np.lexsort((rng.random(len(progress)), *keys))
    sorted_keys = np.stack([key[ranking] for key in keys])
    new_tier = np.concatenate([[False], (np.diff(sorted_keys, axis=1) != 0).any(axis=0)])
    return ranking, np.cumsum(new_tier)


def plackett_luce_sample(progress: np.ndarray, beta: float, rng: np.random.Generator) -> np.ndarray:
    """A ranking drawn from Plackett-Luce with scores ``beta * progress`` (Gumbel-max).

    Args:
        progress: [K] the frames' progress.
        beta: the inverse temperature.
        rng: the draw's generator.
    """
    return np.argsort(-(beta * progress + rng.gumbel(size=progress.shape[0])), kind="stable")


def corrupt(
    ranking: np.ndarray, corruption: str, rng: np.random.Generator, tiers: Optional[np.ndarray] = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(ranking, tiers)`` of an answer that differs from the given one (see the module docstring).

    ``tiers`` None is a strict ranking; it needs at least two tiers.

    Args:
        ranking: the true ranking, best first.
        corruption: ``swap`` (two neighbouring tiers trade places) or ``reverse``.
        rng: picks the swapped tiers.
        tiers: the ranking's tiers, or None for a strict ranking.
    """
    tiers = np.arange(len(ranking)) if tiers is None else np.asarray(tiers)
    groups = [ranking[tiers == t] for t in range(int(tiers[-1]) + 1)]
    if corruption == "reverse":
        groups = groups[::-1]
    else:
        i = int(rng.integers(0, len(groups) - 1))
        groups[i], groups[i + 1] = groups[i + 1], groups[i]
    new_tiers = np.concatenate([np.full(len(g), t) for t, g in enumerate(groups)])
    return np.concatenate(groups), new_tiers


class SimulatedTeacher(Teacher):
    """Ground-truth progress plus composable noise; deterministic given its seed."""

    name = "sim"

    def __init__(self, config: TeacherConfig, seed: int, corruption: str = "swap"):
        super().__init__()
        if corruption not in CORRUPTIONS:
            raise ConfigError("teacher.corruption", corruption, f"one of {list(CORRUPTIONS)}")
        self.config = config
        self.seed = int(seed)
        self.corruption = corruption
        self._requests_used = 0
        self._exhausted = False

    @classmethod
    def from_config(
        cls, config: TeacherConfig, task: str, seed: int, cache_dir: Optional[Path] = None
    ) -> "SimulatedTeacher":
        """Ranks by the frames' progress: the task and a cache are not needed.

        Args:
            config: the run's ``teacher`` section.
            task: not needed.
            seed: the run's seed.
            cache_dir: not needed.
        """
        return cls(config, seed)

    @property
    def budget_exhausted(self) -> bool:
        return self._exhausted

    def _answer(self, queries: list[Query]) -> list[TeacherResult]:
        if self.config.latency_s > 0 and queries:
            time.sleep(self.config.latency_s)
        return [self._answer_one(q) for q in queries]

    def _answer_one(self, query: Query) -> TeacherResult:
        start = time.perf_counter()
        if query.progress is None:
            raise ValueError(f"query {query.query_id}: the simulated teacher needs ground-truth progress")
        calls = query.spec.calls
        cap = self.config.max_requests
        if self._exhausted or (cap is not None and self._requests_used + calls > cap):
            self._exhausted = True
            return TeacherResult(query.query_id, abstained=True, reason="budget")
        self._requests_used += calls
        result = self._decide(query, query_rng(self.seed, query.query_id))
        result.requests = calls
        result.latency_s = time.perf_counter() - start
        return result

    def _decide(self, query: Query, rng: np.random.Generator) -> TeacherResult:
        cfg = self.config
        p = np.asarray(query.progress, dtype=np.float64)
        if cfg.skip_threshold is not None and not np.any(p > cfg.skip_threshold):
            return TeacherResult(query.query_id, abstained=True, reason="skip")
        if cfg.equal_threshold is not None and np.min(np.diff(np.sort(p))) < cfg.equal_threshold:
            if query.spec.tie_label:
                return TeacherResult(query.query_id, ranking=[0, 1], tie=True, reason="equal")
            return TeacherResult(query.query_id, abstained=True, reason="equal")
        tiers: Optional[np.ndarray] = None
        if cfg.beta is None:
            cue = np.asarray(query.cue, np.float64) if cfg.prompt_cues and query.cue is not None else None
            ranking, tiers = rational_order(p, rng, cue)
            n_tiers = int(tiers[-1]) + 1
            if n_tiers == len(p) or cfg.ties == "random":
                tiers = None
            elif cfg.ties == "abstain":
                return TeacherResult(query.query_id, abstained=True, reason="tie")
            elif n_tiers == 1:  # nothing to tell apart
                if query.spec.tie_label:
                    return TeacherResult(query.query_id, ranking=[0, 1], tie=True, reason="equal")
                return TeacherResult(query.query_id, abstained=True, reason="all-equal")
        else:
            ranking = plackett_luce_sample(p, cfg.beta, rng)
        mistake = cfg.mistake_prob > 0 and rng.random() < cfg.mistake_prob
        if mistake:
            ranking, corrupted_tiers = corrupt(ranking, self.corruption, rng, tiers)
            tiers = None if tiers is None else corrupted_tiers
        return TeacherResult(
            query.query_id,
            ranking=ranking.tolist(),
            tiers=None if tiers is None else tiers.tolist(),
            raw="mistake" if mistake else None,
        )

    def state_dict(self) -> dict[str, Any]:
        d = super().state_dict()
        d.update(requests_used=self._requests_used, exhausted=self._exhausted)
        return d

    def load_state_dict(self, d: dict[str, Any]) -> None:
        super().load_state_dict(d)
        self._requests_used = int(d.get("requests_used", 0))
        self._exhausted = bool(d.get("exhausted", False))
