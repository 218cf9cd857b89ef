"""Request pacing and failure handling for the VLM client: a rate limiter, backoff, error classes.

* :class:`RateLimiter`: at most ``limit`` request starts in any window of ``period_s``
  seconds (a sliding window, so a burst up to the limit goes out at once).
* :func:`backoff_delay`: exponential backoff with jitter, ``min(max, base * 2**attempt)``
  scaled by a uniform factor in [0.5, 1].
* :func:`retry_after_s`: the server's ``retry-after-ms`` / ``retry-after`` header
  (seconds or an HTTP date), which replaces the backoff delay when present.
* :func:`classify`: maps an exception from the ``openai`` SDK to a reason and whether
  it is worth retrying (429, 5xx, timeouts, dropped connections, unreadable bodies).
"""

from __future__ import annotations

import email.utils
import math
import random
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable, Optional

import openai

MAX_RETRY_AFTER_S = 600.0


class RateLimiter:
    """Sliding-window limiter: ``acquire()`` blocks until a request may start."""

    def __init__(
        self,
        limit: int,
        period_s: float,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ):
        if limit < 1 or period_s <= 0:
            raise ValueError(f"RateLimiter needs limit >= 1 and period_s > 0, got {limit}, {period_s}")
        self.limit = int(limit)
        self.period_s = float(period_s)
        self._clock = clock
        self._sleep = sleep
        self._starts: deque[float] = deque()
        self._lock = threading.Lock()

    @classmethod
    def per_minute(cls, requests_per_minute: float, **kwargs: Any) -> "RateLimiter":
        """``requests_per_minute`` as a window: 80/min -> 80 starts per 60 s; 0.5/min -> 1 per 120 s."""
        if requests_per_minute >= 1:
            limit = int(math.floor(requests_per_minute))
            return cls(limit, 60.0 * limit / requests_per_minute, **kwargs)
        return cls(1, 60.0 / requests_per_minute, **kwargs)

    def acquire(self) -> float:
        """Wait for a free slot, take it, and return the seconds waited."""
        waited = 0.0
        while True:
            with self._lock:
                now = self._clock()
                while self._starts and self._starts[0] <= now - self.period_s:
                    self._starts.popleft()
                if len(self._starts) < self.limit:
                    self._starts.append(now)
                    return waited
                delay = self._starts[0] + self.period_s - now
            self._sleep(delay)
            waited += delay


def backoff_delay(attempt: int, base_s: float, max_s: float, rng: random.Random) -> float:
    """Delay before retry number ``attempt + 1`` (attempt counts from 0).

    Args:
        attempt: attempts made so far, from 0.
        base_s: the first delay's upper bound.
        max_s: the largest delay.
        rng: the jitter's generator.
    """
    return min(max_s, base_s * (2.0**attempt)) * rng.uniform(0.5, 1.0)


def retry_after_s(headers: Any) -> Optional[float]:
    """Seconds the server asked us to wait, from ``retry-after-ms`` or ``retry-after``; None if absent."""
    if headers is None:
        return None
    ms = headers.get("retry-after-ms")
    if ms is not None:
        try:
            return min(MAX_RETRY_AFTER_S, max(0.0, float(ms) / 1000.0))
        except ValueError:
            pass
    value = headers.get("retry-after")
    if value is None:
        return None
    try:
        return min(MAX_RETRY_AFTER_S, max(0.0, float(value)))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    return min(MAX_RETRY_AFTER_S, max(0.0, when.timestamp() - time.time()))


@dataclass(frozen=True)
class Failure:
    """A classified request failure."""

    reason: str
    retryable: bool
    retry_after: Optional[float] = None
    status: Optional[int] = None
    message: str = ""


def classify(exc: BaseException) -> Failure:
    """The reason and retry policy of an exception raised by a Chat Completions call."""
    if isinstance(exc, openai.APIStatusError):
        status = exc.status_code
        after = retry_after_s(getattr(exc.response, "headers", None))
        message = f"HTTP {status}"
        if status == 429:
            return Failure("rate_limited", True, after, status, message)
        if status >= 500 or status in (408, 409):
            return Failure("timeout" if status == 408 else "server_error", True, after, status, message)
        if status in (401, 403):  # the body may quote part of the key: never keep it
            return Failure("auth", False, None, status, message)
        detail = str(getattr(exc, "message", ""))[:300]
        return Failure("bad_request", False, None, status, f"{message}: {detail}" if detail else message)
    if isinstance(exc, openai.APITimeoutError):
        return Failure("timeout", True, message="timed out")
    if isinstance(exc, openai.APIConnectionError):
        return Failure("connection", True, message=type(exc.__cause__ or exc).__name__)
    if isinstance(exc, (openai.APIResponseValidationError, ValueError)):
        return Failure("bad_response", True, message=type(exc).__name__)
    raise exc
