"""VLM teacher: one client for any OpenAI-compatible Chat Completions endpoint.

A query's frames are shown in a random order (seeded by the teacher seed and
the image contents, and recorded in ``TeacherResult.shown_order``), numbered
"Image 1".."Image K", and the answer is mapped back to query positions.

Per query kind:

* ``rank`` / ``pair``: the goal prompt and the labelled images in one call; the
  reply is a ranking (a JSON schema asks for it where the server supports
  structured output; a rejected schema switches the teacher to free text).
* ``rlvlmf``: RL-VLM-F's analysis call with both images, then a text-only
  label call whose answer is 0 (image 1 better), 1 (image 2) or -1 (abstain).

Every HTTP attempt waits for the rate limiter.  429, 5xx, timeouts, dropped
connections and unreadable bodies are retried with exponential backoff and
jitter (or the server's Retry-After); after ``max_retries`` retries the query
is discarded and the run goes on.  A server that cannot be connected to before
it has answered once (nothing listens at ``base_url``, no such host) is not
retried: :class:`~rankrl.teachers.base.TeacherUnreachable` stops the caller at
once, and :meth:`VLMTeacher.check_reachable` asks before any work starts.  The SDK's own retries are disabled so that
every retry is ours and counted.  Replies are cached on disk, so a repeated
request costs nothing and is not counted as a request.
"""

from __future__ import annotations

import base64
import hashlib
import logging
import os
import random
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np
import openai

from rankrl.config import TeacherConfig
from rankrl.errors import ConfigError
from rankrl.teachers.base import Query, Teacher, TeacherResult, TeacherUnreachable
from rankrl.teachers.cache import ResponseCache, request_key
from rankrl.teachers.parsing import looks_like_refusal, parse_preference, parse_ranking
from rankrl.teachers.pricing import Prices, cost, is_placeholder, load_prices
from rankrl.teachers.prompts import PromptSet, load_prompts
from rankrl.teachers.retry import Failure, RateLimiter, backoff_delay, classify

log = logging.getLogger(__name__)

NO_KEY_PLACEHOLDER = "no-key-needed"
PROBE_TIMEOUT_S = 10.0
"""At most this long for :meth:`VLMTeacher.check_reachable`'s request (a slow answer is no verdict)."""


def _never_connected(exc: BaseException) -> bool:
    """Whether ``exc`` is a connection that was never made (refused, no such host), not one dropped or slow."""
    return isinstance(exc, openai.APIConnectionError) and not isinstance(exc, openai.APITimeoutError) and (
        type(exc.__cause__).__name__ == "ConnectError"  # httpx's, whichever httpx the SDK uses
    )


def ranking_schema(k: int) -> dict[str, Any]:
    """The structured-output format: ``{"ranking": [image numbers, best first]}``."""
    return {
        "type": "json_schema",
        "json_schema": {
            "name": "ranking",
            "strict": True,
            "schema": {
                "type": "object",
                "properties": {
                    "ranking": {
                        "type": "array",
                        "items": {"type": "integer"},
                        "description": f"All {k} image numbers (1 to {k}), each exactly once, from best to worst.",
                    }
                },
                "required": ["ranking"],
                "additionalProperties": False,
            },
        },
    }


def data_url(jpeg: bytes) -> str:
    if jpeg[:2] != b"\xff\xd8":
        raise ValueError("Query.jpegs must hold JPEG bytes (they start with FF D8)")
    return "data:image/jpeg;base64," + base64.b64encode(jpeg).decode("ascii")


def shown_order(jpegs: list[bytes], seed: int) -> list[int]:
    """The order the frames are shown in: a permutation seeded by ``seed`` and the image contents."""
    h = hashlib.sha256()
    for jpeg in jpegs:
        h.update(hashlib.sha256(jpeg).digest())
    rng = np.random.default_rng([int(seed), int.from_bytes(h.digest()[:8], "little")])
    return rng.permutation(len(jpegs)).tolist()


def resolve_api_key(config: TeacherConfig) -> str:
    """The key from ``os.environ[config.api_key_env]``; a placeholder for custom endpoints without one."""
    key = os.environ.get(config.api_key_env)
    if key:
        return key
    if config.base_url is not None:
        return NO_KEY_PLACEHOLDER
    raise ConfigError(
        "teacher.api_key_env",
        config.api_key_env,
        "the name of a set environment variable holding the API key (or set teacher.base_url "
        "for a local server that needs none)",
    )


@dataclass
class _Reply:
    content: Optional[str]
    refusal: Optional[str]
    finish_reason: Optional[str]


@dataclass
class _Usage:
    requests: int = 0
    calls: int = 0
    cached_calls: int = 0
    input_tokens: int = 0
    output_tokens: int = 0
    retries: int = 0
    cost: float = 0.0


class VLMTeacher(Teacher):
    """Ranks frames with a vision-language model over the Chat Completions API."""

    name = "openai"

    def __init__(
        self,
        config: TeacherConfig,
        task: str,
        seed: int,
        cache_dir: Optional[str | Path] = None,
        *,
        rate_limiter: Optional[RateLimiter] = None,
        sleep: Callable[[float], None] = time.sleep,
        backoff_base_s: float = 1.0,
        backoff_max_s: float = 60.0,
        prices: Optional[Prices] = None,
    ):
        super().__init__()
        self.config = config
        self.task = task
        self.seed = int(seed)
        self.prompts: PromptSet = load_prompts(config.prompts_file, task, config.task_description)
        self.prices = prices if prices is not None else load_prices(config.prices_file)
        if is_placeholder(config.model, self.prices):
            log.warning(
                "the price of %s is a placeholder: cost estimates are not real (set a prices_file)", config.model
            )
        self.cache = ResponseCache(cache_dir if config.cache else None)
        self.limiter = rate_limiter or RateLimiter.per_minute(config.requests_per_minute)
        self._sleep = sleep
        self._backoff = (float(backoff_base_s), float(backoff_max_s))
        self._jitter = random.Random(self.seed)
        self._client = openai.OpenAI(
            api_key=resolve_api_key(config),
            base_url=config.base_url,
            timeout=config.timeout_s,
            max_retries=0,
        )
        official = config.base_url is None or "api.openai.com" in config.base_url
        self._max_tokens_field = "max_completion_tokens" if official else "max_tokens"
        self._lock = threading.Lock()
        self._structured = bool(config.structured_output)
        self._schema_rejections = 0
        self._sent = 0
        self._in_flight = 0
        self._spent = 0.0
        self._refused_for_budget = False
        self._reached = False  # the server has answered (anything) at least once
        self._unreachable: Optional[str] = None  # why it could not be connected to, before it ever answered
        self._pool: Optional[ThreadPoolExecutor] = None

    # ------------------------------------------------------------------ public API

    @property
    def budget_exhausted(self) -> bool:
        with self._lock:
            return self._refused_for_budget or self._cap_reached()

    def counters(self) -> dict[str, Any]:
        out = super().counters()
        with self._lock:
            out.update(
                structured_output=self._structured,
                schema_rejections=self._schema_rejections,
                cache_hits=self.cache.hits,
            )
        return out

    def state_dict(self) -> dict[str, Any]:
        d = super().state_dict()
        with self._lock:
            d.update(
                structured=self._structured,
                schema_rejections=self._schema_rejections,
                sent=self._sent,
                spent=self._spent,
                refused_for_budget=self._refused_for_budget,
            )
        return d

    def load_state_dict(self, d: dict[str, Any]) -> None:
        super().load_state_dict(d)
        with self._lock:
            self._structured = bool(d.get("structured", self._structured))
            self._schema_rejections = int(d.get("schema_rejections", 0))
            self._sent = int(d.get("sent", 0))
            self._spent = float(d.get("spent", 0.0))
            self._refused_for_budget = bool(d.get("refused_for_budget", False))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        self._client.close()

    def check_reachable(self) -> None:
        """One request that costs nothing (``GET /models``): any answer, even an error status, will do.

        Raises:
            TeacherUnreachable: the connection was refused or the host is unknown.
        """
        try:
            self._client.with_options(timeout=min(PROBE_TIMEOUT_S, self.config.timeout_s)).models.list()
            answered = True
        except Exception as exc:  # noqa: BLE001 - only "never connected" is a verdict
            if _never_connected(exc):
                raise self._unreachable_error(str(exc.__cause__)) from None
            answered = not isinstance(exc, openai.APIConnectionError)  # a status or a body: it answered
        with self._lock:
            self._reached |= answered

    def _unreachable_error(self, detail: str) -> TeacherUnreachable:
        where = self.config.base_url or "the OpenAI API"
        return TeacherUnreachable(
            f"the teacher at {where} cannot be reached ({detail}): start its server, or check teacher.base_url (--base-url)"
        )

    def _answer(self, queries: list[Query]) -> list[TeacherResult]:
        if self.config.workers <= 1 or len(queries) <= 1:
            results = [self._answer_one(q) for q in queries]
        else:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(max_workers=self.config.workers, thread_name_prefix="vlm-teacher")
            results = list(self._pool.map(self._answer_one, queries))
        with self._lock:
            unreachable = None if self._reached else self._unreachable
        if unreachable is not None:
            raise self._unreachable_error(unreachable)
        return results

    # ------------------------------------------------------------------ one query

    def _answer_one(self, query: Query) -> TeacherResult:
        start = time.perf_counter()
        usage = _Usage()
        order = shown_order(query.jpegs, self.seed)
        try:
            if query.spec.analysis_first:
                result = self._rlvlmf(query, order, usage)
            else:
                result = self._rank(query, order, usage)
        except Exception:
            log.exception("query %s failed unexpectedly", query.query_id)
            raise
        result.shown_order = order
        result.requests = usage.requests
        result.input_tokens = usage.input_tokens
        result.output_tokens = usage.output_tokens
        result.retries = usage.retries
        result.cost = usage.cost
        result.cached = usage.calls > 0 and usage.cached_calls == usage.calls
        result.latency_s = time.perf_counter() - start
        if result.discarded:
            log.warning("query %s discarded: %s", query.query_id, result.reason)
        return result

    def _rank(self, query: Query, order: list[int], usage: _Usage) -> TeacherResult:
        structured = self._structured
        reply = self._call(self._rank_body(query, order, structured), usage)
        if isinstance(reply, Failure) and reply.reason == "bad_request" and structured:
            # Servers without structured output answer 400; if free text then works, stay with free text.
            rejected = reply
            reply = self._call(self._rank_body(query, order, False), usage)
            if not isinstance(reply, Failure):
                with self._lock:
                    if self._structured:
                        log.warning(
                            "the server rejected structured output (%s): using free-text answers", rejected.message
                        )
                    self._structured = False
                    self._schema_rejections += 1
        if isinstance(reply, Failure):
            return self._failed(query, reply)
        raw = reply.content if reply.content is not None else reply.refusal
        if reply.refusal and not reply.content:
            return TeacherResult(query.query_id, discarded=True, reason="refusal", raw=raw)
        parsed = parse_ranking(reply.content, query.k)
        if parsed.ranking is None:
            return TeacherResult(query.query_id, discarded=True, reason=parsed.reason, raw=raw)
        return TeacherResult(query.query_id, ranking=[order[j] for j in parsed.ranking], raw=raw)

    def _rlvlmf(self, query: Query, order: list[int], usage: _Usage) -> TeacherResult:
        first = self._call(self._analysis_body(query, order), usage)
        if isinstance(first, Failure):
            return self._failed(query, first)
        if not first.content:
            reason = "refusal" if first.refusal else "empty"
            return TeacherResult(query.query_id, discarded=True, reason=reason, raw=first.refusal)
        if looks_like_refusal(first.content) and len(first.content) < 200:
            return TeacherResult(query.query_id, discarded=True, reason="refusal", raw=first.content)
        second = self._call(self._selection_body(first.content), usage)
        if isinstance(second, Failure):
            result = self._failed(query, second)
            result.raw = first.content
            return result
        raw = first.content + "\n---\n" + (second.content or second.refusal or "")
        label, reason = parse_preference(second.content)
        if label is None:
            return TeacherResult(query.query_id, discarded=True, reason=reason, raw=raw)
        if label == -1:
            return TeacherResult(query.query_id, abstained=True, reason="no_preference", raw=raw)
        best, worst = (order[0], order[1]) if label == 0 else (order[1], order[0])
        return TeacherResult(query.query_id, ranking=[best, worst], raw=raw)

    def _failed(self, query: Query, failure: Failure) -> TeacherResult:
        if failure.reason == "budget":
            return TeacherResult(query.query_id, abstained=True, reason="budget")
        if failure.reason == "auth":
            log.error("the server refused the API key (%s): check %s", failure.message, self.config.api_key_env)
        return TeacherResult(query.query_id, discarded=True, reason=failure.reason)

    # ------------------------------------------------------------------ request bodies

    def _params(self) -> dict[str, Any]:
        cfg = self.config
        params: dict[str, Any] = {"model": cfg.model}
        if cfg.temperature is not None:
            params["temperature"] = cfg.temperature
        if cfg.reasoning_effort is not None:
            params["reasoning_effort"] = cfg.reasoning_effort
        if cfg.max_output_tokens is not None:
            params[self._max_tokens_field] = cfg.max_output_tokens
        return params

    def _image(self, jpeg: bytes) -> dict[str, Any]:
        return {"type": "image_url", "image_url": {"url": data_url(jpeg), "detail": self.config.image_detail}}

    def _labelled_images(self, query: Query, order: list[int]) -> list[dict[str, Any]]:
        parts: list[dict[str, Any]] = []
        for j, pos in enumerate(order):
            parts.append({"type": "text", "text": f"Image {j + 1}:"})
            parts.append(self._image(query.jpegs[pos]))
        return parts

    def _rank_body(self, query: Query, order: list[int], structured: bool) -> dict[str, Any]:
        content = [{"type": "text", "text": self.prompts.rank_prompt(query.task or self.task)}]
        content += self._labelled_images(query, order)
        body = self._params()
        if structured:
            body["response_format"] = ranking_schema(query.k)
        else:
            content.append({"type": "text", "text": self.prompts.format_text(query.k)})
        body["messages"] = [{"role": "user", "content": content}]
        return body

    def _analysis_body(self, query: Query, order: list[int]) -> dict[str, Any]:
        before, between, after = self.prompts.analysis_parts(query.task or self.task)
        images = self._labelled_images(query, order)
        content: list[dict[str, Any]] = [{"type": "text", "text": before}, *images[:2]]
        if between:
            content.append({"type": "text", "text": between})
        content += [*images[2:], {"type": "text", "text": after}]
        body = self._params()
        body["messages"] = [{"role": "user", "content": content}]
        return body

    def _selection_body(self, analysis: str) -> dict[str, Any]:
        body = self._params()
        body["messages"] = [{"role": "user", "content": self.prompts.selection_prompt(analysis)}]
        return body

    # ------------------------------------------------------------------ one call

    def _cap_reached(self) -> bool:
        cfg = self.config
        if cfg.max_requests is not None and self._sent + self._in_flight >= cfg.max_requests:
            return True
        return cfg.max_cost is not None and self._spent >= cfg.max_cost

    def _reserve(self) -> bool:
        with self._lock:
            if self._cap_reached():
                if not self._refused_for_budget:
                    log.warning("teacher spend cap reached: no more requests are sent")
                self._refused_for_budget = True
                return False
            self._in_flight += 1
            return True

    def _call(self, body: dict[str, Any], usage: _Usage) -> _Reply | Failure:
        """One chat completion, from the cache or the server (with retries)."""
        usage.calls += 1
        key = request_key(body) if self.cache.enabled else ""
        hit = self.cache.get(key) if key else None
        if hit is not None:
            # The reply was paid once, when it was cached (by this run before a kill, or an
            # earlier run): its usage stays on the books, so a resumed run's accounts equal
            # an uninterrupted run's, while nothing is sent or paid again.
            usage.cached_calls += 1
            paid = hit.get("usage") or {}
            usage.requests += int(paid.get("requests", 1))
            usage.input_tokens += int(paid.get("input_tokens", 0))
            usage.output_tokens += int(paid.get("output_tokens", 0))
            usage.cost += float(paid.get("cost", 0.0))
            return _Reply(hit.get("content"), hit.get("refusal"), hit.get("finish_reason"))
        if not self._reserve():
            return Failure("budget", False)
        outcome: _Reply | Failure = Failure("connection", False)
        before = (usage.requests, usage.input_tokens, usage.output_tokens, usage.cost)
        try:
            outcome = self._send(body, usage)
        finally:
            with self._lock:
                self._in_flight -= 1
                self._sent += int(isinstance(outcome, _Reply))
        if isinstance(outcome, _Reply) and key:
            paid = {
                "requests": usage.requests - before[0],
                "input_tokens": usage.input_tokens - before[1],
                "output_tokens": usage.output_tokens - before[2],
                "cost": usage.cost - before[3],
            }
            self.cache.put(
                key,
                {
                    "content": outcome.content,
                    "refusal": outcome.refusal,
                    "finish_reason": outcome.finish_reason,
                    "usage": paid,
                },
            )
        return outcome

    def _send(self, body: dict[str, Any], usage: _Usage) -> _Reply | Failure:
        attempt = 0
        while True:
            self.limiter.acquire()
            try:
                completion = self._client.chat.completions.create(**body)
                return self._accept(completion, usage)
            except Exception as exc:  # noqa: BLE001 - classify() re-raises what it does not know
                failure = classify(exc)
                refused = str(exc.__cause__) if _never_connected(exc) else None
            with self._lock:
                self._reached |= failure.status is not None  # an error status is an answer too
                if refused is not None and not self._reached:
                    self._unreachable = refused
                stop = self._unreachable is not None and not self._reached
            if stop or not failure.retryable or attempt >= self.config.max_retries:
                return failure
            with self._lock:
                delay = failure.retry_after
                if delay is None:
                    delay = backoff_delay(attempt, *self._backoff, self._jitter)
            usage.retries += 1
            attempt += 1
            log.info("retry %d after %s in %.2f s", attempt, failure.reason, delay)
            self._sleep(delay)

    def _accept(self, completion: Any, usage: _Usage) -> _Reply:
        """Count a completion's usage and cost and take its first choice (an empty reply when it has none)."""
        u = getattr(completion, "usage", None)
        in_tok = int(getattr(u, "prompt_tokens", 0) or 0)
        out_tok = int(getattr(u, "completion_tokens", 0) or 0)
        c = cost(self.config.model, in_tok, out_tok, self.prices)
        usage.requests += 1
        usage.input_tokens += in_tok
        usage.output_tokens += out_tok
        usage.cost += c
        with self._lock:
            self._spent += c
            self._reached = True
        choices = getattr(completion, "choices", None) or []
        if not choices:
            return _Reply(None, None, None)
        msg = choices[0].message
        return _Reply(getattr(msg, "content", None), getattr(msg, "refusal", None), choices[0].finish_reason)
