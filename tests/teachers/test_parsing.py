"""Parsing VLM replies: a table of realistic answers, each mapped to its ranking or its rejection."""

import pytest

from rankrl.teachers.parsing import parse_preference, parse_ranking

# (reply, K, expected image numbers best -> worst, or the rejection reason)
RANKING_TABLE = [
    ("2 > 1 > 3", 3, [2, 1, 3]),
    ("[2, 1, 3]", 3, [2, 1, 3]),
    ("Image 2, Image 1, Image 3", 3, [2, 1, 3]),
    ('{"ranking": [3, 1, 2]}', 3, [3, 1, 2]),
    ('```json\n{"ranking": [3, 1, 2]}\n```', 3, [3, 1, 2]),
    ('```\n{\n  "ranking": [4, 2, 1, 3]\n}\n```', 4, [4, 2, 1, 3]),
    ('Here is my answer:\n```json\n{"order": ["Image 2", "Image 1"]}\n```', 2, [2, 1]),
    ("[4,3,2,1]", 4, [4, 3, 2, 1]),
    (
        "Image 1 shows the drawer slightly open. Image 3 shows it closed. Image 2 shows it fully open.\n\n"
        "Ranking: 2 > 1 > 3",
        3,
        [2, 1, 3],
    ),
    (
        "Looking at images 1, 2 and 3, the drawer in image 2 is pulled out farthest, then image 1.\n"
        "So from best to worst: Image 2 > Image 1 > Image 3.",
        3,
        [2, 1, 3],
    ),
    ("**Final ranking:** Image 3 > Image 1 > Image 2", 3, [3, 1, 2]),
    ("Final answer: 3, 1, 2\nNote: images 1, 2 are close.", 3, [3, 1, 2]),
    ("1. Image 4\n2. Image 2\n3. Image 1\n4. Image 3", 4, [4, 2, 1, 3]),
    ("Best to worst: 2 → 3 → 1", 3, [2, 3, 1]),
    ("Image 3, then Image 1, then Image 2", 3, [3, 1, 2]),
    ("The progress values look like 0.5, 0.3 and 0.1.\nRanking: 1 > 2 > 3", 3, [1, 2, 3]),
    ("Ranking: 2 > 2 > 1", 3, "invalid_permutation"),
    ("[1, 2, 3, 4]", 3, "invalid_permutation"),
    ("Ranking: 0 > 1 > 2", 3, "invalid_permutation"),
    ('{"ranking": [2, 1', 3, "invalid_permutation"),
    ("Ranking: 5 > 1 > 2", 3, "invalid_permutation"),
    ("I'm sorry, but I can't help with that.", 3, "refusal"),
    ("I cannot assist with ranking these images.", 4, "refusal"),
    ("The drawer is open in all of them.", 3, "unparseable"),
    ("", 3, "empty"),
    (None, 3, "empty"),
]


@pytest.mark.parametrize("reply,k,expected", RANKING_TABLE)
def test_ranking_table(reply, k, expected):
    parsed = parse_ranking(reply, k)
    if isinstance(expected, str):
        assert parsed.ranking is None and parsed.reason == expected
    else:
        assert parsed.reason is None
        assert parsed.ranking == [n - 1 for n in expected]  # 0-based shown positions


def test_k_below_two_is_an_error():
    with pytest.raises(ValueError, match="at least 2"):
        parse_ranking("1", 1)


PREFERENCE_TABLE = [
    ("0", 0),
    ("1", 1),
    ("-1", -1),
    ("1\n", 1),
    ("**0**", 0),
    ("```\n1\n```", 1),
    ('{"label": 1}', 1),
    ("Image 2 is better overall.\n1", 1),
    ("Image 1 is better.\n0", 0),
    ("The answer is -1.", -1),
    ("Image 2 is better", 1),
    ("Image 1 is clearly better than Image 2.", 0),
    ("0 or 1", "unparseable"),
    ("Both are equally good.", "unparseable"),
    ("I cannot decide on that.", "refusal"),
    ("", "empty"),
]


@pytest.mark.parametrize("reply,expected", PREFERENCE_TABLE)
def test_preference_table(reply, expected):
    label, reason = parse_preference(reply)
    if isinstance(expected, str):
        assert label is None and reason == expected
    else:
        assert reason is None and label == expected
