"""The comparison with the paper in SEM units, and the paper's final numbers on the learning curves."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from rankrl.report.paper import compare_with_paper, not_comparable, sem_units


def test_sem_units_by_hand():
    assert sem_units(0.3, 0.1, 0.2) == pytest.approx(0.3 / math.sqrt(0.05))
    assert sem_units(-0.14, float("nan"), 0.104) == pytest.approx(-0.14 / 0.104)  # one seed: no SEM of ours
    assert math.isnan(sem_units(0.1, float("nan"), 0.0))


def test_comparison_rows_carry_the_difference_in_sem_units():
    ours = pd.DataFrame({"task": ["drawer-open"] * 3, "key": ["oracle"] * 3, "label": ["Oracle"] * 3,
                         "order": [0] * 3, "final_success": [1.0, 0.9, 0.8]})
    paper = pd.DataFrame({"task": ["drawer-open"] * 2, "key": ["oracle"] * 2, "final_success": [0.5, 0.7]})
    (row,) = compare_with_paper(ours, paper).to_dict("records")
    sem_ours, sem_paper = np.std([1.0, 0.9, 0.8], ddof=1) / math.sqrt(3), np.std([0.5, 0.7], ddof=1) / math.sqrt(2)
    assert row["difference"] == pytest.approx(0.3)
    assert row["difference_sem"] == pytest.approx(0.3 / math.hypot(sem_ours, sem_paper))


def test_runs_that_start_elsewhere_are_left_out_and_named():
    ours = pd.DataFrame({"task": ["drawer-open"] * 3 + ["door-close"], "key": ["oracle"] * 4,
                         "label": ["Oracle"] * 4, "order": [0] * 4, "final_success": [1.0, 0.8, 0.0, 0.2],
                         "init_states": ["fixed", "fixed", "mt1", "mt1"]})
    paper = pd.DataFrame({"task": ["drawer-open"] * 2, "key": ["oracle"] * 2, "final_success": [0.5, 0.7]})
    (row,) = compare_with_paper(ours, paper).to_dict("records")
    assert row["ours_n"] == 2 and row["ours_mean"] == pytest.approx(0.9)
    left_out = not_comparable(ours, paper)  # Door Close is not in this paper table: not "left out"
    assert list(left_out.index) == [2]
    unknown = ours.drop(columns="init_states")  # an input that does not say where it started is compared as given
    assert compare_with_paper(unknown, paper)["ours_n"].tolist() == [3] and not_comparable(unknown, paper).empty
