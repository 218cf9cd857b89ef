"""PreferenceDataset: labels, their validation, and save/load for resume."""

import io
import json

import numpy as np
import pytest
from PIL import Image

from rankrl.reward.dataset import PreferenceDataset

STATE = np.zeros(3, np.float32)


def _jpeg(value: int, size: int = 16) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.full((size, size, 3), value, np.uint8)).save(buf, format="JPEG", quality=95)
    return buf.getvalue()


def _image_dataset() -> PreferenceDataset:
    ds = PreferenceDataset()
    ds.add_ranking([10, 11, 12, 13], [2, 0, 3, 1], "sim", 0, [_jpeg(v) for v in (10, 20, 30, 40)])
    ds.add_ranking([12, 14, 15], [0, 2, 1], "gpt", 1, {12: _jpeg(30), 14: _jpeg(50), 15: _jpeg(60)})
    ds.add_pair(20, 10, 1.0, "sim", 1, [_jpeg(70), _jpeg(10)])
    ds.add_pair(21, 22, 0.5, "gpt", 2, [_jpeg(80), _jpeg(90)])
    return ds


def test_counts_tables_and_inputs():
    ds = _image_dataset()
    assert (len(ds), ds.num_rankings, ds.num_pairs) == (4, 2, 2)
    assert ds.input_kind == "jpeg" and ds.num_frames == 9 and ds.frames_shown == 4 + 3 + 2 + 2
    assert ds.uids().tolist() == [10, 11, 12, 13, 14, 15, 20, 21, 22]
    tables = ds.ranking_tables()
    assert sorted(tables) == [3, 4]
    np.testing.assert_array_equal(tables[4].uids, [[10, 11, 12, 13]])
    np.testing.assert_array_equal(tables[4].order, [[2, 0, 3, 1]])
    assert [ds.teacher_names[t] for t in tables[3].teacher] == ["gpt"] and tables[3].iteration.tolist() == [1]
    pairs = ds.pair_table()
    np.testing.assert_array_equal(pairs.uids, [[20, 10], [21, 22]])
    np.testing.assert_array_equal(pairs.label, [1.0, 0.5])
    assert ds.inputs([14, 10]) == [_jpeg(50), _jpeg(10)]
    assert ds.has_uids([10, 99, 22]).tolist() == [True, False, True]
    with pytest.raises(KeyError, match="99"):
        ds.inputs([99])


def test_frame_counted_once_when_it_reappears():
    ds = _image_dataset()
    before = ds.num_frames
    ds.add_pair(10, 11, 0.0, "sim", 3, [_jpeg(10), _jpeg(20)])
    assert ds.num_frames == before
    with pytest.raises(ValueError, match="uid 10 was already stored with a different input"):
        ds.add_pair(10, 30, 1.0, "sim", 3, [_jpeg(200), _jpeg(1)])


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda ds: ds.add_ranking([1, 2, 3], [0, 0, 1], "sim", 0, [_jpeg(1)] * 3), "permutation"),
        (lambda ds: ds.add_ranking([1, 2, 3], [0, 1], "sim", 0, [_jpeg(1)] * 3), "permutation"),
        (lambda ds: ds.add_ranking([1, 1, 3], [0, 1, 2], "sim", 0, [_jpeg(1)] * 3), "distinct"),
        (lambda ds: ds.add_ranking([1], [0], "sim", 0, [_jpeg(1)]), "at least 2"),
        (lambda ds: ds.add_ranking([1, 2], [0, 1], "sim", 0, [_jpeg(1)]), "one input per uid"),
        (lambda ds: ds.add_ranking([1, 2], [0, 1], "sim", -1, [_jpeg(1)] * 2), "iteration"),
        (lambda ds: ds.add_ranking([1, 2], [0, 1], "", 0, [_jpeg(1)] * 2), "teacher"),
        (lambda ds: ds.add_ranking([1, 2], [0, 1], "sim", 0, {1: _jpeg(1)}), "lack the uids"),
        (lambda ds: ds.add_ranking([1, 2], [0, 1], "sim", 0, [b"\x89PNG", b"\x89PNG"]), "JPEG"),
        (lambda ds: ds.add_pair(1, 2, 1.5, "sim", 0, [_jpeg(1)] * 2), r"\[0, 1\]"),
        (lambda ds: ds.add_pair(1, 2, True, "sim", 0, [_jpeg(1)] * 2), r"\[0, 1\]"),
        (lambda ds: ds.add_pair(1, 1, 1.0, "sim", 0, [_jpeg(1)] * 2), "distinct"),
    ],
)
def test_bad_labels_are_rejected_with_the_reason(call, match):
    ds = PreferenceDataset()
    with pytest.raises(ValueError, match=match):
        call(ds)
    assert len(ds) == 0 and ds.num_frames == 0 and ds.input_kind is None


def test_inputs_of_other_types_are_a_type_error():
    with pytest.raises(TypeError, match="JPEG bytes or a state vector"):
        PreferenceDataset().add_pair(1, 2, 1.0, "sim", 0, ["frame.jpg", "frame2.jpg"])


def test_one_kind_of_input_per_dataset():
    ds = PreferenceDataset()
    ds.add_pair(0, 1, 1.0, "sim", 0, np.zeros((2, 4), np.float32))
    assert ds.input_kind == "state" and ds.state_dim == 4
    with pytest.raises(ValueError, match="holds 'state' inputs"):
        ds.add_pair(2, 3, 1.0, "sim", 0, [_jpeg(1), _jpeg(2)])
    with pytest.raises(ValueError, match="length 4"):
        ds.add_pair(2, 3, 1.0, "sim", 0, np.zeros((2, 5), np.float32))
    with pytest.raises(ValueError, match="finite"):
        ds.add_pair(2, 3, 1.0, "sim", 0, np.full((2, 4), np.nan, np.float32))
    with pytest.raises(ValueError, match="input_kind"):
        PreferenceDataset("png")


def _assert_same(a: PreferenceDataset, b: PreferenceDataset) -> None:
    assert (a.input_kind, a.num_rankings, a.num_pairs, a.teacher_names) == (
        b.input_kind, b.num_rankings, b.num_pairs, b.teacher_names,
    )
    np.testing.assert_array_equal(a.uids(), b.uids())
    for k, table in a.ranking_tables().items():
        other = b.ranking_tables()[k]
        for field in ("uids", "order", "teacher", "iteration"):
            np.testing.assert_array_equal(getattr(table, field), getattr(other, field))
    for field in ("uids", "label", "teacher", "iteration"):
        np.testing.assert_array_equal(getattr(a.pair_table(), field), getattr(b.pair_table(), field))
    if a.input_kind == "state":
        np.testing.assert_array_equal(a.inputs(a.uids()), b.inputs(b.uids()))
    else:
        assert a.inputs(a.uids()) == b.inputs(b.uids())


def test_image_dataset_round_trips_through_save_and_load(tmp_path):
    ds = _image_dataset()
    ds.save(tmp_path / "prefs")
    assert sorted(p.name for p in (tmp_path / "prefs").iterdir()) == ["inputs.npz", "labels.npz", "meta.json"]
    assert json.loads((tmp_path / "prefs" / "meta.json").read_text())["input_kind"] == "jpeg"
    loaded = PreferenceDataset().load(tmp_path / "prefs")
    _assert_same(ds, loaded)
    # the loaded dataset keeps growing like the original
    loaded.add_ranking([30, 31], [1, 0], "sim", 5, [_jpeg(3), _jpeg(4)])
    assert loaded.num_rankings == 3 and sorted(loaded.ranking_tables()) == [2, 3, 4]


def test_state_dataset_round_trips_and_load_replaces_contents(tmp_path):
    rng = np.random.default_rng(0)
    ds = PreferenceDataset("state")
    ds.add_ranking([5, 6, 7], [1, 2, 0], "sim", 0, rng.normal(size=(3, 6)).astype(np.float32))
    ds.add_pair(8, 5, 0.0, "sim", 1, {8: rng.normal(size=6).astype(np.float32), 5: ds.inputs([5])[0]})
    ds.save(tmp_path)
    target = _image_dataset()
    version = target.version
    assert target.load(tmp_path) is target
    _assert_same(ds, target)
    assert target.version != version


def test_empty_dataset_round_trips(tmp_path):
    PreferenceDataset().save(tmp_path)
    loaded = PreferenceDataset("jpeg").load(tmp_path)
    assert len(loaded) == 0 and loaded.input_kind is None


def test_load_errors_are_clear(tmp_path):
    with pytest.raises(FileNotFoundError, match="meta.json"):
        PreferenceDataset().load(tmp_path / "missing")
    (tmp_path / "meta.json").write_text(json.dumps({"format": "something-else", "version": 1}))
    with pytest.raises(ValueError, match="rankrl-preferences"):
        PreferenceDataset().load(tmp_path)


def test_weak_orders_are_validated_and_round_trip(tmp_path):
    data = PreferenceDataset()
    data.add_ranking([1, 2, 3], [2, 0, 1], "sim", 0, {1: STATE, 2: STATE, 3: STATE}, tiers=[0, 1, 1])
    data.add_ranking([4, 5, 6], [0, 1, 2], "sim", 0, {4: STATE, 5: STATE, 6: STATE})
    for bad in ([0, 0, 0], [1, 1, 2], [0, 2, 2], [0, 1]):
        with pytest.raises(ValueError, match="tiers"):
            data.add_ranking([7, 8, 9], [0, 1, 2], "sim", 0, {7: STATE, 8: STATE, 9: STATE}, tiers=bad)
    data.save(tmp_path / "d")
    table = PreferenceDataset().load(tmp_path / "d").ranking_tables()[3]
    assert table.tiers.tolist() == [[0, 1, 1], [0, 1, 2]]
