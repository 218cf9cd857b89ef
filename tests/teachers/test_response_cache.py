"""The persistent response cache and its key."""

import copy

from rankrl.teachers.cache import ResponseCache, request_key


def _body(images=("data:image/jpeg;base64,AAAA", "data:image/jpeg;base64,BBBB"), model="m", text="rank"):
    content = [{"type": "text", "text": text}]
    content += [{"type": "image_url", "image_url": {"url": u, "detail": "original"}} for u in images]
    return {"model": model, "messages": [{"role": "user", "content": content}], "temperature": 0.0}


def test_key_depends_on_what_is_sent():
    base = request_key(_body())
    assert request_key(copy.deepcopy(_body())) == base
    reordered = {k: v for k, v in reversed(list(_body().items()))}
    assert request_key(reordered) == base  # dict order does not matter
    assert request_key(_body(images=("data:image/jpeg;base64,BBBB", "data:image/jpeg;base64,AAAA"))) != base
    assert request_key(_body(images=("data:image/jpeg;base64,AAAA", "data:image/jpeg;base64,CCCC"))) != base
    assert request_key(_body(model="n")) != base
    assert request_key(_body(text="rank!")) != base
    other = _body()
    other["temperature"] = 1.0
    assert request_key(other) != base


def test_put_get_round_trip_and_corrupt_entries(tmp_path):
    cache = ResponseCache(tmp_path / "c")
    key = request_key(_body())
    assert cache.get(key) is None
    cache.put(key, {"content": "2 > 1"})
    assert ResponseCache(tmp_path / "c").get(key) == {"content": "2 > 1"}  # persists across instances
    assert len(cache) == 1 and cache.hits == 0 and cache.misses == 1
    path = next((tmp_path / "c").glob("*/*.json"))
    assert "AAAA" not in path.read_text() and "AAAA" not in path.name
    path.write_text("{not json")
    assert cache.get(key) is None


def test_disabled_cache_stores_nothing(tmp_path):
    cache = ResponseCache(None)
    cache.put("k", {"content": "x"})
    assert not cache.enabled and cache.get("k") is None and len(cache) == 0
