"""The comparison with the paper: Welch's t-test of our seeds against the paper's, and which runs it takes."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import report_hand as hand

from rankrl.config import EnvConfig, EvalConfig, TrainConfig
from rankrl.report import protocol
from rankrl.report.paper import compare_with_paper, not_comparable
from rankrl.report.stats import welch_ttest

PAPER = pd.DataFrame({"task": ["drawer-open"] * 2, "key": ["oracle"] * 2, "final_success": [0.5, 0.7]})


def test_welch_ttest_by_hand():
    ours, theirs = [1.0, 0.9, 0.8], [0.85, 0.85, 0.80, 0.80, 1.00, 0.3]
    t, df, p = hand.welch_t(ours, theirs)
    test = welch_ttest(ours, theirs)
    assert (test.t, test.df, test.p) == pytest.approx((t, df, p))
    assert test.undefined == "" and test.mean_diff == pytest.approx(0.9 - hand.mean(theirs))
    assert not df.is_integer() and 2 < df < 7  # Welch's df, not the pooled test's n_a + n_b - 2 = 7
    swapped = welch_ttest(theirs, ours)
    assert swapped.t == pytest.approx(-t) and swapped.p == pytest.approx(p)


def test_one_constant_side_leaves_the_other_sides_variance():
    # our three seeds all at 100 %, the paper's five graded: SE = SEM of the paper's; df = 5 - 1
    paper = [0.85, 0.85, 0.80, 0.80, 1.00]
    test = welch_ttest([1.0, 1.0, 1.0], paper)
    assert test.df == pytest.approx(4.0)
    assert test.t == pytest.approx((1.0 - 0.86) / hand.sem(paper))
    assert test.p == pytest.approx(2 * hand.t_dist.sf(test.t, 4))


@pytest.mark.parametrize("ours, theirs, reason", [
    ([1.0, 1.0, 1.0], [1.0] * 5, "no variation on either side"),  # equal: t would be 0 / 0
    ([1.0, 1.0, 1.0], [0.9] * 5, "no variation on either side"),  # different: t would be infinite, p 0
    ([0.7], [0.5, 0.6], "fewer than 2 values on a side"),
])
def test_welch_ttest_is_undefined_where_the_data_cannot_carry_it(ours, theirs, reason):
    test = welch_ttest(ours, theirs)
    assert math.isnan(test.t) and math.isnan(test.df) and math.isnan(test.p)
    assert test.undefined == reason and test.mean_diff == pytest.approx(hand.mean(ours) - hand.mean(theirs))


def runs(final: list[float], **protocol_columns: list) -> pd.DataFrame:
    n = len(final)
    frame = pd.DataFrame({"task": ["drawer-open"] * n, "key": ["oracle"] * n, "label": ["Oracle"] * n,
                          "order": [0] * n, "final_success": final})
    for column in protocol.PROTOCOL_COLUMNS:
        frame[column] = protocol_columns.get(column, [pd.NA] * n)
    return frame


def paper_starts(n: int) -> dict[str, list]:
    return {column: [value] * n for column, value in protocol.paper_protocol().items()}


def test_comparison_rows_carry_welchs_test():
    (row,) = compare_with_paper(runs([1.0, 0.9, 0.8], **paper_starts(3)), PAPER).to_dict("records")
    t, df, p = hand.welch_t([1.0, 0.9, 0.8], [0.5, 0.7])
    assert row["difference"] == pytest.approx(0.3)
    assert (row["t"], row["df"], row["p"]) == pytest.approx((t, df, p))
    assert row["p_holm"] == pytest.approx(p)  # a family of one
    assert (row["ours_n"], row["paper_n"], row["undefined"]) == (3, 2, "")


def test_holm_adjusts_over_the_defined_tests_only():
    ours = runs([1.0, 0.9, 0.8] + [1.0, 1.0] + [0.2, 0.4], **paper_starts(7))
    ours.loc[3:4, "task"], ours.loc[5:, "task"] = "door-close", "button-press"
    paper = pd.DataFrame({"task": ["drawer-open"] * 2 + ["door-close"] * 2 + ["button-press"] * 3,
                          "key": ["oracle"] * 7, "final_success": [0.5, 0.7, 1.0, 1.0, 0.9, 0.7, 0.8]})
    table = compare_with_paper(ours, paper).set_index("task")
    assert table.loc["door-close", "undefined"] == "no variation on either side"
    assert math.isnan(table.loc["door-close", "p_holm"])
    p = [hand.welch_t([1.0, 0.9, 0.8], [0.5, 0.7])[2], hand.welch_t([0.2, 0.4], [0.9, 0.7, 0.8])[2]]
    np.testing.assert_allclose(table.loc[["drawer-open", "button-press"], "p_holm"], hand.holm(p))


def test_only_runs_with_the_paper_presets_starts_are_compared():
    starts = paper_starts(4)
    starts["init_states"][2] = "mt1" if starts["init_states"][2] != "mt1" else "random"  # other starts
    starts["init_states"][3], starts["eval_starts"][3] = "fixed", "training"  # a single-start result
    ours = runs([1.0, 0.8, 0.0, 1.0], **starts)
    (row,) = compare_with_paper(ours, PAPER).to_dict("records")
    assert row["ours_n"] == 2 and row["ours_mean"] == pytest.approx(0.9)
    left_out = not_comparable(ours, PAPER)
    assert list(left_out.index) == [2, 3] and list(left_out["reason"]) == ["other starts", "single-start"]
    door = runs([0.2], **paper_starts(1)).assign(task="door-close", init_states="mt1")
    assert not_comparable(door, PAPER).empty  # Door Close is not in this paper table: not "left out"


def test_a_run_that_does_not_say_where_it_started_is_compared_as_given():
    unknown = runs([1.0, 0.8, 0.0])
    assert compare_with_paper(unknown, PAPER)["ours_n"].tolist() == [3] and not_comparable(unknown, PAPER).empty
    partly = runs([1.0, 0.8], eval_starts=["training", "training"], init_states=["fixed", pd.NA])
    assert not_comparable(partly, PAPER).loc[0, "reason"] == "single-start"  # known to be fixed and training


def test_comparability_follows_the_paper_preset(monkeypatch):
    """When the preset moves to another protocol, the runs on it become the comparable ones."""
    moved = TrainConfig(preset="paper", env=EnvConfig(init_states="mt1", hand_init="rl-vlm-f"),
                        eval=EvalConfig(starts="varied"))
    monkeypatch.setattr(protocol, "paper_preset", lambda: moved)
    ours = runs([1.0, 0.8, 0.4], init_states=["mt1", "mt1", "random"], hand_init=["rl-vlm-f"] * 3,
                eval_starts=["varied"] * 3)
    assert compare_with_paper(ours, PAPER)["ours_n"].tolist() == [2]
    assert list(not_comparable(ours, PAPER).index) == [2]
