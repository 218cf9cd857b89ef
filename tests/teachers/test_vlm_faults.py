"""Injected server faults: each is retried or discarded as specified, the run goes on, counters are right."""

import socket

import pytest

from fake_server import FakeVLMServer, grey_query
from rankrl.teachers import VLMTeacher
from rankrl.teachers.base import TeacherUnreachable
from rankrl.teachers.audit import true_ranking


class SleepLog:
    """Stands in for time.sleep in the retry loop: records the delays, waits for none."""

    def __init__(self):
        self.delays = []

    def __call__(self, seconds):
        self.delays.append(seconds)


def make(vlm_config, **overrides):
    sleeps = SleepLog()
    teacher = VLMTeacher(vlm_config(**overrides), "drawer-open", seed=0, sleep=sleeps, backoff_base_s=0.05)
    return teacher, sleeps


def batch():
    """Four queries; the fault goes to the first, the others must be unaffected."""
    return [grey_query(f"q{i}", [0.1 + 0.2 * i, 0.95 - 0.2 * i, 0.5 + 0.03 * i]) for i in range(4)]


TRANSIENT = [
    ("429", "rate_limited"),
    ("500", "server_error"),
    ("slow", "timeout"),
    ("drop", "connection"),
    ("malformed_json", "bad_response"),
]


@pytest.mark.parametrize("fault,reason", TRANSIENT)
def test_transient_fault_is_retried_then_answered(server, vlm_config, fault, reason):
    teacher, sleeps = make(vlm_config)
    queries = batch()
    server.inject(queries[0].jpegs, fault)
    results = teacher.answer(queries)
    assert [r.ranking for r in results] == [true_ranking(q.progress) for q in queries]
    assert results[0].retries == 1 and results[0].requests == 1
    assert all(r.retries == 0 for r in results[1:])
    assert server.request_count == 5
    c = teacher.counters()
    assert c["retries"] == 1 and c["discarded_queries"] == 0 and c["teacher_requests"] == 4
    assert len(sleeps.delays) == 1 and 0.025 <= sleeps.delays[0] <= 0.05  # first backoff: base * [0.5, 1]


@pytest.mark.parametrize("fault,reason", TRANSIENT)
def test_persistent_fault_discards_after_the_last_retry(server, vlm_config, fault, reason):
    teacher, sleeps = make(vlm_config, max_retries=2)
    queries = batch()
    server.inject(queries[0].jpegs, fault, fault, fault)
    results = teacher.answer(queries)
    assert results[0].discarded and results[0].reason == reason and results[0].ranking is None
    assert results[0].retries == 2 and results[0].requests == 0
    assert all(r.answered for r in results[1:])  # the run goes on
    assert server.request_count == 3 + 3
    c = teacher.counters()
    assert c["discarded_queries"] == 1 and c["reasons"] == {reason: 1} and c["retries"] == 2
    assert c["teacher_requests"] == 3 and c["input_tokens"] == server.prompt_tokens
    # exponential backoff with jitter: the second delay's range is twice the first's
    assert 0.025 <= sleeps.delays[0] <= 0.05 and 0.05 <= sleeps.delays[1] <= 0.1


def test_retry_after_is_honoured(server, vlm_config):
    teacher, sleeps = make(vlm_config)
    server.retry_after = "7"
    q = grey_query("q", [0.2, 0.6])
    server.inject(q.jpegs, "429", "429")
    (r,) = teacher.answer([q])
    assert r.ranking == [1, 0] and r.retries == 2
    assert sleeps.delays == [7.0, 7.0]


@pytest.mark.parametrize(
    "fault,reason", [("invalid_perm", "invalid_permutation"), ("refusal", "refusal"), ("text_refusal", "refusal")]
)
def test_bad_answers_are_discarded_without_retry(server, vlm_config, fault, reason):
    teacher, sleeps = make(vlm_config)
    queries = batch()
    server.inject(queries[0].jpegs, fault)
    results = teacher.answer(queries)
    assert results[0].discarded and results[0].reason == reason and results[0].retries == 0
    assert results[0].requests == 1 and results[0].input_tokens > 0  # a paid answer, counted
    assert all(r.answered for r in results[1:])
    assert server.request_count == 4 and sleeps.delays == []
    c = teacher.counters()
    assert c["discarded_queries"] == 1 and c["reasons"] == {reason: 1} and c["teacher_requests"] == 4


def test_rlvlmf_fault_in_the_label_call(server, vlm_config):
    teacher, _ = make(vlm_config, workers=1, max_retries=1)
    q = grey_query("r", [0.2, 0.7], "rlvlmf")
    server.inject(q.jpegs, "ok")  # the analysis call (with images) succeeds ...
    server.default_fault = "500"  # ... the text-only label call fails every time
    (r,) = teacher.answer([q])
    assert r.discarded and r.reason == "server_error"
    assert r.requests == 1 and r.retries == 1 and server.request_count == 3
    assert "Verdict" in r.raw  # the paid analysis is kept for inspection
    assert teacher.counters()["teacher_requests"] == 1


def test_bad_request_is_not_retried(server, vlm_config):
    teacher, sleeps = make(vlm_config, structured_output=False)
    server.default_fault = "reject_schema"  # no schema sent -> answered normally
    (ok,) = teacher.answer([grey_query("a", [0.2, 0.4])])
    assert ok.ranking == [1, 0]
    teacher2, _ = make(vlm_config)
    server.reset()
    server.default_fault = "reject_schema"
    (r,) = teacher2.answer([grey_query("b", [0.2, 0.4])])
    assert r.answered and server.request_count == 2  # one rejected, one free-text retry of the body


def closed_port() -> int:
    """A loopback port nothing listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_server_that_is_not_there_fails_at_once(vlm_config):
    url = f"http://127.0.0.1:{closed_port()}/v1"
    teacher, sleeps = make(vlm_config, base_url=url, max_retries=5)
    with pytest.raises(TeacherUnreachable) as err:
        teacher.check_reachable()
    assert str(err.value) == (
        f"the teacher at {url} cannot be reached ([Errno 111] Connection refused): start its server, "
        "or check teacher.base_url (--base-url)"
    )
    with pytest.raises(TeacherUnreachable):  # the first requests too: no retries, no backoff
        teacher.answer(batch())
    assert sleeps.delays == [] and teacher.counters()["queries"] == 0


def test_a_server_that_answered_once_is_retried_when_it_goes_away(vlm_config):
    own = FakeVLMServer().start()
    teacher, sleeps = make(vlm_config, base_url=own.base_url, max_retries=2, workers=1)
    teacher.check_reachable()  # GET /models: the fake server answers 501, which is an answer
    assert teacher.answer(batch()[:1])[0].answered
    own.default_fault = "drop"  # the open connection drops, and new ones are refused: the server went away
    own.stop()
    (gone,) = teacher.answer(batch()[1:2])  # a fault during the run, not a wrong address: retried as usual
    assert gone.discarded and gone.reason == "connection" and gone.retries == 2 and len(sleeps.delays) == 2
