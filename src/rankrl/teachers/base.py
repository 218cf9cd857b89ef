"""What every teacher receives and returns, and the counters they all keep.

A :class:`Query` holds K frames (JPEG bytes at the teacher's resolution) and,
when known, their ground-truth progress.  A teacher answers each query with
one :class:`TeacherResult`: a complete ranking (positions into
``query.jpegs``, best first), a tie (pairs only), an abstention or a discard.
The same result type, counters and label audit serve the simulated teacher,
the VLM teacher and the human teacher, so the training loop never needs to
know which one it talks to.
"""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Optional

from rankrl.errors import RunFault
from rankrl.methods import QUERY_KINDS, QueryKind, query_kind
from rankrl.teachers.audit import audit_ranking

if TYPE_CHECKING:
    from rankrl.config import TeacherConfig


@dataclass
class Query:
    """K frames to be ranked (``rank``), or two to be compared (``pair``, ``rlvlmf``).

    Attributes:
        query_id: a unique id; the teacher's :class:`TeacherResult` carries it back.
        kind: ``rank``, ``pair`` or ``rlvlmf`` (one of ``QUERY_KINDS``).
        jpegs: the frames, JPEG-encoded, in the order they are shown.
        uids: the frames' buffer uids, aligned with ``jpegs``.
        progress: ground-truth task progress per frame (the simulated teacher ranks by it,
            the audit scores answers against it), or None.
        task: the task name (selects the prompt).

    Raises:
        ValueError: an unknown ``kind``; fewer than 2 frames (exactly 2 for a pair);
            ``uids`` or ``progress`` not aligned with ``jpegs``.
    """

    query_id: str
    kind: str
    jpegs: list[bytes]
    uids: list[int]
    progress: Optional[list[float]]
    task: str
    cue: Optional[list[float]] = None
    """Ground truth of the task prompt's tie-break rule per frame, higher is better (Button Press:
    minus the fingertips' distance to the button); None where the prompt names no such rule."""

    def __post_init__(self) -> None:
        if self.kind not in QUERY_KINDS:
            raise ValueError(f"invalid Query.kind {self.kind!r} (expected one of {list(QUERY_KINDS)})")
        if len(self.jpegs) != len(self.uids):
            raise ValueError(f"query {self.query_id}: {len(self.jpegs)} images but {len(self.uids)} uids")
        if len(self.jpegs) < 2:
            raise ValueError(f"query {self.query_id}: needs at least 2 frames, got {len(self.jpegs)}")
        if not self.spec.listwise and len(self.jpegs) != 2:
            raise ValueError(f"query {self.query_id}: kind {self.kind!r} needs exactly 2 frames, got {len(self.jpegs)}")
        if self.progress is not None and len(self.progress) != len(self.jpegs):
            raise ValueError(
                f"query {self.query_id}: {len(self.progress)} progress values for {len(self.jpegs)} frames"
            )

    @property
    def spec(self) -> QueryKind:
        """The query kind's row of the table (:data:`rankrl.methods.QUERY_KIND_SPECS`)."""
        return query_kind(self.kind)

    @property
    def k(self) -> int:
        return len(self.jpegs)


@dataclass
class TeacherResult:
    """A teacher's answer to one query.

    ``ranking`` holds positions into ``query.jpegs`` from best to worst; for a
    pair ``[0, 1]`` means item 0 is preferred.  A tie (pairs only) has
    ``tie=True`` and ``ranking=[0, 1]``.  A weak order (a ranking with tied
    groups) sets ``tiers``: the tier of each rank position, as in
    :meth:`rankrl.reward.PreferenceDataset.add_ranking`.  ``shown_order[j]`` is
    the query position that was shown to the VLM as image ``j + 1``.

    Attributes:
        query_id: the :class:`Query` answered.
        ranking: positions into the query's frames, best first; None when not answered.
        tie: a pair judged equal.
        abstained: the teacher gave no answer (``reason``: e.g. "budget", "skip", "equal").
        discarded: the answer could not be used (unparseable, invalid); ``reason`` says why.
        reason: why an answer is missing or discarded.
        requests, input_tokens, output_tokens, retries, latency_s, cost: what the answer took.
        cached: served from the run's response cache (no new request).
        shown_order: the order the frames were shown in (VLM teachers shuffle them).
        tiers: the tier of each rank position for a weak order, else None.
        raw: the teacher's raw reply text.
        audit: agreement with the ground-truth order, added by :func:`attach_audit`.
    """

    query_id: str
    ranking: Optional[list[int]] = None
    tie: bool = False
    abstained: bool = False
    discarded: bool = False
    reason: Optional[str] = None
    requests: int = 0
    input_tokens: int = 0
    output_tokens: int = 0
    retries: int = 0
    latency_s: float = 0.0
    cost: float = 0.0
    cached: bool = False
    shown_order: Optional[list[int]] = None
    tiers: Optional[list[int]] = None
    raw: Optional[str] = None
    audit: Optional[dict[str, Any]] = None

    @property
    def answered(self) -> bool:
        return self.ranking is not None and not (self.abstained or self.discarded)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def attach_audit(query: Query, result: TeacherResult) -> TeacherResult:
    """Score an answered result against the ground-truth order (when the query has progress)."""
    if query.progress is not None and result.answered and not result.tie:
        result.audit = audit_ranking(result.ranking, query.progress)
    return result


@dataclass
class _Tally:
    queries: int = 0
    answered: int = 0
    ties: int = 0
    requests: int = 0
    cached: int = 0
    input_tokens: int = 0
    output_tokens: int = 0
    retries: int = 0
    cost: float = 0.0
    discarded: int = 0
    abstained: int = 0
    latency_s: float = 0.0
    audited: int = 0
    tau_sum: float = 0.0
    pairwise_sum: float = 0.0
    top1_sum: float = 0.0
    reasons: Counter = field(default_factory=Counter)


class ResultTally:
    """Thread-safe running totals over teacher results; ``as_dict`` gives the counters."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._t = _Tally()

    def add(self, results: Iterable[TeacherResult]) -> None:
        with self._lock:
            for r in results:
                t = self._t
                t.queries += 1
                t.answered += int(r.answered)
                t.ties += int(r.tie and r.answered)
                t.requests += r.requests
                t.cached += int(r.cached)
                t.input_tokens += r.input_tokens
                t.output_tokens += r.output_tokens
                t.retries += r.retries
                t.cost += r.cost
                t.discarded += int(r.discarded)
                t.abstained += int(r.abstained)
                t.latency_s += r.latency_s
                if r.reason is not None:
                    t.reasons[r.reason] += 1
                if r.audit is not None and r.audit.get("pairs", 0) > 0:
                    t.audited += 1
                    t.tau_sum += r.audit["kendall_tau"]
                    t.pairwise_sum += r.audit["pairwise_accuracy"]
                    t.top1_sum += r.audit["top1_accuracy"]

    def as_dict(self) -> dict[str, Any]:
        """Counters named as in the run's ``summary.json`` (plus a few more)."""
        with self._lock:
            t = self._t
            n = t.audited
            return {
                "queries": t.queries,
                "answered_queries": t.answered,
                "tie_queries": t.ties,
                "teacher_requests": t.requests,
                "cached_queries": t.cached,
                "input_tokens": t.input_tokens,
                "output_tokens": t.output_tokens,
                "retries": t.retries,
                "estimated_cost": t.cost,
                "discarded_queries": t.discarded,
                "abstained_queries": t.abstained,
                "mean_latency_s": t.latency_s / t.queries if t.queries else None,
                "label_audited": n,
                "label_kendall_tau": t.tau_sum / n if n else None,
                "label_pairwise_accuracy": t.pairwise_sum / n if n else None,
                "label_top1_accuracy": t.top1_sum / n if n else None,
                "reasons": dict(sorted(t.reasons.items())),
                # short aliases (the training loop's progress line reads these)
                "requests": t.requests,
                "cost": t.cost,
            }

    def state_dict(self) -> dict[str, Any]:
        with self._lock:
            d = asdict(self._t)
            d["reasons"] = dict(self._t.reasons)
            return d

    def load_state_dict(self, d: dict[str, Any]) -> None:
        with self._lock:
            values = dict(d)
            values["reasons"] = Counter(values.get("reasons", {}))
            self._t = _Tally(**values)


def summarize(results: Iterable[TeacherResult]) -> dict[str, Any]:
    """The counters of one batch of results (e.g. one feedback iteration's)."""
    tally = ResultTally()
    tally.add(results)
    return tally.as_dict()


def got_no_answer(results: list[TeacherResult]) -> bool:
    """Whether the teacher answered none of a batch's queries: every one discarded (failed, unusable)
    or timed out.  A deliberate abstention (a skip, no preference, the spend cap) is an answer."""
    return bool(results) and all(r.discarded or r.reason == "timeout" for r in results)


class TeacherUnreachable(RunFault):
    """The teacher's server cannot be connected to at all (nothing listens there, or no such host)."""


class TeacherSilent(RunFault):
    """The teacher answered no query for ``teacher.max_unanswered_iterations`` feedback iterations in a row."""


def teacher_stalled(unanswered: list[list[TeacherResult]], limit: int, iteration: int) -> Optional[TeacherSilent]:
    """The error that stops a run whose teacher answered nothing for ``limit`` feedback iterations in a row.

    Args:
        unanswered: the results of each of the latest feedback iterations in a row that got no answer.
        limit: ``teacher.max_unanswered_iterations`` (0: never).
        iteration: the iterations done so far (the run stops after this many).

    Returns:
        None while fewer than ``limit`` iterations in a row got no answer.
    """
    if limit <= 0 or len(unanswered) < limit:
        return None
    reasons = Counter(r.reason or "unknown" for results in unanswered[-limit:] for r in results)
    counted = ", ".join(f"{reason} {n}" for reason, n in reasons.most_common())
    return TeacherSilent(
        f"the teacher answered none of the queries of the last {limit} feedback iterations ({counted}): "
        f"training stopped after iteration {iteration}, with a checkpoint (teacher.max_unanswered_iterations = {limit})"
    )


StatusCallback = Callable[[Optional[str]], None]
"""Receives a teacher's one-line status (``None``: nothing to report any more)."""


class Teacher(ABC):
    """Ranks the frames of queries.  Subclasses implement :meth:`_answer`."""

    name: str = "teacher"

    def __init__(self) -> None:
        self._tally = ResultTally()
        self._status_callback: Optional[StatusCallback] = None

    @classmethod
    def from_config(
        cls, config: TeacherConfig, task: str, seed: int, cache_dir: Optional[Path] = None
    ) -> "Teacher":
        """The teacher a run asks for (:func:`rankrl.teachers.make_teacher` calls this).

        The default passes all four on; a teacher whose constructor takes other
        arguments overrides it.

        Args:
            config: the run's ``teacher`` section.
            task: the run's task (full name).
            seed: the run's seed.
            cache_dir: where a response cache may live (None: no cache).
        """
        return cls(config, task, seed, cache_dir=cache_dir)

    def on_status(self, callback: Optional[StatusCallback]) -> None:
        """Send the teacher's status lines to ``callback`` (the progress bar); None stops sending.

        Teachers that keep the loop waiting (the human teacher: "waiting for labels at URL")
        report through it; the others never call it.

        Args:
            callback: called with a one-line message, or None when there is nothing to report.
        """
        self._status_callback = callback

    def _report_status(self, message: Optional[str]) -> None:
        callback = self._status_callback
        if callback is not None:
            callback(message)

    def check_reachable(self) -> None:
        """Raise :class:`TeacherUnreachable` when the teacher cannot be reached at all (no-op by default).

        Called before work that needs the teacher starts (training, ``rankrl label``), so that a
        wrong address fails at once rather than after the warm-up.
        """

    def answer(self, queries: list[Query]) -> list[TeacherResult]:
        """One result per query, in the order of ``queries``; audited where progress is known."""
        results = self._answer(list(queries))
        results = [attach_audit(q, r) for q, r in zip(queries, results, strict=True)]
        self._tally.add(results)
        return results

    @abstractmethod
    def _answer(self, queries: list[Query]) -> list[TeacherResult]:
        """Answer the queries (without audit or tally)."""

    def counters(self) -> dict[str, Any]:
        """Cumulative counters since the start of the run (restored on resume)."""
        out = self._tally.as_dict()
        out["budget_exhausted"] = self.budget_exhausted
        return out

    @property
    def budget_exhausted(self) -> bool:
        return False

    def state_dict(self) -> dict[str, Any]:
        return {"tally": self._tally.state_dict()}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        self._tally.load_state_dict(d["tally"])

    def finish(self, message: str) -> None:
        """Tell whoever answers that the work is done (the human teacher's page shows ``message``; no-op by default)."""

    def close(self) -> None:
        """Release connections and threads (no-op by default)."""

    def __enter__(self) -> "Teacher":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
