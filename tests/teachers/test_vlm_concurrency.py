"""Concurrency and the rate limit, checked by counting requests at the server (no timing thresholds)."""

import threading
import time

import pytest

from fake_server import grey_query
from rankrl.teachers import VLMTeacher
from rankrl.teachers.audit import true_ranking
from rankrl.teachers.retry import RateLimiter


def queries(n):
    return [grey_query(f"q{i}", [0.1 + 0.08 * i, 0.9 - 0.05 * i, 0.05]) for i in range(n)]


def wait_until(predicate, what, timeout_s=20.0):
    """Poll for a state (a generous deadline only guards against a hang; it measures nothing)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.005)


@pytest.mark.parametrize("workers", [1, 3, 5])
def test_in_flight_requests_never_exceed_workers_and_reach_them(server, vlm_config, workers):
    # The server holds each request until `workers` are in flight (or 2 s pass), so overlap is certain.
    server.gate = workers
    teacher = VLMTeacher(vlm_config(workers=workers, timeout_s=10.0), "drawer-open", seed=0)
    qs = queries(2 * workers)
    results = teacher.answer(qs)
    assert server.max_in_flight == workers
    assert [r.ranking for r in results] == [true_ranking(q.progress) for q in qs]  # results keep query order
    teacher.close()


class SteppedClock:
    """A clock that moves only when the test says so; sleepers wake when their time has come."""

    def __init__(self):
        self.now = 0.0
        self.sleepers = 0
        self.cond = threading.Condition()

    def __call__(self):
        with self.cond:
            return self.now

    def sleep(self, seconds):
        with self.cond:
            target = self.now + seconds
            self.sleepers += 1
            self.cond.notify_all()
            self.cond.wait_for(lambda: self.now >= target)
            self.sleepers -= 1

    def advance(self, seconds):
        with self.cond:
            self.now += seconds
            self.cond.notify_all()

    def waiting(self):
        with self.cond:
            return self.sleepers


def test_rate_limit_counts_requests_per_window(server, vlm_config):
    clock = SteppedClock()
    limiter = RateLimiter(3, 60.0, clock=clock, sleep=clock.sleep)
    teacher = VLMTeacher(vlm_config(workers=5), "drawer-open", seed=0, rate_limiter=limiter)
    out = {}
    worker = threading.Thread(target=lambda: out.setdefault("r", teacher.answer(queries(7))))
    worker.start()
    # window 1: three requests go out; the other four queries wait in the limiter
    wait_until(lambda: server.request_count == 3 and clock.waiting() == 4, "the first window")
    assert server.request_count == 3
    clock.advance(30.0)  # half a window later nothing new may start
    wait_until(lambda: clock.waiting() == 4, "sleepers to re-check")
    assert server.request_count == 3
    clock.advance(30.0)
    wait_until(lambda: server.request_count == 6 and clock.waiting() == 1, "the second window")
    clock.advance(60.0)
    worker.join(timeout=20)
    assert server.request_count == 7 and len(out["r"]) == 7 and all(r.answered for r in out["r"])


def test_retries_also_wait_for_the_limiter(server, vlm_config):
    clock = SteppedClock()
    limiter = RateLimiter(1, 10.0, clock=clock, sleep=clock.sleep)
    teacher = VLMTeacher(vlm_config(workers=1), "drawer-open", seed=0, rate_limiter=limiter, sleep=lambda s: None)
    q = grey_query("q", [0.2, 0.8])
    server.inject(q.jpegs, "500")
    out = {}
    worker = threading.Thread(target=lambda: out.setdefault("r", teacher.answer([q])))
    worker.start()
    wait_until(lambda: server.request_count == 1 and clock.waiting() == 1, "the retry to wait")
    clock.advance(10.0)
    worker.join(timeout=20)
    assert server.request_count == 2 and out["r"][0].retries == 1 and out["r"][0].answered


def test_per_minute_conversion():
    assert (RateLimiter.per_minute(80).limit, RateLimiter.per_minute(80).period_s) == (80, 60.0)
    half = RateLimiter.per_minute(0.5)
    assert (half.limit, half.period_s) == (1, 120.0)
    odd = RateLimiter.per_minute(1.5)
    assert odd.limit == 1 and odd.period_s == pytest.approx(40.0)
    with pytest.raises(ValueError, match="limit"):
        RateLimiter(0, 1.0)
