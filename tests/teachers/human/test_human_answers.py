"""Submissions: every valid form maps to query positions; every malformed one names what is wrong."""

import pytest

from rankrl.teachers.human.answers import SubmissionError, parse_answer, seconds_on_screen

ORDER = [2, 0, 3, 1]  # frame j + 1 on the page is query position ORDER[j]


def test_a_ranking_in_page_numbers_maps_to_query_positions():
    answer = parse_answer({"query_id": "q", "ranking": [3, 1, 4, 2]}, "rank", ORDER)
    assert answer.ranking == [3, 2, 1, 0]
    assert answer.entered == "3 > 1 > 4 > 2" and not answer.abstained and not answer.tie


@pytest.mark.parametrize(
    ("ranking", "words"),
    [
        ([1, 1, 2, 3], "repeats frame 1"),
        ([1, 2, 3], "has 3 entries but the query has 4 frames"),
        ([1, 2, 3, 4, 1], "has 5 entries"),
        ([0, 1, 2, 3], "holds 0, but the frames are numbered 1 to 4"),
        ([1, 2, 3, 5], "holds 5"),
        (["1", 2, 3, 4], "must be a list of frame numbers"),
        ([True, 2, 3, 4], "must be a list of frame numbers"),
        ("1 > 2 > 3 > 4", "must be a list of frame numbers"),
    ],
)
def test_malformed_rankings_are_refused_with_a_clear_message(ranking, words):
    with pytest.raises(SubmissionError) as err:
        parse_answer({"query_id": "q7", "ranking": ranking}, "rank", ORDER)
    assert err.value.status == 400
    assert words in err.value.message and "q7" in err.value.message


def test_pair_choices_and_ties():
    left = parse_answer({"query_id": "p", "choice": "left"}, "pair", [1, 0])
    right = parse_answer({"query_id": "p", "choice": "right"}, "pair", [1, 0])
    equal = parse_answer({"query_id": "p", "choice": "equal"}, "pair", [1, 0])
    assert left.ranking == [1, 0] and right.ranking == [0, 1]
    assert equal.tie and equal.ranking == [0, 1] and equal.reason == "equal" and not equal.abstained


def test_rlvlmf_equal_is_no_preference():
    answer = parse_answer({"query_id": "r", "choice": "equal"}, "rlvlmf", [0, 1])
    assert answer.abstained and answer.ranking is None and answer.reason == "no_preference"


def test_skip_is_an_abstention():
    answer = parse_answer({"query_id": "q", "skip": True}, "rank", ORDER)
    assert answer.abstained and answer.reason == "skip" and answer.ranking is None and answer.outcome == "skipped"


@pytest.mark.parametrize("kind", ["rank", "pair", "rlvlmf"])
def test_cant_tell_is_an_abstention_kept_apart_from_skip(kind):
    answer = parse_answer({"query_id": "q", "cant_tell": True}, kind, ORDER if kind == "rank" else [0, 1])
    assert answer.abstained and answer.ranking is None and not answer.tie
    assert (answer.reason, answer.entered, answer.outcome) == ("cant_tell", "can't tell", "can't tell")


@pytest.mark.parametrize("value", [-1, float("nan"), float("inf"), "3", True, [2]])
def test_the_time_on_screen_is_a_number_of_seconds(value):
    assert seconds_on_screen({"query_id": "q", "seconds": 2.5}) == 2.5 and seconds_on_screen({"query_id": "q"}) is None
    with pytest.raises(SubmissionError) as err:
        seconds_on_screen({"query_id": "q", "seconds": value})
    assert err.value.status == 400 and "seconds must be a number >= 0" in err.value.message


@pytest.mark.parametrize(
    ("payload", "kind", "words"),
    [
        ({"query_id": "q", "choice": "left"}, "rank", "is a rank query: send 'ranking'"),
        ({"query_id": "q", "ranking": [1, 2]}, "pair", "is a pair query: send 'choice'"),
        ({"query_id": "q", "choice": "up"}, "pair", "choice must be one of ['left', 'right', 'equal']"),
        ({"query_id": "q"}, "rank", "send exactly one of 'ranking', 'skip' or 'cant_tell', got none"),
        ({"query_id": "q", "skip": True, "cant_tell": True}, "pair", "send exactly one of 'choice', 'skip' or"),
        ({"query_id": "q", "cant_tell": 1}, "rank", "cant_tell must be true"),
        ({"query_id": "q", "ranking": [1, 2, 3, 4], "skip": True}, "rank", "send exactly one"),
        ({"query_id": "q", "skip": "yes"}, "rank", "skip must be true"),
    ],
)
def test_wrong_fields_are_refused(payload, kind, words):
    order = ORDER if kind == "rank" else [0, 1]
    with pytest.raises(SubmissionError) as err:
        parse_answer(payload, kind, order)
    assert err.value.status == 400 and words in err.value.message
