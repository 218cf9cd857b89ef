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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from rankrl.errors import ConfigError


@dataclass(frozen=True)
class QueryKind:
    """What a teacher is asked: how many frames, and how many calls an answer costs."""

    name: str
    listwise: bool
    """True: K frames to rank; False: two frames to compare."""
    calls: int
    """Teacher calls (VLM requests) per query."""

    def frames(self, k: int) -> int:
        """Frames per query when the run's K is ``k``."""
        return k if self.listwise else 2


QUERY_KIND_SPECS: dict[str, QueryKind] = {
    "rank": QueryKind("rank", listwise=True, calls=1),
    "pair": QueryKind("pair", listwise=False, calls=1),
    "rlvlmf": QueryKind("rlvlmf", listwise=False, calls=2),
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
    """``"pl"`` (Plackett-Luce) or ``"bt"`` (Bradley-Terry); None for a method without a reward model."""

    @property
    def query(self) -> Optional[QueryKind]:
        return None if self.query_kind is None else QUERY_KIND_SPECS[self.query_kind]

    @property
    def uses_teacher(self) -> bool:
        return self.query_kind is not None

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
LISTWISE: tuple[str, ...] = tuple(m for m, spec in METHOD_SPECS.items() if spec.listwise)
"""Methods that rank K frames per query (and so have a K axis)."""
QUERYLESS: tuple[str, ...] = tuple(m for m, spec in METHOD_SPECS.items() if not spec.uses_teacher)
"""Methods that ask no teacher (no K, M or sampling)."""


def method_spec(method: str) -> MethodSpec:
    """The table row of ``method``; an unknown name raises :class:`ConfigError` on ``loop.method``."""
    if method not in METHOD_SPECS:
        raise ConfigError("loop.method", method, f"one of {list(METHODS)}")
    return METHOD_SPECS[method]


def query_kind(kind: str) -> QueryKind:
    """The table row of query kind ``kind``; an unknown kind raises :class:`ConfigError`."""
    if kind not in QUERY_KIND_SPECS:
        raise ConfigError("query kind", kind, f"one of {list(QUERY_KINDS)}")
    return QUERY_KIND_SPECS[kind]
