"""The batch between page and teacher: pending answers, undo, send, close; replays are refused."""

import threading

import pytest

from human_helpers import frame_query
from rankrl.teachers.human.answers import SubmissionError
from rankrl.teachers.human.session import AskedQuery, LabelSession


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def asked(query_id, k=3, kind="rank"):
    return AskedQuery(frame_query(query_id, k, kind), list(range(k))[::-1], ["the prompt"])


@pytest.fixture
def session():
    clock = FakeClock()
    s = LabelSession("door-close-v3", "close the door", clock=clock)
    s.clock = clock
    return s


def refused(call, *args):
    with pytest.raises(SubmissionError) as err:
        call(*args)
    return err.value.status, err.value.message


def test_answers_wait_for_send_and_the_last_can_be_undone(session):
    session.post([asked("a"), asked("b", kind="pair", k=2)], deadline=160.0)
    session.clock.now = 104.0
    session.submit({"query_id": "a", "ranking": [1, 2, 3]})
    session.submit({"query_id": "b", "choice": "left"})
    state = session.snapshot()
    assert state["left"] == 0 and [p["query_id"] for p in state["pending"]] == ["a", "b"]
    assert state["seconds_left"] == pytest.approx(56.0)
    assert session.undo() == "b"
    assert session.open_count() == 1
    assert refused(session.send) == (409, "1 of 2 queries are still open: answer or skip them")
    session.submit({"query_id": "b", "choice": "right"})
    assert not session.wait_sent(0)
    assert session.send() == 2
    assert session.wait_sent(0)
    closed = session.close_batch()
    assert closed.answers["a"].ranking == [2, 1, 0]  # frames 1, 2, 3 are shown_order = positions 2, 1, 0
    assert closed.answers["b"].ranking == [0, 1] and closed.answers["b"].entered == "right"
    assert closed.latency_s["a"] == pytest.approx(4.0)
    state = session.snapshot()
    assert state["state"] == "idle" and state["totals"] == {"label": 2}
    assert [h["query_id"] for h in state["history"]] == ["b", "a"]  # latest first


def test_a_replayed_answer_is_refused_and_not_stored_twice(session):
    session.post([asked("a"), asked("b")], deadline=None)
    session.submit({"query_id": "a", "ranking": [2, 1, 3]})
    status, message = refused(session.submit, {"query_id": "a", "ranking": [2, 1, 3]})
    assert status == 409 and "already answered (2 > 1 > 3)" in message
    session.submit({"query_id": "b", "skip": True})
    session.send()
    assert refused(session.send)[0] == 409
    closed = session.close_batch()
    assert len(closed.answers) == 2
    status, message = refused(session.submit, {"query_id": "a", "ranking": [1, 2, 3]})
    assert status == 409 and "takes no more answers: its labels were sent" in message
    assert refused(session.undo)[0] == 409


def test_unknown_ids_and_closed_batches(session):
    assert refused(session.submit, {"query_id": "zz", "ranking": [1, 2, 3]})[0] == 400
    assert refused(session.submit, ["not", "an", "object"])[0] == 400
    session.post([asked("a"), asked("b")], deadline=110.0)
    status, message = refused(session.submit, {"query_id": "zz", "ranking": [1, 2, 3]})
    assert status == 400 and "unknown query id 'zz'" in message
    session.submit({"query_id": "a", "ranking": [3, 2, 1]})
    closed = session.close_batch()  # the teacher gave up waiting: "a" was pending, "b" never answered
    assert list(closed.answers) == ["a"]
    status, message = refused(session.submit, {"query_id": "b", "ranking": [1, 2, 3]})
    assert status == 409 and "timed out" in message
    assert session.snapshot()["totals"] == {"label": 1, "timed out": 1}


def test_images_come_from_the_open_batch_only(session):
    a = asked("a")
    session.post([a], deadline=None)
    assert session.image("a", 1) == a.query.jpegs[2]  # frame 1 is shown_order[0] = position 2
    assert refused(session.image, "a", 4)[0] == 404
    assert refused(session.image, "nope", 1)[0] == 404
    session.close_batch()
    assert refused(session.image, "a", 1)[0] == 404


def test_post_refuses_duplicates_and_overlap(session):
    with pytest.raises(ValueError, match="distinct"):
        session.post([asked("a"), asked("a")], deadline=None)
    session.post([asked("a")], deadline=None)
    with pytest.raises(RuntimeError, match="still open"):
        session.post([asked("b")], deadline=None)


def test_wait_sent_wakes_when_the_page_sends(session):
    session.post([asked("a")], deadline=None)
    woke = []
    waiter = threading.Thread(target=lambda: woke.append(session.wait_sent(10)))
    waiter.start()
    session.submit({"query_id": "a", "skip": True})
    session.send()
    waiter.join(5)
    assert woke == [True]


def test_each_answer_is_handed_over_as_it_is_given_and_an_undo_takes_it_back():
    given, undone = [], []
    clock = FakeClock()
    session = LabelSession("door-close-v3", "close the door", clock=clock,
                           on_answer=lambda a, answer, latency: given.append((a.query_id, answer.entered, latency)),
                           on_undo=lambda a: undone.append(a.query_id))
    session.post([asked("a"), asked("b")], deadline=None)
    clock.now = 102.0
    session.submit({"query_id": "a", "ranking": [2, 1, 3]})
    assert given == [("a", "2 > 1 > 3", 2.0)]  # before any Send: a crash now loses nothing
    session.undo()
    assert undone == ["a"]

    def refuse(*_):
        raise SubmissionError(500, "the answer could not be saved")

    session._on_answer = refuse
    assert refused(session.submit, {"query_id": "a", "ranking": [1, 2, 3]}) == (500, "the answer could not be saved")
    assert session.open_count() == 2  # an answer that could not be saved was not taken


def test_latency_is_the_time_on_screen_and_the_page_gets_a_rate(session):
    session.post([asked("a"), asked("b"), asked("c")], deadline=None)
    session.clock.now = 150.0
    session.submit({"query_id": "a", "ranking": [1, 2, 3]})  # 50 s after the batch was posted
    session.clock.now = 160.0
    session.undo()
    session.clock.now = 163.0
    session.submit({"query_id": "a", "ranking": [3, 2, 1]})  # answered again 3 s after the undo
    session.clock.now = 190.0
    session.submit({"query_id": "b", "skip": True, "seconds": 2.5})  # the page measured it (a tab left hidden)
    assert refused(session.submit, {"query_id": "c", "skip": True, "seconds": -1})[0] == 400
    assert session.snapshot()["per_minute"] == round(60 * 2 / 5.5, 2)
    session.submit({"query_id": "c", "cant_tell": True})
    closed = session.close_batch()
    assert closed.latency_s == {"a": 3.0, "b": 2.5, "c": 0.0}  # c: shown since b was answered, at 190
    assert session.snapshot()["totals"] == {"label": 1, "skipped": 1, "can't tell": 1}


def test_the_session_ends_with_a_last_word_for_the_page(session):
    assert session.snapshot()["done"] is None and session.snapshot()["state"] == "idle"
    session.note_earlier(2)
    session.finish("done: 3 labels written to out/labels.jsonl")
    assert session.wait_finish_seen(5.0) is False  # no page ever asked: nobody to wait for
    state = session.snapshot()
    assert state["state"] == "done" and state["done"] == "done: 3 labels written to out/labels.jsonl"
    assert state["earlier"] == 2
    assert session.wait_finish_seen(5.0) is False  # a script's snapshot is not a page's
    session.snapshot(by_page=True)
    assert session.wait_finish_seen(5.0) is True
    session.finish("done again")
    session.clock.now += 10  # the page last asked 10 s ago: it is gone, nobody waits for it
    assert session.wait_finish_seen(5.0) is False
