"""VLM teacher against a real local OpenAI-compatible server: requests, answers, accounting, cache, caps."""

import base64

import pytest

from fake_server import grey_query
from rankrl.config import TeacherConfig
from rankrl.errors import ConfigError
from rankrl.teachers import VLMTeacher, make_teacher
from rankrl.teachers.audit import true_ranking
from rankrl.teachers.pricing import cost

PRICES = {"gpt-4o": {"input": 2.0, "output": 10.0}}


def spread(i, k):
    """Distinct progress values in a query-dependent order."""
    vals = [round(0.05 + 0.9 * j / (k - 1), 3) for j in range(k)]
    return vals[i % k :] + vals[: i % k]


def test_rankings_are_mapped_back_from_the_shown_order(server, vlm_config):
    teacher = VLMTeacher(vlm_config(), "drawer-open", seed=0, prices=PRICES)
    queries = [grey_query(f"q{i}", spread(i, 4)) for i in range(8)]
    results = teacher.answer(queries)
    for query, result in zip(queries, results):
        assert result.ranking == true_ranking(query.progress)
        assert sorted(result.shown_order) == [0, 1, 2, 3]
        assert result.audit["kendall_tau"] == 1.0 and result.requests == 1
    assert len({tuple(r.shown_order) for r in results}) > 1  # the order really is shuffled
    again = VLMTeacher(vlm_config(), "drawer-open", seed=0, prices=PRICES).answer(queries)
    assert [r.shown_order for r in again] == [r.shown_order for r in results]  # and recorded/seeded
    teacher.close()


def test_request_format(server, vlm_config):
    cfg = vlm_config(image_detail="original", temperature=0.0, max_output_tokens=64)
    teacher = VLMTeacher(cfg, "drawer-open", seed=0)
    query = grey_query("q", [0.2, 0.8, 0.5])
    teacher.answer([query])
    (rec,) = server.records
    assert rec["path"] == "/v1/chat/completions" and rec["model"] == "gpt-4o" and rec["n_images"] == 3
    assert rec["authorization"] == "Bearer test-key"
    assert "reasoning_effort" not in rec["params"]  # unset -> not sent
    assert rec["body"]["temperature"] == 0.0 and rec["body"]["max_tokens"] == 64
    schema = rec["body"]["response_format"]
    assert schema["type"] == "json_schema" and schema["json_schema"]["schema"]["required"] == ["ranking"]
    body = teacher._rank_body(query, [0, 1, 2], structured=True)
    parts = body["messages"][0]["content"]
    assert parts[0]["text"].startswith("The goal is to open the drawer")
    assert [p["text"] for p in parts if p["type"] == "text"][1:] == ["Image 1:", "Image 2:", "Image 3:"]
    image = [p for p in parts if p["type"] == "image_url"][0]["image_url"]
    assert image["detail"] == "original" and image["url"].startswith("data:image/jpeg;base64,")
    assert base64.b64decode(image["url"].split(",", 1)[1]) == query.jpegs[0]

    server.reset()
    VLMTeacher(vlm_config(reasoning_effort="none"), "drawer-open", seed=0).answer([query])
    assert server.records[0]["body"]["reasoning_effort"] == "none"  # set -> sent as given


def test_pair_queries(server, vlm_config):
    teacher = VLMTeacher(vlm_config(), "door-close", seed=0)
    results = teacher.answer(
        [grey_query(f"p{i}", [0.1 + 0.1 * i, 0.9 - 0.1 * i], "pair", "door-close") for i in range(4)]
    )
    assert [r.ranking for r in results] == [[1, 0], [1, 0], [1, 0], [1, 0]]
    assert all(rec["n_images"] == 2 for rec in server.records)


def test_rlvlmf_uses_two_calls_and_drops_no_preference(server, vlm_config):
    teacher = VLMTeacher(vlm_config(workers=1), "button-press", seed=0)
    clear = grey_query("r0", [0.8, 0.2], "rlvlmf", "button-press")
    unsure = grey_query("r1", [0.3, 0.6], "rlvlmf", "button-press")
    server.inject(unsure.jpegs, "equal")
    r_clear, r_unsure = teacher.answer([clear, unsure])
    assert r_clear.ranking == [0, 1] and r_clear.requests == 2
    assert r_unsure.abstained and r_unsure.reason == "no_preference" and r_unsure.ranking is None
    assert [rec["n_images"] for rec in server.records] == [2, 0, 2, 0]  # analysis with images, label text-only
    assert not any(rec["response_format"] for rec in server.records)
    c = teacher.counters()
    assert c["teacher_requests"] == 4 and c["abstained_queries"] == 1 and c["answered_queries"] == 1


def test_tokens_and_cost_come_from_usage(server, vlm_config):
    teacher = VLMTeacher(vlm_config(), "drawer-open", seed=0, prices=PRICES)
    results = teacher.answer([grey_query(f"q{i}", spread(i, 3)) for i in range(5)])
    c = teacher.counters()
    assert c["input_tokens"] == server.prompt_tokens == 5 * (50 + 300)
    assert c["output_tokens"] == server.completion_tokens
    assert c["estimated_cost"] == pytest.approx(cost("gpt-4o", server.prompt_tokens, server.completion_tokens, PRICES))
    assert sum(r.cost for r in results) == pytest.approx(c["estimated_cost"])
    assert all(r.latency_s > 0 for r in results)


def test_rejected_schema_falls_back_to_free_text(server, vlm_config):
    teacher = VLMTeacher(vlm_config(workers=1), "drawer-open", seed=0)
    first, second = grey_query("a", [0.1, 0.9, 0.5]), grey_query("b", [0.7, 0.3, 0.2])
    server.default_fault = "reject_schema"
    results = teacher.answer([first, second])
    assert [r.ranking for r in results] == [[1, 2, 0], [0, 1, 2]]
    assert [rec["response_format"] for rec in server.records] == [True, False, False]
    c = teacher.counters()
    assert c["schema_rejections"] == 1 and not c["structured_output"] and c["retries"] == 0
    assert c["teacher_requests"] == 2  # the rejected attempt returned no completion
    free_text = teacher._rank_body(first, [0, 1, 2], structured=False)["messages"][0]["content"][-1]["text"]
    assert "Ranking:" in free_text and "3 image numbers" in free_text


def test_structured_output_off_asks_for_free_text(server, vlm_config):
    teacher = VLMTeacher(vlm_config(structured_output=False), "drawer-open", seed=0)
    (r,) = teacher.answer([grey_query("a", [0.1, 0.9, 0.5])])
    assert r.ranking == [1, 2, 0] and "Ranking:" in r.raw
    assert not server.records[0]["response_format"]


def test_cache_means_a_repeated_run_never_pays_twice(server, vlm_config, tmp_path):
    cfg = vlm_config(cache=True)
    queries = [grey_query(f"q{i}", spread(i, 4)) for i in range(4)]
    queries.append(grey_query("r", [0.9, 0.1], "rlvlmf"))
    first = make_teacher(cfg, "drawer-open", seed=0, run_dir=tmp_path)
    r1 = first.answer(queries)
    first.close()
    sent = server.request_count
    assert sent == 6 and (tmp_path / "teacher_cache").is_dir()
    second = make_teacher(cfg, "drawer-open", seed=0, run_dir=tmp_path)
    r2 = second.answer(queries)
    assert server.request_count == sent  # nothing new reached the server
    assert [r.ranking for r in r2] == [r.ranking for r in r1]
    # a cached answer keeps the usage it was paid with once, so the books of a resumed
    # run equal an uninterrupted run's; nothing was sent again
    assert all(r.cached for r in r2)
    assert [(r.requests, r.input_tokens, r.output_tokens) for r in r2] == [
        (r.requests, r.input_tokens, r.output_tokens) for r in r1
    ]
    c = second.counters()
    assert c["cached_queries"] == 5 and c["teacher_requests"] == 6 and c["cache_hits"] == 6
    make_teacher(cfg, "drawer-open", seed=1, run_dir=tmp_path).answer(queries[:4])
    assert server.request_count > sent  # another shown order is another request


def test_request_cap_with_concurrent_workers(server, vlm_config):
    teacher = VLMTeacher(vlm_config(workers=5, max_requests=2), "drawer-open", seed=0)
    assert not teacher.budget_exhausted
    results = teacher.answer([grey_query(f"q{i}", spread(i, 3)) for i in range(5)])
    assert server.request_count == 2
    assert sum(r.answered for r in results) == 2
    assert [r.reason for r in results].count("budget") == 3 and all(r.abstained for r in results if r.reason)
    assert teacher.budget_exhausted and teacher.counters()["budget_exhausted"]
    assert teacher.answer([grey_query("late", [0.1, 0.2])])[0].reason == "budget"
    assert server.request_count == 2


def test_cost_cap(server, vlm_config):
    prices = {"gpt-4o": {"input": 1000.0, "output": 0.0}}  # 350 input tokens -> $0.35 per query
    teacher = VLMTeacher(vlm_config(workers=1, max_cost=0.5), "drawer-open", seed=0, prices=prices)
    results = teacher.answer([grey_query(f"q{i}", spread(i, 3)) for i in range(4)])
    assert [r.reason for r in results] == [None, None, "budget", "budget"]
    assert teacher.counters()["estimated_cost"] == pytest.approx(0.7)
    resumed = VLMTeacher(vlm_config(workers=1, max_cost=0.5), "drawer-open", seed=0, prices=prices)
    resumed.load_state_dict(teacher.state_dict())
    assert resumed.budget_exhausted and resumed.counters()["estimated_cost"] == pytest.approx(0.7)


def test_api_key_handling(server, monkeypatch):
    monkeypatch.delenv("RANKRL_NO_SUCH_KEY", raising=False)
    with pytest.raises(ConfigError, match="RANKRL_NO_SUCH_KEY"):
        VLMTeacher(TeacherConfig(kind="openai", api_key_env="RANKRL_NO_SUCH_KEY"), "drawer-open", seed=0)
    local = TeacherConfig(kind="openai", base_url=server.base_url, api_key_env="RANKRL_NO_SUCH_KEY", model="local")
    (r,) = VLMTeacher(local, "drawer-open", seed=0).answer([grey_query("q", [0.3, 0.1])])
    assert r.ranking == [0, 1]


def test_non_jpeg_images_are_refused(server, vlm_config):
    from rankrl.teachers import Query

    bad = Query("png", "pair", [b"\x89PNG....", b"\x89PNG...."], [0, 1], None, "drawer-open")
    with pytest.raises(ValueError, match="JPEG"):
        VLMTeacher(vlm_config(), "drawer-open", seed=0).answer([bad])
