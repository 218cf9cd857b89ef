"""Reading a VLM's reply: a ranking of K images, or RL-VLM-F's 0 / 1 / -1 label.

Rankings use the image numbers the VLM saw (1..K).  :func:`parse_ranking`
tries, in this order, and takes the first that yields a candidate:

1. JSON: the whole reply, then each fenced code block, then each flat ``{...}``
   object in the text.  An object's ``ranking`` (or ``order``, ``rank``,
   ``ranked``, ``answer``, ``result``) may hold numbers or strings like
   ``"Image 2"``; a bare JSON list counts too.
2. A sequence of image numbers joined by ``>``, ``,``, ``;``, arrows, ``then``
   or ``followed by`` (``2 > 1 > 3``, ``[2, 1, 3]``, ``Image 2, Image 1,
   Image 3``), or an ordinal list (``1. Image 2`` / ``2. Image 1`` / ...).
   A sequence on a line that names it (``ranking``, ``order``, ``final``,
   ``answer``, ``best to worst``) wins; otherwise the last sequence of length
   K wins, because a ranking usually follows the reasoning; otherwise the last
   sequence of any length (which then fails validation).

The candidate must be a permutation of 1..K, or the reply is rejected as
``invalid_permutation``.  A reply with no candidate is ``refusal`` when it
reads like one, ``empty`` when blank and ``unparseable`` otherwise.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any, Optional

_RANK_KEYS = ("ranking", "order", "rank", "ranked", "answer", "result", "final_ranking")
_LABEL_KEYS = ("label", "preference", "answer", "choice", "result")
_FENCE = re.compile(r"```[a-zA-Z0-9_-]*\s*\n?(.*?)```", re.DOTALL)
_FLAT_OBJECT = re.compile(r"\{[^{}]*\}", re.DOTALL)
_NUM = r"(?:image|img|frame|picture)?\s*#?\s*(?<![\d.])(\d{1,3})(?![\d]|\.\d)"
_SEP = r"\s*(?:>>?|≻|->|→|=>|,\s*then|,|;|\bthen\b|\bfollowed by\b)\s*"
_SEQUENCE = re.compile(_NUM + r"(?:" + _SEP + _NUM + r")+", re.IGNORECASE)
_NUMBER = re.compile(_NUM, re.IGNORECASE)
_ORDINAL_LINE = re.compile(
    r"^\s*(?:rank\s*)?(\d{1,2})\s*[.):]\s*(?:the\s+)?(?:image|img|frame|picture)\s*#?\s*(\d{1,3})\b",
    re.IGNORECASE | re.MULTILINE,
)
_LABELLED = re.compile(r"ranking|order|final|answer|best\s*(?:to|->|→)\s*worst", re.IGNORECASE)
_REFUSAL = re.compile(
    r"\b(?:i(?:'m| am) sorry|i can(?:no|')t|i cannot|i'm unable|i am unable|unable to (?:help|assist|comply)|"
    r"can't assist|cannot assist|can't help|cannot help)\b",
    re.IGNORECASE,
)


@dataclass(frozen=True)
class ParsedRanking:
    """``ranking``: 0-based shown positions, best first (None when rejected); ``reason`` when rejected."""

    ranking: Optional[list[int]]
    reason: Optional[str]
    candidate: Optional[list[int]] = None


def _clean(text: str) -> str:
    return text.replace("**", "").replace("__", "").replace("`", "")


def _numbers_from(value: Any) -> Optional[list[int]]:
    """Integers from a JSON value: [2, 1, 3], ["Image 2", "Image 1"], "2 > 1 > 3"."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return [value]
    if isinstance(value, float) and value.is_integer():
        return [int(value)]
    if isinstance(value, str):
        found = [int(m.group(1)) for m in _NUMBER.finditer(value)]
        return found or None
    if isinstance(value, list):
        out: list[int] = []
        for item in value:
            nums = _numbers_from(item)
            if nums is None or len(nums) != 1:
                return None
            out.extend(nums)
        return out or None
    return None


def _from_json_value(data: Any) -> Optional[list[int]]:
    if isinstance(data, list):
        return _numbers_from(data)
    if isinstance(data, dict):
        lowered = {str(k).lower(): v for k, v in data.items()}
        for key in _RANK_KEYS:
            if key in lowered:
                return _numbers_from(lowered[key])
    return None


def _json_candidate(text: str) -> Optional[list[int]]:
    pieces = [text.strip()] + [m.group(1).strip() for m in _FENCE.finditer(text)]
    pieces += [m.group(0) for m in _FLAT_OBJECT.finditer(text)]
    for piece in pieces:
        if not piece or piece[0] not in "[{":
            continue
        try:
            data = json.loads(piece)
        except ValueError:
            continue
        found = _from_json_value(data)
        if found is not None:
            return found
    return None


def _text_candidates(text: str) -> list[tuple[int, bool, list[int]]]:
    """(end position, labelled?, numbers) for each sequence in the text."""
    found: list[tuple[int, bool, list[int]]] = []
    for m in _SEQUENCE.finditer(text):
        nums = [int(n) for n in _NUMBER.findall(m.group(0))]
        prefix = text[text.rfind("\n", 0, m.start()) + 1 : m.start()]
        labelled = bool(_LABELLED.search(prefix))
        found.append((m.end(), labelled, nums))
    ordinals = list(_ORDINAL_LINE.finditer(text))
    if len(ordinals) >= 2:
        # consecutive "1. Image a", "2. Image b", ... lines form one ranking
        run: list[re.Match[str]] = []
        for m in ordinals:
            if int(m.group(1)) == len(run) + 1:
                run.append(m)
            elif int(m.group(1)) == 1:
                run = [m]
        if len(run) >= 2:
            found.append((run[-1].end(), False, [int(m.group(2)) for m in run]))
    return found


def _choose(cands: list[tuple[int, bool, list[int]]], k: int) -> Optional[list[int]]:
    if not cands:
        return None
    labelled = [c for c in cands if c[1] and len(c[2]) >= 2]
    if labelled:
        return max(labelled, key=lambda c: c[0])[2]
    full = [c for c in cands if len(c[2]) == k]
    if full:
        return max(full, key=lambda c: c[0])[2]
    return max(cands, key=lambda c: c[0])[2]


def _validate(candidate: list[int], k: int) -> ParsedRanking:
    if sorted(candidate) == list(range(1, k + 1)):
        return ParsedRanking([n - 1 for n in candidate], None, candidate)
    return ParsedRanking(None, "invalid_permutation", candidate)


def looks_like_refusal(text: str) -> bool:
    return bool(_REFUSAL.search(text))


def parse_ranking(text: Optional[str], k: int) -> ParsedRanking:
    """The ranking in a reply about ``k`` images (see the module docstring for the rules)."""
    if k < 2:
        raise ValueError(f"k must be at least 2, got {k}")
    if text is None or not text.strip():
        return ParsedRanking(None, "empty")
    cleaned = _clean(text)
    candidate = _json_candidate(cleaned)
    if candidate is None:
        candidate = _choose(_text_candidates(cleaned), k)
    if candidate is None:
        return ParsedRanking(None, "refusal" if looks_like_refusal(cleaned) else "unparseable")
    return _validate(candidate, k)


_LABEL_TOKEN = re.compile(r"(?<![\w.\-])(-1|0|1)(?!\w|\.\d)")
_IMAGE_BETTER = re.compile(
    r"\bimage\s*#?\s*([12])\s+(?:is|looks|seems)\s+(?:clearly\s+)?(?:better|best|preferred)", re.I
)
_IMAGE_MENTION = re.compile(r"\b(?:image|img|frame)\s*#?\s*\d+", re.IGNORECASE)


def parse_preference(text: Optional[str]) -> tuple[Optional[int], Optional[str]]:
    """RL-VLM-F's label: 0 (image 1 better), 1 (image 2 better), -1 (no preference).

    Returns ``(label, None)`` or ``(None, reason)``.  JSON (``{"label": 1}``)
    wins; then a line holding only the label (the last such line); otherwise
    the reply must contain exactly one distinct label token once image
    mentions ("Image 1") are removed; failing that, a sentence "Image N is
    better" naming one image.
    """
    if text is None or not text.strip():
        return None, "empty"
    cleaned = _clean(text)
    for piece in [cleaned.strip()] + [m.group(1).strip() for m in _FENCE.finditer(cleaned)]:
        if piece.startswith("{"):
            try:
                data = json.loads(piece)
            except ValueError:
                continue
            if isinstance(data, dict):
                lowered = {str(key).lower(): v for key, v in data.items()}
                for key in _LABEL_KEYS:
                    value = lowered.get(key)
                    if (
                        isinstance(value, (int, str))
                        and not isinstance(value, bool)
                        and str(value).strip() in ("-1", "0", "1")
                    ):
                        return int(str(value).strip()), None
    stripped_lines = [ln.strip().strip(".:*#>\"' ").strip() for ln in cleaned.splitlines()]
    exact = [ln for ln in stripped_lines if ln in ("-1", "0", "1")]
    if exact:
        return int(exact[-1]), None
    tokens = {m.group(1) for m in _LABEL_TOKEN.finditer(_IMAGE_MENTION.sub(" ", cleaned))}
    if len(tokens) == 1:
        return int(tokens.pop()), None
    if not tokens:
        better = {m.group(1) for m in _IMAGE_BETTER.finditer(cleaned)}
        if len(better) == 1:
            return int(better.pop()) - 1, None
        return None, "refusal" if looks_like_refusal(cleaned) else "unparseable"
    return None, "unparseable"
