"""The state between the labelling page and the waiting teacher: one batch of queries at a time.

The teacher posts a batch (one feedback iteration's queries, or a page of ``rankrl
label``'s), then waits.  The page reads :meth:`LabelSession.snapshot`, shows the
open queries one by one and submits an answer (or a skip) per query.  Each answer
is handed to ``on_answer`` as it is given (the teacher saves it at once, so a crash
or a Ctrl-C loses none), and stays *pending* until the person sends the batch, so
the last one can be undone (``on_undo`` then forgets it); sending wakes the teacher.
When the teacher stops waiting (sent, or timed out) it closes the batch: pending
answers count as given, queries still open are returned as unanswered, and every
query id of the batch is closed, so a late or replayed submission is refused (409)
instead of being stored twice.  :meth:`LabelSession.finish` ends the session with a
last message for the page ("done: ...").

Each answer's latency is the time its query was on screen: the ``seconds`` the page
measured, or else the time since the page last changed what it shows (the batch
posted, the previous answer, an undo).

All methods are thread-safe: the HTTP server calls them from its threads.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Callable, Optional

from rankrl.teachers.base import Query
from rankrl.teachers.human.answers import Answer, SubmissionError, parse_answer, seconds_on_screen

HISTORY_SHOWN = 30
"""How many of the earlier batches' labels the page lists."""
PAGE_GONE_S = 2.0
"""A page that has not asked for the state for this long is taken to be closed."""


@dataclass
class AskedQuery:
    """A query as the page shows it.

    Args:
        query: the query.
        shown_order: ``shown_order[j]`` is the query position shown as frame ``j + 1``.
        prompt: the text shown with the frames: the goal prompt (``rank``, ``pair``), or RL-VLM-F's
            analysis prompt as (before frame 1, between the frames, after frame 2).
    """

    query: Query
    shown_order: list[int]
    prompt: list[str]

    @property
    def query_id(self) -> str:
        return self.query.query_id


@dataclass
class _Batch:
    asked: dict[str, AskedQuery]
    changed_at: float  # when the page last got something new to show: posted, answered, undone
    deadline: Optional[float]
    answers: dict[str, Answer] = field(default_factory=dict)
    latency_s: dict[str, float] = field(default_factory=dict)
    given: list[str] = field(default_factory=list)  # answer order, for undo
    sent: bool = False


@dataclass
class ClosedBatch:
    """What a batch produced: the answers given (sent or pending) and their latencies (seconds on screen)."""

    answers: dict[str, Answer]
    latency_s: dict[str, float]


AnswerHook = Callable[[AskedQuery, Answer, float], None]
"""Receives each answer as it is given, with its latency; raising refuses the answer."""
UndoHook = Callable[[AskedQuery], None]
"""Receives the query whose answer was withdrawn."""


class LabelSession:
    """One batch of queries at a time between a waiting teacher and the labelling page.

    Args:
        task: the task's full name (shown on the page).
        description: the task description, the same text a VLM gets.
        clock: monotonic seconds (tests pass a fake one).
    """

    def __init__(
        self,
        task: str,
        description: str,
        clock: Callable[[], float] = time.monotonic,
        *,
        on_answer: Optional[AnswerHook] = None,
        on_undo: Optional[UndoHook] = None,
    ):
        self.task = task
        self.description = description
        self._clock = clock
        self._on_answer = on_answer
        self._on_undo = on_undo
        self._cond = threading.Condition()
        self._batch: Optional[_Batch] = None
        self._batches = 0
        self._version = 0
        self._closed: dict[str, str] = {}  # query id -> why it no longer takes answers
        self._history: list[dict[str, str]] = []
        self._totals: Counter = Counter()
        self._earlier = 0  # answers given in an earlier session, reused instead of asked
        self._timed = [0, 0.0]  # answers given here, and their seconds on screen
        self._done: Optional[str] = None
        self._done_seen = False
        self._polled_at: Optional[float] = None

    # ------------------------------------------------------------------ the teacher's side

    def post(self, asked: list[AskedQuery], deadline: Optional[float]) -> None:
        """Open a batch.

        Args:
            asked: the queries, in the order the page shows them; their ids must be distinct.
            deadline: the ``clock()`` time at which the teacher stops waiting (None: no limit).

        Raises:
            RuntimeError: a batch is still open.
            ValueError: two queries share an id.
        """
        ids = [a.query_id for a in asked]
        if len(set(ids)) != len(ids):
            raise ValueError(f"query ids of a batch must be distinct, got {ids}")
        with self._cond:
            if self._batch is not None:
                raise RuntimeError("a batch is still open: close it before posting the next")
            for query_id in ids:  # an id asked again (same query, no cache) takes answers again
                self._closed.pop(query_id, None)
            self._batch = _Batch({a.query_id: a for a in asked}, self._clock(), deadline)
            self._batches += 1
            self._changed()

    def wait_sent(self, timeout: Optional[float]) -> bool:
        """Block until the person sends the batch, at most ``timeout`` seconds; True when sent."""
        with self._cond:
            return self._cond.wait_for(lambda: self._batch is None or self._batch.sent, timeout)

    def note_earlier(self, n: int) -> None:
        """Count ``n`` more answers reused from an earlier session (the page says how many)."""
        with self._cond:
            self._earlier += n
            if n:
                self._changed()

    def finish(self, message: str) -> None:
        """End the session: the page shows ``message`` (e.g. "done: 8 labels written to ...") from now on."""
        with self._cond:
            self._done = message
            self._done_seen = False
            self._changed()

    def done_message(self) -> Optional[str]:
        """:meth:`finish`'s message, or None before it."""
        with self._cond:
            return self._done

    def wait_finish_seen(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s for a browser's page to fetch the state after :meth:`finish`; at once when
        none asked for it lately (nobody is there to see it).  True when it was seen."""
        with self._cond:
            polled = self._polled_at
            if polled is None or self._clock() - polled > PAGE_GONE_S:
                return self._done_seen
            return self._cond.wait_for(lambda: self._done_seen, timeout)

    def open_count(self) -> int:
        """Queries of the batch that still have no answer (0 without a batch)."""
        with self._cond:
            batch = self._batch
            return 0 if batch is None else len(batch.asked) - len(batch.answers)

    def close_batch(self) -> ClosedBatch:
        """End the batch: its answers (sent or pending) are returned, and its ids take no more answers.

        Raises:
            RuntimeError: no batch is open.
        """
        with self._cond:
            batch = self._batch
            if batch is None:
                raise RuntimeError("no batch is open")
            why = "its labels were sent" if batch.sent else "the wait for it timed out"
            for query_id in batch.asked:
                self._closed[query_id] = why
                answer = batch.answers.get(query_id)
                outcome = answer.outcome if answer is not None else "timed out"
                self._totals[outcome] += 1
                self._history.append(
                    {"query_id": query_id, "entered": answer.entered if answer else "-", "outcome": outcome}
                )
            self._batch = None
            self._changed()
            return ClosedBatch(dict(batch.answers), dict(batch.latency_s))

    # ------------------------------------------------------------------ the page's side

    def submit(self, payload: Any) -> Answer:
        """Record one answer of the open batch (pending until the batch is sent).

        Args:
            payload: the submitted JSON value (see :mod:`rankrl.teachers.human.answers`).

        Returns:
            The answer as recorded.

        Raises:
            SubmissionError: 400 for a malformed answer or an unknown query id, 409 when the
                query is already answered or closed.
        """
        if not isinstance(payload, dict) or not isinstance(payload.get("query_id"), str):
            raise SubmissionError(400, "an answer is a JSON object with a string 'query_id'")
        query_id = payload["query_id"]
        with self._cond:
            batch = self._batch
            asked = batch.asked.get(query_id) if batch is not None else None
            if asked is None:
                if query_id in self._closed:
                    raise SubmissionError(409, f"query {query_id} takes no more answers: {self._closed[query_id]}")
                raise SubmissionError(400, f"unknown query id {query_id!r}: it is not among the open queries")
            assert batch is not None
            if batch.sent:
                raise SubmissionError(409, f"query {query_id} takes no more answers: its labels were sent")
            if query_id in batch.answers:
                raise SubmissionError(
                    409, f"query {query_id} is already answered ({batch.answers[query_id].entered}): undo it to change it"
                )
            answer = parse_answer(payload, asked.query.kind, asked.shown_order)
            seconds = seconds_on_screen(payload)
            now = self._clock()
            latency = seconds if seconds is not None else now - batch.changed_at
            if self._on_answer is not None:
                self._on_answer(asked, answer, latency)  # saved before it counts as given
            batch.answers[query_id] = answer
            batch.latency_s[query_id] = latency
            batch.given.append(query_id)
            batch.changed_at = now
            self._timed[0] += 1
            self._timed[1] += latency
            self._changed()
            return answer

    def undo(self) -> str:
        """Withdraw the last pending answer; returns its query id (the query is open again).

        Raises:
            SubmissionError: (409) no answer is pending.
        """
        with self._cond:
            batch = self._batch
            if batch is None or batch.sent or not batch.given:
                raise SubmissionError(409, "nothing to undo: no answer is waiting to be sent")
            query_id = batch.given[-1]
            if self._on_undo is not None:
                self._on_undo(batch.asked[query_id])
            batch.given.pop()
            del batch.answers[query_id]
            self._timed[0] -= 1
            self._timed[1] -= batch.latency_s.pop(query_id)
            batch.changed_at = self._clock()
            self._changed()
            return query_id

    def send(self) -> int:
        """Hand the batch's answers to the teacher; returns how many were sent.

        Raises:
            SubmissionError: (409) no batch is open, it was sent already, or queries are still open.
        """
        with self._cond:
            batch = self._batch
            if batch is None or batch.sent:
                raise SubmissionError(409, "no labels to send: there is no open batch (it was sent or timed out)")
            left = len(batch.asked) - len(batch.answers)
            if left:
                raise SubmissionError(409, f"{left} of {len(batch.asked)} queries are still open: answer or skip them")
            batch.sent = True
            self._changed()
            return len(batch.answers)

    def image(self, query_id: str, number: int) -> bytes:
        """The JPEG bytes of frame ``number`` (1..K, as numbered on the page) of an open query.

        Raises:
            SubmissionError: (404) no such open query or frame.
        """
        with self._cond:
            asked = self._batch.asked.get(query_id) if self._batch is not None else None
            if asked is None:
                raise SubmissionError(404, f"no open query {query_id!r}")
            if not 1 <= number <= len(asked.shown_order):
                raise SubmissionError(404, f"query {query_id} has frames 1 to {len(asked.shown_order)}, not {number}")
            return asked.query.jpegs[asked.shown_order[number - 1]]

    def snapshot(self, *, by_page: bool = False) -> dict[str, Any]:
        """Everything the page shows, as JSON-ready values (no image bytes, no paths, no token).

        ``by_page``: a browser's page asked (it polls): :meth:`wait_finish_seen` waits for such a one.
        """
        with self._cond:
            if by_page:
                self._polled_at = self._clock()
                if self._done is not None and not self._done_seen:
                    self._done_seen = True
                    self._cond.notify_all()
            batch = self._batch
            count, seconds = self._timed
            out: dict[str, Any] = {
                "version": self._version,
                "task": self.task,
                "description": self.description,
                "batch": self._batches,
                "state": "idle" if batch is None else ("sent" if batch.sent else "open"),
                "seconds_left": None,
                "queries": [],
                "left": 0,
                "pending": [],
                "history": self._history[-HISTORY_SHOWN:][::-1],
                "totals": dict(self._totals),
                "earlier": self._earlier,
                "per_minute": round(60.0 * count / seconds, 2) if count and seconds > 0 else None,
                "done": self._done,
            }
            if batch is None:
                if self._done is not None:
                    out["state"] = "done"
                return out
            if batch.deadline is not None:
                out["seconds_left"] = max(0.0, batch.deadline - self._clock())
            for asked in batch.asked.values():
                answer = batch.answers.get(asked.query_id)
                out["queries"].append(
                    {
                        "query_id": asked.query_id,
                        "kind": asked.query.kind,
                        "listwise": asked.query.spec.listwise,  # the page asks these facts, never the kind's name
                        "analysis_first": asked.query.spec.analysis_first,
                        "k": asked.query.k,
                        "prompt": asked.prompt,
                        "entered": answer.entered if answer is not None else None,
                    }
                )
            out["left"] = len(batch.asked) - len(batch.answers)
            out["pending"] = [{"query_id": q, "entered": batch.answers[q].entered} for q in batch.given]
            return out

    def _changed(self) -> None:
        self._version += 1
        self._cond.notify_all()
