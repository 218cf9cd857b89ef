"""Query validation, the teacher factory and counter persistence."""

import json

import pytest

from rankrl.config import TeacherConfig
from rankrl.errors import ConfigError
from rankrl.teachers import Query, SimulatedTeacher, TeacherResult, VLMTeacher, make_teacher

JPEG = b"\xff\xd8x"


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(kind="triple"), "kind"),
        (dict(uids=[1]), "uids"),
        (dict(jpegs=[JPEG], uids=[1]), "at least 2"),
        (dict(kind="pair", jpegs=[JPEG] * 3, uids=[1, 2, 3], progress=None), "exactly 2"),
        (dict(progress=[0.1]), "progress"),
    ],
)
def test_bad_queries_are_rejected(kwargs, match):
    base = dict(query_id="q", kind="rank", jpegs=[JPEG, JPEG], uids=[1, 2], progress=[0.1, 0.2], task="t")
    with pytest.raises(ValueError, match=match):
        Query(**{**base, **kwargs})


def test_make_teacher_picks_the_kind_and_the_cache_dir(tmp_path, monkeypatch):
    assert isinstance(make_teacher(TeacherConfig(kind="sim"), "drawer-open", 0, None), SimulatedTeacher)
    monkeypatch.setenv("RANKRL_FACTORY_KEY", "k")
    cfg = TeacherConfig(kind="openai", base_url="http://127.0.0.1:9/v1", api_key_env="RANKRL_FACTORY_KEY")
    vlm = make_teacher(cfg, "drawer-open", 0, tmp_path)
    assert isinstance(vlm, VLMTeacher) and vlm.cache.directory == tmp_path / "teacher_cache"
    cfg.cache_dir = str(tmp_path / "shared")
    assert make_teacher(cfg, "drawer-open", 0, tmp_path).cache.directory == tmp_path / "shared"
    cfg.cache = False
    assert not make_teacher(cfg, "drawer-open", 0, tmp_path).cache.enabled
    with pytest.raises(ConfigError, match="teacher.kind"):
        make_teacher(TeacherConfig(kind="person"), "drawer-open", 0, None)


def test_counters_survive_a_json_round_trip():
    teacher = SimulatedTeacher(TeacherConfig(), seed=0)
    q = Query("q", "rank", [JPEG] * 3, [1, 2, 3], [0.3, 0.1, 0.9], "t")
    (result,) = teacher.answer([q])
    json.dumps(result.to_dict())  # results are plain data
    state = json.loads(json.dumps(teacher.state_dict()))
    other = SimulatedTeacher(TeacherConfig(), seed=0)
    other.load_state_dict(state)
    assert other.counters() == teacher.counters()
    other.answer([q])
    assert other.counters()["queries"] == 2 and other.counters()["label_audited"] == 2


def test_result_flags():
    assert TeacherResult("a", ranking=[0, 1]).answered
    assert not TeacherResult("b", ranking=[0, 1], discarded=True).answered
    assert not TeacherResult("c").answered
