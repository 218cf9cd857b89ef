"""What a person may submit for one query, and how a submission is checked and read.

The page numbers a query's frames 1..K in the order it shows them (the teacher's
``shown_order``, as a VLM sees "Image 1".."Image K").  A submission is a JSON object:

* ``{"query_id": "...", "ranking": [3, 1, 4, 2]}``: a ``rank`` query, every frame
  number exactly once, best first;
* ``{"query_id": "...", "choice": "left" | "right" | "equal"}``: a ``pair`` or
  ``rlvlmf`` query (left is frame 1);
* ``{"query_id": "...", "skip": true}``: any query; an abstention (reason ``skip``): not
  now, ask later (a resume with ``teacher.reask_skipped`` asks it again);
* ``{"query_id": "...", "cant_tell": true}``: any query; an abstention (reason
  ``cant_tell``): the person looked and cannot order the frames, a judgement that stays.

Each may add ``"seconds"``: how long the query was on screen (the page measures it).
Anything else is refused with a :class:`SubmissionError` whose message names what
is wrong and what is expected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence

from rankrl.methods import query_kind

CHOICES = ("left", "right", "equal")
ABSTENTIONS = {"skip": ("skip", "skip"), "cant_tell": ("can't tell", "cant_tell")}
"""Submission field -> (what the page shows as entered, the abstention's reason)."""


class SubmissionError(Exception):
    """A request the labelling session refuses.

    Args:
        status: the HTTP status to answer with (400 malformed, 404 not found, 409 conflict).
        message: one line naming what is wrong and what is expected.
    """

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status
        self.message = message


@dataclass(frozen=True)
class Answer:
    """A person's answer to one query, mapped back to query positions.

    ``ranking`` holds positions into ``query.jpegs``, best first (``None`` when the
    person abstained); a tie (pairs only) is ``ranking=[0, 1]`` with ``tie=True``.
    ``entered`` is what the person entered, in the page's numbering ("3 > 1 > 4 > 2",
    "left", "equal", "skip").
    """

    query_id: str
    ranking: Optional[list[int]]
    entered: str
    tie: bool = False
    abstained: bool = False
    reason: Optional[str] = None

    @property
    def outcome(self) -> str:
        """One word for the page's list of labels: label, tie, no preference, skipped or can't tell."""
        if self.reason == "skip":
            return "skipped"
        if self.reason == "cant_tell":
            return "can't tell"
        if self.abstained:
            return "no preference"
        return "tie" if self.tie else "label"


def _ranking(query_id: str, value: Any, shown_order: Sequence[int]) -> Answer:
    k = len(shown_order)
    if not isinstance(value, list) or not all(isinstance(n, int) and not isinstance(n, bool) for n in value):
        raise SubmissionError(400, f"query {query_id}: ranking must be a list of frame numbers (1 to {k}), got {value!r}")
    if len(value) != k:
        raise SubmissionError(
            400, f"query {query_id}: ranking has {len(value)} entries but the query has {k} frames (rank all {k})"
        )
    outside = [n for n in value if not 1 <= n <= k]
    if outside:
        raise SubmissionError(400, f"query {query_id}: ranking holds {outside[0]}, but the frames are numbered 1 to {k}")
    seen: set[int] = set()
    for n in value:
        if n in seen:
            raise SubmissionError(400, f"query {query_id}: ranking repeats frame {n} (each of 1 to {k} exactly once)")
        seen.add(n)
    return Answer(query_id, [shown_order[n - 1] for n in value], " > ".join(str(n) for n in value))


def _choice(query_id: str, kind: str, value: Any, shown_order: Sequence[int]) -> Answer:
    if value not in CHOICES:
        raise SubmissionError(400, f"query {query_id}: choice must be one of {list(CHOICES)}, got {value!r}")
    left, right = shown_order
    if value == "left":
        return Answer(query_id, [left, right], value)
    if value == "right":
        return Answer(query_id, [right, left], value)
    if query_kind(kind).tie_label:
        return Answer(query_id, [0, 1], value, tie=True, reason="equal")
    # RL-VLM-F's "-1": no preference, which the method does not store.
    return Answer(query_id, None, value, abstained=True, reason="no_preference")


def parse_answer(payload: Mapping[str, Any], kind: str, shown_order: Sequence[int]) -> Answer:
    """Check one submission for a query of ``kind`` and map it to query positions.

    Args:
        payload: the submitted JSON object (its ``query_id`` is taken as it is).
        kind: the query's kind: ``rank``, ``pair`` or ``rlvlmf``.
        shown_order: ``shown_order[j]`` is the query position shown as frame ``j + 1``.

    Returns:
        The answer, in query positions.

    Raises:
        SubmissionError: (400) the payload is not a valid answer for this query.
    """
    query_id = str(payload.get("query_id"))
    fields = [name for name in ("ranking", "choice", *ABSTENTIONS) if name in payload]
    listwise = query_kind(kind).listwise
    expected = "ranking" if listwise else "choice"
    if len(fields) != 1:
        raise SubmissionError(
            400, f"query {query_id}: send exactly one of {expected!r}, 'skip' or 'cant_tell', got {fields or 'none'}"
        )
    field = fields[0]
    if field in ABSTENTIONS:
        if payload[field] is not True:
            raise SubmissionError(400, f"query {query_id}: {field} must be true, got {payload[field]!r}")
        entered, reason = ABSTENTIONS[field]
        return Answer(query_id, None, entered, abstained=True, reason=reason)
    if field != expected:
        raise SubmissionError(400, f"query {query_id} is a {kind} query: send {expected!r} (or 'skip'), not {field!r}")
    if listwise:
        return _ranking(query_id, payload["ranking"], shown_order)
    return _choice(query_id, kind, payload["choice"], shown_order)


def seconds_on_screen(payload: Mapping[str, Any]) -> Optional[float]:
    """The submission's ``seconds`` (how long the query was on screen), or None when it has none.

    Raises:
        SubmissionError: (400) ``seconds`` is not a finite number >= 0.
    """
    value = payload.get("seconds")
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise SubmissionError(400, f"seconds must be a number >= 0 (the time on screen), got {value!r}")
    return float(value)
