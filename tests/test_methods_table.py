"""The table of feedback methods and query kinds, and that the parts which read it do what a row says."""

import numpy as np
import pytest

from rankrl import config
from rankrl.errors import ConfigError
from rankrl.feedback import build_queries, store_labels
from rankrl.methods import METHOD_SPECS, METHODS, QUERY_KIND_SPECS, QUERY_KINDS, method_spec, query_kind
from rankrl.reward import REWARD_LOSSES, PreferenceDataset, RewardModel
from rankrl.teachers import pricing
from rankrl.teachers.base import Query
from rankrl.teachers.simulated import SimulatedTeacher
from rankrl.validation import validate

# method: (query kind, frames per query at K=4, teacher calls per query, training mode)
PAPER = {
    "pl": ("rank", 4, 1, "pl"),
    "bt-kwise": ("rank", 4, 1, "bt"),
    "bt-pairwise": ("pair", 2, 1, "bt"),
    "rl-vlm-f": ("rlvlmf", 2, 2, "bt"),
    "oracle": (None, 0, 0, None),
}
ASKING = [m for m in METHODS if METHOD_SPECS[m].uses_teacher]


def test_the_table_holds_the_papers_methods():
    assert METHODS == tuple(PAPER)
    for method, (kind, frames, calls, mode) in PAPER.items():
        spec = method_spec(method)
        assert (spec.query_kind, spec.frames(4), spec.calls_per_label, spec.train_mode) == (kind, frames, calls, mode)
    assert [m for m in METHODS if method_spec(m).listwise] == ["pl", "bt-kwise"]
    assert [m for m in METHODS if not method_spec(m).learns_reward] == ["oracle"]
    with pytest.raises(ConfigError, match=r"loop.method.*'ranknet'.*bt-kwise"):
        method_spec("ranknet")
    with pytest.raises(ConfigError, match=r"query kind.*'triple'.*rlvlmf"):
        query_kind("triple")


def test_the_config_accepts_exactly_the_tables_methods():
    for method in METHODS:
        validate(config.apply_overrides(config.quickstart_preset(), {"loop.method": method}))
    with pytest.raises(ConfigError, match="loop.method"):
        validate(config.apply_overrides(config.quickstart_preset(), {"loop.method": "dpo"}))


@pytest.mark.parametrize("method", ASKING)
def test_a_feedback_round_asks_stores_and_trains_as_the_row_says(method):
    spec = method_spec(method)
    n = spec.frames(4)
    uids = np.arange(3 * n).reshape(3, n)
    progress = uids / uids.size  # later frames are further along: every answer is known
    queries = build_queries(method, uids, lambda group: [b""] * len(group), progress, "drawer-open-v3", 0)
    results = SimulatedTeacher(config.TeacherConfig(), seed=0).answer(queries)
    dataset = PreferenceDataset("state")
    states = lambda group: np.asarray([[u, u % 2, 1.0] for u in group], np.float32)
    stats = store_labels(method, queries, results, dataset, states, 0, "sim")

    assert {q.kind for q in queries} == {spec.query_kind} and {len(q.uids) for q in queries} == {n}
    assert sum(r.requests for r in results) == len(queries) * spec.calls_per_label
    assert stats.stored == 3
    assert (dataset.num_rankings, dataset.num_pairs) == ((3, 0) if spec.listwise else (0, 3))
    model = RewardModel(config.RewardConfig(input="state", device="cpu", epochs=1, val_fraction=0.0), obs_dim=3)
    assert model.fit(dataset, spec.train_mode)["mode"] == spec.train_mode


def test_every_trained_method_names_a_registered_loss():
    assert {spec.train_mode for spec in METHOD_SPECS.values() if spec.learns_reward} <= set(REWARD_LOSSES)


@pytest.mark.parametrize("kind", QUERY_KINDS)
def test_pricing_and_the_simulated_teacher_count_the_tables_calls(kind):
    spec = QUERY_KIND_SPECS[kind]
    assert len(pricing.call_tokens(kind, 4, 300, "low")) == spec.calls
    n = spec.frames(4)
    query = Query("q0", kind, [b"x"] * n, list(range(n)), [i / n for i in range(n)], "drawer-open-v3")
    (result,) = SimulatedTeacher(config.TeacherConfig(), seed=0).answer([query])
    assert result.requests == spec.calls
