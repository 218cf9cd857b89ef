"""How teacher answers become queries and labels, per feedback method."""

from __future__ import annotations

import numpy as np

from rankrl.feedback import build_queries, store_labels
from rankrl.teachers.base import TeacherResult


class RecordingDataset:
    def __init__(self):
        self.rankings, self.pairs = [], []

    def add_ranking(self, uids, order, teacher, iteration, inputs, tiers=None):
        self.rankings.append((list(uids), list(order), teacher, iteration, inputs))
        self.tiers = getattr(self, "tiers", []) + [tiers]

    def add_pair(self, a, b, label, teacher, iteration, inputs):
        self.pairs.append((a, b, label, teacher, iteration, inputs))


def _queries(method, groups):
    return build_queries(method, np.asarray(groups), lambda uids: [b"j%d" % u for u in uids], None, "drawer-open-v3", 7)


def test_build_queries_carries_uids_kinds_and_images():
    qs = _queries("pl", [[3, 1, 2], [7, 8, 9]])
    assert [q.kind for q in qs] == ["rank", "rank"]
    assert qs[1].uids == [7, 8, 9] and qs[1].jpegs == [b"j7", b"j8", b"j9"]
    assert len({q.query_id for q in qs}) == 2
    assert _queries("rl-vlm-f", [[1, 2]])[0].kind == "rlvlmf"


def test_rankings_are_stored_whole_for_listwise_methods():
    ds = RecordingDataset()
    qs = _queries("pl", [[10, 11, 12], [20, 21, 22], [30, 31, 32]])
    results = [
        TeacherResult(qs[0].query_id, ranking=[2, 0, 1]),
        TeacherResult(qs[1].query_id, discarded=True, reason="invalid_permutation"),
        TeacherResult(qs[2].query_id, abstained=True, reason="skip"),
    ]
    stats = store_labels("pl", qs, results, ds, lambda uids: list(uids), 7, "sim")
    assert (stats.stored, stats.discarded, stats.abstained) == (1, 1, 1)
    assert ds.rankings == [([10, 11, 12], [2, 0, 1], "sim", 7, [10, 11, 12])]


def test_pairs_get_labels_one_zero_and_half():
    ds = RecordingDataset()
    qs = _queries("bt-pairwise", [[1, 2], [3, 4], [5, 6], [7, 8]])
    results = [
        TeacherResult(qs[0].query_id, ranking=[0, 1]),  # first preferred
        TeacherResult(qs[1].query_id, ranking=[1, 0]),  # second preferred
        TeacherResult(qs[2].query_id, ranking=[0, 1], tie=True),
        TeacherResult(qs[3].query_id, abstained=True, reason="no_preference"),  # RL-VLM-F's -1
    ]
    stats = store_labels("bt-pairwise", qs, results, ds, lambda uids: None, 0, "openai")
    assert [(a, b, y) for a, b, y, *_ in ds.pairs] == [(1, 2, 1.0), (3, 4, 0.0), (5, 6, 0.5)]
    assert stats.ties == 1 and stats.abstained == 1 and stats.stored == 3
