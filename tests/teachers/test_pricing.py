"""Price table, request cost and the dry-run token estimate."""

import json
import logging

import pytest

from rankrl.errors import ConfigError
from rankrl.teachers.pricing import (
    cost,
    estimate_request_tokens,
    image_tokens,
    is_placeholder,
    load_prices,
    lookup,
)


def test_builtin_table_has_the_paper_model_as_a_placeholder():
    prices = load_prices()
    assert "gpt-5.6-luna" in prices and is_placeholder("gpt-5.6-luna", prices)
    assert not is_placeholder("gpt-4o", prices)
    assert {"input", "output"} <= set(prices["gpt-4o-mini"])


def test_cost_is_linear_in_tokens_and_uses_per_million_prices():
    prices = {"m": {"input": 2.0, "output": 8.0}}
    assert cost("m", 1_000_000, 0, prices) == pytest.approx(2.0)
    assert cost("m", 0, 500_000, prices) == pytest.approx(4.0)
    assert cost("m", 1234, 56, prices) == pytest.approx((1234 * 2.0 + 56 * 8.0) / 1e6)


def test_longest_prefix_matches_dated_model_names():
    prices = {"gpt-4o": {"input": 1.0, "output": 1.0}, "gpt-4o-mini": {"input": 0.1, "output": 0.2}}
    assert lookup("gpt-4o-mini-2024-07-18", prices) == prices["gpt-4o-mini"]
    assert lookup("gpt-4o-2024-08-06", prices) == prices["gpt-4o"]
    assert lookup("llama-3", prices) is None


def test_unknown_model_costs_zero_and_warns(caplog):
    with caplog.at_level(logging.WARNING):
        assert cost("some-local-model-xyz", 1000, 1000, {}) == 0.0
    assert "some-local-model-xyz" in caplog.text


def test_user_price_file_overrides_builtin(tmp_path):
    f = tmp_path / "prices.json"
    f.write_text(
        json.dumps({"models": {"gpt-5.6-luna": {"input": 3.0, "output": 9.0}, "mine": {"input": 0, "output": 0}}})
    )
    prices = load_prices(f)
    assert prices["gpt-5.6-luna"] == {"input": 3.0, "output": 9.0}
    assert not is_placeholder("gpt-5.6-luna", prices)
    assert "gpt-4o" in prices and "mine" in prices
    flat = tmp_path / "flat.json"
    flat.write_text(json.dumps({"x": {"input": 1, "output": 2}}))
    assert load_prices(flat)["x"] == {"input": 1.0, "output": 2.0}


@pytest.mark.parametrize(
    "content",
    ['{"models": {"m": {"input": -1, "output": 1}}}', '{"models": {"m": {"input": 1}}}', "not json", "[1, 2]"],
)
def test_bad_price_files_are_rejected(tmp_path, content):
    f = tmp_path / "bad.json"
    f.write_text(content)
    with pytest.raises(ConfigError, match="prices_file"):
        load_prices(f)


def test_image_token_estimates():
    assert image_tokens(300, "low") == 85
    assert image_tokens(300, "high") == 85 + 170  # one 512-px tile
    assert image_tokens(1024, "high") == 85 + 170 * 4  # 1024 -> 768 short side -> 2x2 tiles
    assert image_tokens(300, "original") == 100  # 10 x 10 patches of 32 px
    with pytest.raises(ConfigError, match="image_detail"):
        image_tokens(300, "ultra")


def test_request_estimates_scale_with_k_and_calls():
    r3 = estimate_request_tokens("rank", 3, 300, "original")
    r5 = estimate_request_tokens("rank", 5, 300, "original")
    per_image = image_tokens(300, "original")
    assert r5[0] - r3[0] >= 2 * per_image
    assert r5[1] > r3[1]
    pair = estimate_request_tokens("pair", 2, 300, "original")
    rlvlmf = estimate_request_tokens("rlvlmf", 2, 300, "original")
    assert rlvlmf[0] > pair[0] and rlvlmf[1] > pair[1]  # two calls, a long analysis
    assert estimate_request_tokens("rank", 4, 300, "low")[0] < estimate_request_tokens("rank", 4, 300, "high")[0]
    with pytest.raises(ConfigError, match="kind"):
        estimate_request_tokens("triple", 3, 300, "low")
