"""The feedback methods and query kinds: one table, read by every part that needs their facts.

=============  ============  ==================  =============  =========================================
method         query kind    frames per query    teacher calls  stored as
=============  ============  ==================  =============  =========================================
pl             rank          K                   1              full ranking, trained with Plackett-Luce
bt-kwise       rank          K                   1              full ranking, rank-broken into C(K,2) BT pairs
bt-pairwise    pair          2                   1              one pair, trained with Bradley-Terry
rl-vlm-f       rlvlmf        2                   2              one pair, trained with Bradley-Terry
oracle         (none)        --                  0              no labels: SAC on the true reward
=============  ============  ==================  =============  =========================================

RL-VLM-F spends two calls per query: an analysis of the two images, then a
text-only label call.  This module imports nothing from rankrl but the errors.

Ask a method's facts of its row, ``method_spec(method).listwise``, and a query's of its
kind, ``query_kind(query.kind).analysis_first``: never compare names.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from rankrl.errors import lookup


@dataclass(frozen=True)
class QueryKind:
    """What a teacher is asked: how many frames, and whether an analysis call precedes the label."""

    name: str
    listwise: bool
    """True: K frames to rank; False: two frames to compare."""
    analysis_first: bool = False
    """True: the teacher first describes the two images, then labels them in a second call (RL-VLM-F)."""
    tie_label: bool = False
    """True: two frames that look equal are answered as a tie (label 0.5, stored); False: the teacher
    abstains (a ranking of equal frames says nothing; RL-VLM-F stores no "no preference")."""

    @property
    def calls(self) -> int:
        """Teacher calls (VLM requests) per query."""
        return 2 if self.analysis_first else 1

    def frames(self, k: int) -> int:
        """Frames per query when the run's K is ``k``."""
        return k if self.listwise else 2


QUERY_KIND_SPECS: dict[str, QueryKind] = {
    "rank": QueryKind("rank", listwise=True),
    "pair": QueryKind("pair", listwise=False, tie_label=True),
    "rlvlmf": QueryKind("rlvlmf", listwise=False, analysis_first=True),
}
QUERY_KINDS: tuple[str, ...] = tuple(QUERY_KIND_SPECS)


@dataclass(frozen=True)
class MethodSpec:
    """One feedback method: its display name, the query it asks and the loss it trains with."""

    name: str
    title: str
    """Display name in reports (``PL``, ``BT-Kwise``, ...)."""
    query_kind: Optional[str]
    """A key of :data:`QUERY_KIND_SPECS`; None for a method that asks no teacher."""
    train_mode: Optional[str]
    """The reward loss, a key of :data:`rankrl.reward.losses.REWARD_LOSSES` (``"pl"``: Plackett-Luce,
    ``"bt"``: Bradley-Terry); None for a method without a reward model."""

    @property
    def query(self) -> Optional[QueryKind]:
        return None if self.query_kind is None else QUERY_KIND_SPECS[self.query_kind]

    @property
    def uses_teacher(self) -> bool:
        """Whether the method asks a teacher (and so has M, a sampling and a teacher budget)."""
        return self.query_kind is not None

    @property
    def learns_reward(self) -> bool:
        """Whether SAC optimises a learned reward; False: the environment's true reward (the Oracle)."""
        return self.train_mode is not None

    @property
    def listwise(self) -> bool:
        """Whether a query ranks K frames (so the method has a K axis)."""
        return self.query is not None and self.query.listwise

    @property
    def calls_per_label(self) -> int:
        """Teacher calls one query costs (0 without a teacher)."""
        return 0 if self.query is None else self.query.calls

    def frames(self, k: int) -> int:
        """Frames per query when the run's K is ``k`` (0 without a teacher)."""
        return 0 if self.query is None else self.query.frames(k)


METHOD_SPECS: dict[str, MethodSpec] = {
    "pl": MethodSpec("pl", "PL", "rank", "pl"),
    "bt-kwise": MethodSpec("bt-kwise", "BT-Kwise", "rank", "bt"),
    "bt-pairwise": MethodSpec("bt-pairwise", "BT-Pairwise", "pair", "bt"),
    "rl-vlm-f": MethodSpec("rl-vlm-f", "RL-VLM-F", "rlvlmf", "bt"),
    "oracle": MethodSpec("oracle", "Oracle", None, None),
}
METHODS: tuple[str, ...] = tuple(METHOD_SPECS)
"""In the paper's order: PL, BT-Kwise, BT-Pairwise, RL-VLM-F, Oracle."""


def method_spec(method: str) -> MethodSpec:
    """The table row of ``method``; an unknown name raises :class:`ConfigError` on ``loop.method``."""
    return lookup(METHOD_SPECS, method, "loop.method")


def query_kind(kind: str) -> QueryKind:
    """The table row of query kind ``kind``; an unknown kind raises :class:`ConfigError`."""
    return lookup(QUERY_KIND_SPECS, kind, "query kind")
