"""Human teacher: a person ranks the frames at a local web page, behind the common Teacher interface.

``answer(queries)`` posts the queries to the page and waits, up to
``label_timeout_s`` per call (one feedback iteration), for the person to answer
them and send the batch.  Queries still open then abstain with reason
``timeout`` and the run goes on.  Frames are shown in the seeded ``shown_order``
the VLM teacher uses, with the same task text a VLM gets.

Every answer (a skip too) goes into the same response cache as a VLM's replies,
keyed on the text and the images as shown, the moment it is given (an undo takes
it out again), so a crash or a Ctrl-C loses no answer, and a resumed or repeated
run never asks the person the same query twice; the page says how many answers
came from earlier.  With ``reask_skipped`` the skipped ones are asked again (a
"can't tell" is an answer and stays).  Timed-out queries are not cached.
``requests`` counts the person's judgements (1 per answer or skip, replayed from
the cache like a VLM's usage); tokens and cost stay 0.  ``max_requests`` caps the
judgements, as it caps a VLM's requests.  ``latency_s`` is the time the query was
on screen.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Optional, TextIO

from rankrl.config import TeacherConfig
from rankrl.errors import ConfigError
from rankrl.teachers.base import Query, Teacher, TeacherResult
from rankrl.teachers.cache import ResponseCache, request_key
from rankrl.teachers.human.answers import Answer, SubmissionError
from rankrl.teachers.human.server import LabelServer
from rankrl.teachers.human.session import AskedQuery, LabelSession
from rankrl.teachers.prompts import PromptSet, load_prompts
from rankrl.teachers.vlm import data_url, shown_order

log = logging.getLogger(__name__)

STATUS_EVERY_S = 1.0
"""How often the waiting teacher refreshes its status line (the countdown)."""
LAST_WORD_S = 1.5
"""At the end, how long the server waits for an open page to fetch the last message ("done: ...")."""
ENDED = "The labelling session has ended."
"""The page's last message when nobody said more (:meth:`HumanTeacher.finish`)."""


def _clock_text(seconds: float) -> str:
    minutes, secs = divmod(int(round(seconds)), 60)
    return f"{minutes}:{secs:02d}"


class HumanTeacher(Teacher):
    """A person at the labelling page ranks the frames.

    The page's server starts here and prints its URL (with the token) to ``stream``.

    Args:
        config: the teacher configuration (``host``, ``port``, ``label_timeout_s``, ``cache``,
            ``max_requests``, ``prompts_file``, ``task_description``).
        task: the run's task (its description is shown on the page).
        seed: seeds the order the frames are shown in.
        cache_dir: the response cache (None: no cache).
        stream: where the URL is printed (default: stderr).
        clock: monotonic seconds (tests pass a fake one).

    Raises:
        ConfigError: the host and port cannot be bound.
    """

    name = "human"

    def __init__(
        self,
        config: TeacherConfig,
        task: str,
        seed: int,
        cache_dir: Optional[str | Path] = None,
        *,
        stream: Optional[TextIO] = None,
        clock: Callable[[], float] = time.monotonic,
    ):
        super().__init__()
        self.config = config
        self.task = task
        self.seed = int(seed)
        self.prompts: PromptSet = load_prompts(config.prompts_file, task, config.task_description)
        self.cache = ResponseCache(cache_dir if config.cache else None)
        self._clock = clock
        self._lock = threading.Lock()
        self._judgements = 0
        self._refused_for_budget = False
        self._keys: dict[str, str] = {}  # cache key of each query of the open batch
        self.session = LabelSession(
            task, self.prompts.description(task), clock=clock, on_answer=self._save, on_undo=self._forget
        )
        try:
            self.server = LabelServer(self.session, config.host, config.port).start()
        except OSError as err:
            raise ConfigError(
                "teacher.port" if config.port else "teacher.host",
                config.port if config.port else config.host,
                f"a free port on an address of this machine ({err.strerror or err})",
            ) from None
        print(f"rankrl: label the frames at {self.url}", file=stream or sys.stderr, flush=True)

    @property
    def url(self) -> str:
        """The labelling page, with its token."""
        return self.server.url

    # ------------------------------------------------------------------ Teacher API

    @property
    def budget_exhausted(self) -> bool:
        cap = self.config.max_requests
        with self._lock:
            return self._refused_for_budget or (cap is not None and self._judgements >= cap)

    def counters(self) -> dict[str, Any]:
        out = super().counters()
        out["cache_hits"] = self.cache.hits
        return out

    def state_dict(self) -> dict[str, Any]:
        d = super().state_dict()
        with self._lock:
            d.update(judgements=self._judgements, refused_for_budget=self._refused_for_budget)
        return d

    def load_state_dict(self, d: dict[str, Any]) -> None:
        super().load_state_dict(d)
        with self._lock:
            self._judgements = int(d.get("judgements", 0))
            self._refused_for_budget = bool(d.get("refused_for_budget", False))

    def finish(self, message: str) -> None:
        """Show ``message`` on the page as the session's last word (e.g. "done: 8 labels written to ...")."""
        self.session.finish(message)

    def close(self) -> None:
        """End the session (the page shows :meth:`finish`'s message, or that it ended), then stop serving."""
        if self.session.done_message() is None:
            self.session.finish(ENDED + (" Every answer given was saved." if self.cache.enabled else ""))
        self.session.wait_finish_seen(LAST_WORD_S)
        self.server.close()

    def _answer(self, queries: list[Query]) -> list[TeacherResult]:
        results: dict[str, TeacherResult] = {}
        to_ask: list[tuple[AskedQuery, str]] = []
        with self._lock:
            cap = self.config.max_requests
            allowed = None if cap is None else max(0, cap - self._judgements)
        for query in queries:
            asked = self._asked(query)
            key = self._cache_key(asked) if self.cache.enabled else ""
            hit = self.cache.get(key) if key else None
            if hit is not None and isinstance(hit.get("answer"), dict) and not self._ask_again(hit["answer"]):
                results[query.query_id] = self._from_cache(asked, hit)
            elif allowed is not None and len(to_ask) >= allowed:
                results[query.query_id] = TeacherResult(query.query_id, abstained=True, reason="budget")
                with self._lock:
                    if not self._refused_for_budget:
                        log.warning("teacher request cap reached: the person is asked no more queries")
                    self._refused_for_budget = True
            else:
                to_ask.append((asked, key))
        self.session.note_earlier(sum(r.cached for r in results.values()))
        if to_ask:
            results.update(self._ask(to_ask))
        return [results[q.query_id] for q in queries]

    def _ask_again(self, stored: dict[str, Any]) -> bool:
        return self.config.reask_skipped and stored.get("reason") == "skip"

    # ------------------------------------------------------------------ asking the person

    def _asked(self, query: Query) -> AskedQuery:
        task = query.task or self.task
        if query.spec.analysis_first:
            prompt = list(self.prompts.analysis_parts(task))
        else:
            prompt = [self.prompts.rank_prompt(task)]
        return AskedQuery(query, shown_order(query.jpegs, self.seed), prompt)

    def _ask(self, to_ask: list[tuple[AskedQuery, str]]) -> dict[str, TeacherResult]:
        timeout = self.config.label_timeout_s
        deadline = None if timeout is None else self._clock() + timeout
        self._keys = {asked.query_id: key for asked, key in to_ask if key}
        self.session.post([asked for asked, _ in to_ask], deadline)
        log.info("waiting for the person's labels of %d queries on the labelling page", len(to_ask))
        try:
            self._report_waiting(deadline)
            while not self.session.wait_sent(STATUS_EVERY_S if deadline is None else self._wait_step(deadline)):
                if deadline is not None and self._clock() >= deadline:
                    break
                self._report_waiting(deadline)
        finally:
            closed = self.session.close_batch()
            self._keys = {}
            self._report_status(None)
        results: dict[str, TeacherResult] = {}
        for asked, _ in to_ask:
            answer = closed.answers.get(asked.query_id)
            if answer is None:
                results[asked.query_id] = TeacherResult(asked.query_id, abstained=True, reason="timeout")
                continue
            with self._lock:
                self._judgements += 1
            results[asked.query_id] = self._result(asked, answer, closed.latency_s[asked.query_id])
        timed_out = sum(r.reason == "timeout" for r in results.values())
        if timed_out:
            log.warning("%d of %d queries got no label in time: they abstain (timeout)", timed_out, len(to_ask))
        return results

    def _wait_step(self, deadline: float) -> float:
        return max(0.0, min(STATUS_EVERY_S, deadline - self._clock()))

    def _report_waiting(self, deadline: Optional[float]) -> None:
        left = self.session.open_count()
        text = f"waiting for labels at {self.url}: {left} {'query' if left == 1 else 'queries'} open"
        if left == 0:
            text = f"waiting for labels at {self.url}: all answered, press Send"
        if deadline is not None:
            text += f", timeout in {_clock_text(max(0.0, deadline - self._clock()))}"
        self._report_status(text)

    @staticmethod
    def _result(asked: AskedQuery, answer: Answer, latency_s: float, cached: bool = False) -> TeacherResult:
        return TeacherResult(
            asked.query_id,
            ranking=answer.ranking,
            tie=answer.tie,
            abstained=answer.abstained,
            reason=answer.reason,
            requests=1,
            latency_s=latency_s,
            cached=cached,
            shown_order=list(asked.shown_order),
            raw=answer.entered,
        )

    # ------------------------------------------------------------------ cache

    def _save(self, asked: AskedQuery, answer: Answer, latency_s: float) -> None:
        """Cache an answer the moment it is given (the session calls this before it counts it)."""
        key = self._keys.get(asked.query_id)
        if not key:
            return
        try:
            self.cache.put(key, self._cache_value(asked, answer, latency_s))
        except OSError as err:
            raise SubmissionError(500, f"the answer could not be saved ({err.strerror or err}): it was not taken") from None

    def _forget(self, asked: AskedQuery) -> None:
        key = self._keys.get(asked.query_id)
        if key:
            self.cache.delete(key)

    def _cache_key(self, asked: AskedQuery) -> str:
        # What the person was shown, in the order shown: the same query shown the same way hits.
        body = {
            "teacher": "human",
            "kind": asked.query.kind,
            "prompt": asked.prompt,
            "images": [data_url(asked.query.jpegs[p]) for p in asked.shown_order],
        }
        return request_key(body)

    @staticmethod
    def _cache_value(asked: AskedQuery, answer: Answer, latency_s: float) -> dict[str, Any]:
        # The ranking is stored as shown (page numbering), as a VLM's reply is: the key names
        # the images in that order, so it maps back to query positions whatever their order.
        shown_ranking = None
        if answer.ranking is not None and not answer.tie:
            shown_ranking = [asked.shown_order.index(pos) for pos in answer.ranking]
        return {
            "answer": {
                "shown_ranking": shown_ranking,
                "entered": answer.entered,
                "tie": answer.tie,
                "abstained": answer.abstained,
                "reason": answer.reason,
            },
            "latency_s": latency_s,
            "usage": {"requests": 1},
        }

    def _from_cache(self, asked: AskedQuery, hit: dict[str, Any]) -> TeacherResult:
        stored = hit["answer"]
        tie = bool(stored["tie"])
        shown_ranking = stored["shown_ranking"]
        ranking = [0, 1] if tie else None if shown_ranking is None else [asked.shown_order[j] for j in shown_ranking]
        answer = Answer(
            asked.query_id,
            ranking,
            stored["entered"],
            tie=tie,
            abstained=bool(stored["abstained"]),
            reason=stored["reason"],
        )
        result = self._result(asked, answer, float(hit.get("latency_s", 0.0)), cached=True)
        result.requests = int((hit.get("usage") or {}).get("requests", 1))
        return result
