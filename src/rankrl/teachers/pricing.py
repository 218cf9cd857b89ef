"""Price table, cost of a request, and the token estimate a sweep's ``--dry-run`` uses.

Prices are USD per million input and output tokens.  The built-in table
(``rankrl/data/prices.json``) is merged with a user file of the same format
(``{"models": {name: {"input": x, "output": y}}}`` or just ``{name: {...}}``),
whose entries win.  A model is found by exact name, then by the longest
listed prefix (``gpt-4o-2024-08-06`` uses ``gpt-4o``).  Unknown models cost 0
and log one warning, so a spend cap in dollars cannot trigger for them.

Image-token estimate (per image of ``image_size`` x ``image_size`` pixels):

* ``low``: 85 tokens.
* ``high`` / ``auto``: the tile rule of GPT-4o-class models: fit into 2048 x 2048,
  shrink (never enlarge) so the short side is at most 768, then
  85 + 170 per 512-pixel tile (300 px: 1 tile, 255 tokens).
* ``original``: one token per 32 x 32 patch of the image as sent,
  ``ceil(w/32) * ceil(h/32)`` (300 px: 100 tokens).

These are estimates for planning; the real counts come from each response's
``usage`` field and are what the run records.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path
from typing import Any, Optional

from rankrl.errors import ConfigError, parse_error_line
from rankrl.methods import query_kind

log = logging.getLogger(__name__)

Prices = dict[str, dict[str, float]]
BUILTIN_PRICES = Path(__file__).resolve().parent.parent / "data" / "prices.json"

# Output tokens assumed per call (structured JSON ranking, RL-VLM-F analysis, label).
RANK_OUTPUT_BASE = 6
RANK_OUTPUT_PER_IMAGE = 2
ANALYSIS_OUTPUT_TOKENS = 300
LABEL_OUTPUT_TOKENS = 2
MESSAGE_OVERHEAD_TOKENS = 10
IMAGE_LABEL_TOKENS = 4
CHARS_PER_TOKEN = 4

_warned: set[str] = set()


def _entries(data: Any, source: str) -> Prices:
    table = data.get("models", data) if isinstance(data, dict) else None
    if not isinstance(table, dict):
        raise ConfigError("teacher.prices_file", source, 'a JSON object {"models": {name: {"input": x, "output": y}}}')
    out: Prices = {}
    for name, entry in table.items():
        if name.startswith("_"):
            continue
        ok = isinstance(entry, dict) and all(
            isinstance(entry.get(f), (int, float)) and not isinstance(entry.get(f), bool) and entry[f] >= 0
            for f in ("input", "output")
        )
        if not ok:
            raise ConfigError(
                f"teacher.prices_file[{name}]", entry, '{"input": usd_per_M >= 0, "output": usd_per_M >= 0}'
            )
        out[name] = {"input": float(entry["input"]), "output": float(entry["output"])}
        if entry.get("placeholder"):
            out[name]["placeholder"] = 1.0
    return out


def load_prices(path: Optional[str | Path] = None) -> Prices:
    """The built-in price table, updated with the entries of ``path`` (when given)."""
    builtin = json.loads(BUILTIN_PRICES.read_text())
    prices = _entries(builtin, "rankrl/data/prices.json")
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise ConfigError("teacher.prices_file", str(path), "an existing JSON price file")
        try:
            user = json.loads(p.read_text())
        except ValueError as exc:
            raise ConfigError("teacher.prices_file", str(path), f"valid JSON ({parse_error_line(exc)})") from None
        prices.update(_entries(user, str(path)))
    return prices


def lookup(model: str, prices: Prices) -> Optional[dict[str, float]]:
    """The price entry of ``model``: exact name, else the longest listed prefix, else None."""
    if model in prices:
        return prices[model]
    prefixes = [name for name in prices if model.startswith(name)]
    return prices[max(prefixes, key=len)] if prefixes else None


def cost(model: str, input_tokens: int, output_tokens: int, prices: Prices) -> float:
    """Estimated USD cost of ``input_tokens`` and ``output_tokens`` with ``model``.

    Args:
        model: the model's name, looked up in ``prices``.
        input_tokens: tokens sent.
        output_tokens: tokens received.
        prices: the price table (:func:`load_prices`).
    """
    entry = lookup(model, prices)
    if entry is None:
        if model not in _warned:
            _warned.add(model)
            log.warning("no price for model %r: its cost counts as 0 (add it to a prices_file)", model)
        return 0.0
    return (input_tokens * entry["input"] + output_tokens * entry["output"]) / 1e6


def is_placeholder(model: str, prices: Prices) -> bool:
    entry = lookup(model, prices)
    return bool(entry and entry.get("placeholder"))


def image_tokens(image_size: int, detail: str) -> int:
    """Estimated input tokens of one square image (see the module docstring)."""
    if detail == "low":
        return 85
    if detail in ("high", "auto"):
        side = float(min(image_size, 2048))
        side = min(side, 768.0)
        tiles = math.ceil(side / 512) ** 2
        return 85 + 170 * tiles
    if detail == "original":
        return math.ceil(image_size / 32) ** 2
    raise ConfigError("teacher.image_detail", detail, "one of ['original', 'high', 'low', 'auto']")


def _text_tokens(text: str) -> int:
    return math.ceil(len(text) / CHARS_PER_TOKEN)


def call_tokens(kind: str, k: int, image_size: int, detail: str) -> list[tuple[int, int]]:
    """Estimated (input, output) tokens of each teacher call of one query of ``kind`` with ``k`` images.

    The text part uses the paper's longest task description (button press), so
    the estimate errs high.  RL-VLM-F's analysis call is followed by a text-only
    label call whose input holds the ~300-token analysis.

    Args:
        kind: the query kind.
        k: the run's K.
        image_size: the frames' side in pixels.
        detail: the image detail sent (``teacher.image_detail``).
    """
    from rankrl.teachers.prompts import PromptSet

    spec = query_kind(kind)
    n = spec.frames(k)
    prompts = PromptSet()
    per_image = image_tokens(image_size, detail) + IMAGE_LABEL_TOKENS
    if spec.analysis_first:
        analysis = _text_tokens(" ".join(prompts.analysis_parts("button-press"))) + MESSAGE_OVERHEAD_TOKENS
        selection = _text_tokens(prompts.selection_prompt("")) + MESSAGE_OVERHEAD_TOKENS + ANALYSIS_OUTPUT_TOKENS
        return [(analysis + n * per_image, ANALYSIS_OUTPUT_TOKENS), (selection, LABEL_OUTPUT_TOKENS)]
    text = _text_tokens(prompts.rank_prompt("button-press")) + MESSAGE_OVERHEAD_TOKENS
    return [(text + n * per_image, RANK_OUTPUT_BASE + RANK_OUTPUT_PER_IMAGE * n)]


def estimate_request_tokens(kind: str, k: int, image_size: int, detail: str) -> tuple[int, int]:
    """Estimated (input, output) tokens of one query of ``kind`` with ``k`` images, all its calls together.

    Args:
        kind: the query kind.
        k: the run's K.
        image_size: the frames' side in pixels.
        detail: the image detail sent (``teacher.image_detail``).
    """
    calls = call_tokens(kind, k, image_size, detail)
    return sum(i for i, _ in calls), sum(o for _, o in calls)
