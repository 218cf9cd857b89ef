"""The table of feedback methods and query kinds, and the parts that read it."""

import pytest

from rankrl import config, feedback
from rankrl.errors import ConfigError
from rankrl.methods import LISTWISE, METHOD_SPECS, METHODS, QUERY_KIND_SPECS, QUERY_KINDS, QUERYLESS, method_spec
from rankrl.report.naming import METHOD_NAMES
from rankrl.reward import mode_for_method
from rankrl.cli import label
from rankrl.teachers import base, pricing
from rankrl.teachers.base import Query
from rankrl.teachers.simulated import SimulatedTeacher

# method: (query kind, frames per query at K=4, teacher calls per query, training mode)
PAPER = {
    "pl": ("rank", 4, 1, "pl"),
    "bt-kwise": ("rank", 4, 1, "bt"),
    "bt-pairwise": ("pair", 2, 1, "bt"),
    "rl-vlm-f": ("rlvlmf", 2, 2, "bt"),
    "oracle": (None, 0, 0, None),
}


def test_the_table_holds_the_papers_methods():
    assert METHODS == tuple(PAPER) == config.METHODS
    for method, (kind, frames, calls, mode) in PAPER.items():
        spec = method_spec(method)
        assert (spec.query_kind, spec.frames(4), spec.calls_per_label, spec.train_mode) == (kind, frames, calls, mode)
    assert LISTWISE == ("pl", "bt-kwise") and QUERYLESS == ("oracle",)
    assert QUERY_KINDS == ("rank", "pair", "rlvlmf") == base.QUERY_KINDS == label.QUERY_KINDS
    with pytest.raises(ConfigError, match="loop.method"):
        method_spec("ranknet")


@pytest.mark.parametrize("method", METHODS)
def test_consumers_agree_with_the_table(method):
    spec = METHOD_SPECS[method]
    assert feedback.uses_teacher(method) == spec.uses_teacher
    assert feedback.group_size(method, 5) == spec.frames(5)
    assert feedback.calls_per_query(method) == spec.calls_per_label
    assert METHOD_NAMES[method] == spec.title
    if spec.train_mode is None:
        with pytest.raises(ConfigError):
            mode_for_method(method)
    else:
        assert mode_for_method(method) == spec.train_mode


@pytest.mark.parametrize("kind", QUERY_KINDS)
def test_pricing_and_the_simulated_teacher_count_the_tables_calls(kind):
    spec = QUERY_KIND_SPECS[kind]
    assert len(pricing.call_tokens(kind, 4, 300, "low")) == spec.calls
    n = spec.frames(4)
    query = Query("q0", kind, [b"x"] * n, list(range(n)), [i / n for i in range(n)], "drawer-open-v3")
    (result,) = SimulatedTeacher(config.TeacherConfig(), seed=0).answer([query])
    assert result.requests == spec.calls
