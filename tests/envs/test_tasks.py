"""Task names, camera presets and the generic progress signal (no rendering)."""

from types import SimpleNamespace

import numpy as np
import pytest

from rankrl.errors import ConfigError
from rankrl.envs import list_tasks, resolve_task
from rankrl.envs.tasks import CAMERA_PRESETS, DistanceProgress, generic_camera, make_progress
from rankrl.task_names import PAPER_TASKS, TASKS, short_name


def test_task_list_matches_metaworld():
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS

    assert [f"{t}-v3" for t in TASKS] == list(ALL_V3_ENVIRONMENTS)
    assert list_tasks() == [*TASKS, "cartpole"]
    assert len(list_tasks()) == 51


@pytest.mark.parametrize(
    "name, full",
    [("drawer-open", "drawer-open-v3"), ("drawer-open-v3", "drawer-open-v3"), ("Door-Close", "door-close-v3"),
     ("cartpole", "cartpole"), ("reach-wall", "reach-wall-v3")],
)  # fmt: skip
def test_resolve_task(name, full):
    assert resolve_task(name) == full
    assert short_name(name) == full.removesuffix("-v3")


@pytest.mark.parametrize("bad", ["drawer-opn", "drawer-open-v2", "", "cartpole-v3", 3])
def test_unknown_task_is_rejected_with_choices(bad):
    with pytest.raises(ConfigError) as err:
        resolve_task(bad)
    assert err.value.field_name == "env.task"
    assert err.value.value == bad
    assert "drawer-open" in str(err.value) and "cartpole" in str(err.value)


def test_paper_tasks_have_presets():
    assert set(CAMERA_PRESETS) == set(PAPER_TASKS)


def test_generic_camera_centres_on_object_and_goal_and_backs_off_with_span():
    obj = np.array([[0.0, 0.6, 0.02]])
    near = generic_camera(obj, np.array([[0.05, 0.65, 0.02]]))
    far = generic_camera(obj, np.array([[0.3, 0.9, 0.3]]))
    assert near.lookat[0] == pytest.approx(0.025) and near.lookat[1] == pytest.approx(0.625)
    assert far.distance > near.distance
    assert 0.65 <= near.distance <= 1.4 and 0.65 <= far.distance <= 1.4
    assert near.elevation < 0  # looks down at the table


class _FakeEnv:
    """evaluate_state returns a scripted distance and, like bin-picking, caches a value on first use."""

    def __init__(self, distance):
        self.distance = distance
        self.cached = None

    def evaluate_state(self, obs, action):
        if self.cached is None:
            self.cached = self.distance
        return 0.0, {"obj_to_target": self.distance}


def test_distance_progress_normalises_clips_and_has_no_side_effects():
    env = _FakeEnv(0.4)
    progress = DistanceProgress()
    assert progress.reset(env, np.zeros(39)) == 0.0
    assert env.cached is None  # the reset probe left the env's attributes untouched
    assert progress(env, {"obj_to_target": 0.1}) == pytest.approx(0.75)
    assert progress(env, {"obj_to_target": 0.0}) == 1.0
    assert progress(env, {"obj_to_target": 0.9}) == 0.0  # farther than at reset: clipped
    assert progress(env, None) == 0.0  # no step info: the last value


def test_joint_progress_for_paper_tasks_reads_the_named_joints():
    door = make_progress("door-close")
    adr = 7
    env = SimpleNamespace(
        model=SimpleNamespace(joint=lambda name: SimpleNamespace(qposadr=np.array([adr]))),
        data=SimpleNamespace(qpos=np.zeros(10)),
    )
    env.data.qpos[adr] = -np.pi / 2  # open
    assert door.reset(env, np.zeros(39)) == pytest.approx(0.0)
    env.data.qpos[adr] = -np.pi / 4
    assert door(env, {}) == pytest.approx(0.5)
    env.data.qpos[adr] = 0.1  # past shut: clipped
    assert door(env, {}) == 1.0
    assert isinstance(make_progress("push"), DistanceProgress)
    with pytest.raises(ValueError):
        make_progress("cartpole")
