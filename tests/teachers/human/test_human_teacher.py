"""HumanTeacher on the common path: result type, counters, audit, cache (a person is never asked twice), budget, status."""

import json

import pytest

from human_helpers import Answering, PageClient, frame_query
from rankrl.config import TrainConfig
from rankrl.validation import validate
from rankrl.errors import ConfigError
from rankrl.teachers import HumanTeacher, make_teacher


def label_by_http(teacher, queries, payloads):
    """Answer the queries the page shows (one payload each, in order) and send them."""
    waiting = Answering(teacher, queries)
    client = PageClient(teacher.url)
    state = client.wait_open(len(payloads))
    for query, payload in zip(state["queries"], payloads):
        assert client.post("/api/answer", {"query_id": query["query_id"], **payload})[0] == 200
    assert client.post("/api/send")[0] == 200
    return waiting.join()


def test_answers_are_audited_and_counted_like_any_teacher(human_teacher):
    teacher = human_teacher()
    rank, pair = frame_query("q0", 4), frame_query("q1", 2, "pair")
    # enter the true order (frame i has progress i / (k - 1)): shown frame j is position shown_order[j]
    probe = teacher._asked(rank).shown_order
    best_first = sorted(range(4), key=lambda pos: -rank.progress[pos])
    entered = [probe.index(pos) + 1 for pos in best_first]
    results = label_by_http(teacher, [rank, pair], [{"ranking": entered}, {"choice": "equal"}])
    assert results[0].ranking == best_first and results[0].audit["kendall_tau"] == 1.0
    assert results[1].tie and results[1].ranking == [0, 1] and results[1].reason == "equal"
    counters = teacher.counters()
    assert counters["answered_queries"] == 2 and counters["tie_queries"] == 1
    assert counters["label_kendall_tau"] == 1.0 and counters["estimated_cost"] == 0.0
    assert counters["teacher_requests"] == 2 and counters["input_tokens"] == 0


def test_a_resumed_run_never_asks_the_person_twice(human_teacher, tmp_path):
    cache = tmp_path / "teacher_cache"
    queries = [frame_query("q0", 4), frame_query("q1", 2, "pair"), frame_query("q2", 3)]
    first = human_teacher(cache_dir=cache)
    given = label_by_http(first, queries, [{"ranking": [2, 4, 1, 3]}, {"choice": "right"}, {"skip": True}])
    state = first.state_dict()
    first.close()

    again = human_teacher(cache_dir=cache)  # a new server, a new token, the same cache
    again.load_state_dict(state)
    replayed = again.answer(queries)  # returns at once: nothing is posted to the page
    assert again.session.snapshot()["batch"] == 0
    for old, new in zip(given, replayed):
        assert new.cached and not old.cached
        assert (new.ranking, new.tie, new.abstained, new.reason, new.raw) == (
            old.ranking, old.tie, old.abstained, old.reason, old.raw
        )
        assert new.requests == old.requests == 1
    assert again.counters()["cached_queries"] == 3 and again.counters()["cache_hits"] == 3


def test_timeouts_are_not_cached(human_teacher, tmp_path):
    cache = tmp_path / "teacher_cache"
    query = frame_query("q0", 3)
    assert human_teacher(cache_dir=cache, label_timeout_s=0.2).answer([query])[0].reason == "timeout"
    again = human_teacher(cache_dir=cache)
    result = label_by_http(again, [query], [{"ranking": [1, 2, 3]}])[0]
    assert result.answered and not result.cached


def test_the_request_cap_limits_the_persons_judgements(human_teacher):
    teacher = human_teacher(max_requests=1)
    results = label_by_http(teacher, [frame_query("q0", 3), frame_query("q1", 3)], [{"ranking": [1, 2, 3]}])
    assert results[0].answered and results[1].abstained and results[1].reason == "budget"
    assert teacher.budget_exhausted
    state = teacher.state_dict()
    restored = human_teacher(max_requests=1)
    restored.load_state_dict(state)
    assert restored.budget_exhausted and restored.answer([frame_query("q2", 2, "pair")])[0].reason == "budget"


def test_the_status_says_it_waits_and_where(human_teacher):
    teacher = human_teacher()
    messages = []
    teacher.on_status(messages.append)
    label_by_http(teacher, [frame_query("q0", 2, "pair")], [{"choice": "left"}])
    assert messages[0].startswith(f"waiting for labels at {teacher.url}: 1 query open, timeout in 0:")
    assert messages[-1] is None


def test_the_page_shows_the_vlm_text(human_teacher):
    teacher = human_teacher(task="drawer-open")
    waiting = Answering(teacher, [frame_query("q0", 3, task="drawer-open"), frame_query("q1", 2, "rlvlmf", "drawer-open")])
    client = PageClient(teacher.url)
    state = client.wait_open(2)
    prompts = teacher.prompts
    assert state["description"] == prompts.description("drawer-open")
    assert state["queries"][0]["prompt"] == [prompts.rank_prompt("drawer-open")]
    assert state["queries"][1]["prompt"] == list(prompts.analysis_parts("drawer-open"))
    assert state["left"] == 2
    for query in state["queries"]:
        client.post("/api/answer", {"query_id": query["query_id"], "skip": True})
    client.post("/api/send")
    waiting.join()


def test_make_teacher_builds_it_with_the_run_cache(tmp_path, capsys):
    from rankrl.config import TeacherConfig

    teacher = make_teacher(TeacherConfig(kind="human"), "door-close", 0, run_dir=tmp_path)
    try:
        assert isinstance(teacher, HumanTeacher) and teacher.cache.directory == tmp_path / "teacher_cache"
        assert capsys.readouterr().err.strip() == f"rankrl: label the frames at {teacher.url}"
    finally:
        teacher.close()


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("host", "", "an IP address or host name"),
        ("host", "http://x", "an IP address or host name"),
        ("port", 70000, "an integer in [0, 65535]"),
        ("port", -1, "an integer in [0, 65535]"),
        ("port", "8000", "an integer in [0, 65535]"),
        ("label_timeout_s", 0, "None (no limit) or a number of seconds > 0"),
        ("label_timeout_s", "1", "None (no limit) or a number of seconds > 0"),
    ],
)
def test_bad_settings_name_the_field(field, value, words):
    cfg = TrainConfig()
    cfg.teacher.kind = "human"
    setattr(cfg.teacher, field, value)
    with pytest.raises(ConfigError) as err:
        validate(cfg)
    assert f"teacher.{field}" in str(err.value) and words in str(err.value)


def test_the_kind_is_a_valid_choice_and_a_wrong_one_lists_it():
    cfg = TrainConfig()
    cfg.teacher.kind = "person"
    with pytest.raises(ConfigError, match=r"\['sim', 'openai', 'human'\]"):
        validate(cfg)
    cfg.teacher.kind, cfg.teacher.label_timeout_s = "human", None
    assert validate(cfg).teacher.kind == "human"
    assert json.loads(json.dumps(cfg.to_dict()))["teacher"]["port"] == 0


def test_rankrl_train_takes_the_human_teachers_settings():
    from rankrl.cli import build_train_config, make_parser

    argv = ["train", "--preset", "quickstart", "--teacher", "human", "--teacher.port", "8123", "--teacher.label-timeout-s", "600"]
    args, extra = make_parser().parse_known_args(argv)
    cfg = build_train_config(args, extra)
    assert (cfg.teacher.kind, cfg.teacher.host, cfg.teacher.port, cfg.teacher.label_timeout_s) == ("human", "127.0.0.1", 8123, 600.0)


def test_every_answer_is_saved_as_given_so_an_interruption_loses_none(human_teacher, tmp_path):
    cache = tmp_path / "teacher_cache"
    queries = [frame_query("q0", 3), frame_query("q1", 2, "pair"), frame_query("q2", 4)]  # three cache keys
    first = human_teacher(cache_dir=cache, label_timeout_s=3.0)  # the person gives up (or Ctrl-C) before Send
    waiting = Answering(first, queries)
    client = PageClient(first.url)
    client.wait_open(3)
    assert client.post("/api/answer", {"query_id": "q0", "ranking": [3, 1, 2], "seconds": 4.0})[0] == 200
    assert client.post("/api/answer", {"query_id": "q1", "skip": True})[0] == 200
    assert client.post("/api/answer", {"query_id": "q2", "ranking": [1, 2, 3, 4]})[0] == 200
    assert len(first.cache) == 3
    assert client.post("/api/undo")[0] == 200  # an undone answer is forgotten at once
    assert len(first.cache) == 2

    again = human_teacher(cache_dir=cache)  # the rerun, while the first still waits: only q2 is asked
    resumed = Answering(again, queries)
    page = PageClient(again.url)
    state = page.wait_open(1)
    assert [q["query_id"] for q in state["queries"]] == ["q2"] and state["earlier"] == 2
    assert page.post("/api/answer", {"query_id": "q2", "choice": "x"})[0] == 400
    assert page.post("/api/answer", {"query_id": "q2", "ranking": [2, 1, 3, 4]})[0] == 200
    assert page.post("/api/send")[0] == 200
    q0, q1, q2 = resumed.join()
    assert q0.cached and q0.raw == "3 > 1 > 2" and q0.latency_s == 4.0  # the time it was on screen, kept
    assert q1.cached and q1.reason == "skip" and not q2.cached and q2.raw == "2 > 1 > 3 > 4"
    timed_out = waiting.join(10)[2]
    assert timed_out.reason == "timeout"


def test_skipped_queries_are_asked_again_on_request_and_cant_tell_is_kept(human_teacher, tmp_path):
    cache = tmp_path / "teacher_cache"
    queries = [frame_query("q0", 3), frame_query("q1", 4), frame_query("q2", 2, "pair")]
    label_by_http(human_teacher(cache_dir=cache), queries, [{"skip": True}, {"cant_tell": True}, {"choice": "left"}])
    assert [r.cached for r in human_teacher(cache_dir=cache).answer(queries)] == [True] * 3  # asks nothing

    reasking = human_teacher(cache_dir=cache, reask_skipped=True)
    skipped, cant_tell, left = label_by_http(reasking, queries, [{"ranking": [2, 3, 1]}])  # only q0 is shown
    assert not skipped.cached and skipped.raw == "2 > 3 > 1"
    assert cant_tell.cached and cant_tell.abstained and cant_tell.reason == "cant_tell"
    assert left.cached and left.answered
    assert reasking.session.snapshot()["earlier"] == 2
    assert [r.cached for r in human_teacher(cache_dir=cache, reask_skipped=True).answer(queries)] == [True] * 3
