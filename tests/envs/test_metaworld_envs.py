"""Meta-World environments: every task, progress, success frames, seeding, visibility, orientation, GL contexts."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from rankrl.config import EnvConfig
from rankrl.errors import ConfigError
from rankrl.envs import make_env
from rankrl.envs.render import robot_geom_ids
from rankrl.task_names import PAPER_TASKS, TASKS

SMALL = 32


def _cfg(task, **kw):
    return EnvConfig(task=task, **{"image_size": SMALL, **kw})


@pytest.mark.parametrize("task", TASKS)
def test_every_task_constructs_steps_and_renders(task):
    env = make_env(task, seed=0, config=_cfg(task))
    try:
        assert env.task == f"{task}-v3" and env.short_name == task
        assert env.max_episode_steps == 500
        obs, info = env.reset()
        assert obs.shape == env.observation_space.shape == (39,) and obs.dtype == np.float32
        assert info["progress"] == pytest.approx(0.0, abs=0.05)
        for _ in range(3):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs.dtype == np.float32 and np.isfinite(obs).all()
        assert isinstance(reward, float) and not terminated and not truncated
        assert info["success"] in (0.0, 1.0) and 0.0 <= info["progress"] <= 1.0
        assert env.progress() == info["progress"]
        frame = env.render_frame()
        assert frame.shape == (SMALL, SMALL, 3) and frame.dtype == np.uint8 and frame.flags.c_contiguous
        assert frame.std() > 5  # a scene, not a blank or black frame
        assert env.scripted_action(obs).shape == (4,)
    finally:
        env.close()


def _scripted_until_success(env, max_steps=200):
    obs, info = env.reset()
    start_frame, start_progress = env.render_frame(), info["progress"]
    for t in range(1, max_steps + 1):
        obs, _, _, _, info = env.step(env.scripted_action(obs))
        if info["success"]:
            return start_frame, start_progress, env.render_frame(), info["progress"], t
    raise AssertionError(f"{env.task}: no scripted success in {max_steps} steps")


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_paper_tasks_progress_and_success_frame(task):
    env = make_env(task, seed=3, config=_cfg(task, image_size=64))
    try:
        start, p0, success, p1, _ = _scripted_until_success(env)
    finally:
        env.close()
    assert p0 < 0.05
    assert p1 > 0.7
    changed = np.abs(success.astype(int) - start.astype(int)).sum(-1) > 30
    assert changed.mean() > 0.02  # the drawer / door / button visibly moved


@pytest.mark.parametrize("task", ["push", "window-close", "sweep"])
def test_generic_progress_rises_to_success(task):
    env = make_env(task, seed=0, config=_cfg(task))
    try:
        _, p0, _, p1, _ = _scripted_until_success(env)
    finally:
        env.close()
    assert p0 == 0.0 and p1 > 0.5


def test_episode_truncates_at_horizon_and_never_terminates():
    env = make_env("reach", seed=0, config=_cfg("reach", max_episode_steps=500))
    try:
        env.reset()
        flags = [env.step(env.action_space.sample())[2:4] for _ in range(500)]
        assert not any(term for term, _ in flags)
        assert [trunc for _, trunc in flags] == [False] * 499 + [True]
        with pytest.raises(RuntimeError, match="reset"):
            env.step(np.zeros(4, np.float32))
        env.reset()
        env.step(np.zeros(4, np.float32))  # usable again after reset
    finally:
        env.close()


def _trajectory(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    observations, frames = [obs], [env.render_frame()]
    for a in actions:
        obs, *_ = env.step(a)
        observations.append(obs)
    frames.append(env.render_frame())
    return np.stack(observations), frames


@pytest.mark.parametrize("task", ["drawer-open", "push"])  # a preset camera, a generic camera
def test_seeding_is_reproducible(task):
    from rankrl.envs import metaworld as mw

    actions = np.random.default_rng(0).uniform(-1, 1, (40, 4)).astype(np.float32)
    mw._GENERIC_CAMERAS.clear()  # a works out its generic camera (extra resets), b finds it cached
    a = make_env(task, seed=7, config=_cfg(task))
    b = make_env(task, seed=7, config=_cfg(task))
    try:
        assert a.camera == b.camera
        # The same make_env seed gives the same sequence of initial states.
        first = [a.reset()[0] for _ in range(3)]
        assert all(np.array_equal(x, b.reset()[0]) for x in first)
        assert not np.array_equal(first[0][4:7], first[1][4:7])  # the object moves between episodes
        # reset(seed=) gives the same initial state and the same trajectory under the same actions.
        obs_a, frames_a = _trajectory(a, 11, actions)
        obs_b, frames_b = _trajectory(b, 11, actions)
        assert np.array_equal(obs_a, obs_b)
        assert all(np.array_equal(x, y) for x, y in zip(frames_a, frames_b))
        other, _ = _trajectory(a, 12, actions[:1])
        assert not np.array_equal(other[0], obs_a[0])
    finally:
        a.close()
        b.close()
    with pytest.raises(RuntimeError, match="close"):
        a.render_frame()


def _hand_only(env):
    """Hide every robot geom except the hand and fingers (the env must be built with robot='visible')."""
    model = env.unwrapped_env.model
    ids = robot_geom_ids(model)
    hand = [model.body(n).id for n in ("hand", "rightclaw", "leftclaw", "rightpad", "leftpad")]
    model.geom_rgba[ids[~np.isin(model.geom_bodyid[ids], hand)], 3] = 0.0


def _mask(a, b):
    return np.abs(a.astype(int) - b.astype(int)).sum(-1) > 30


def test_transparent_ghost_and_visible_robot_differ_where_the_arm_is():
    task = "drawer-open"
    envs = {
        mode: make_env(task, seed=0, config=_cfg(task, image_size=96, robot=mode))
        for mode in ("transparent", "ghost", "visible")
    }
    hand = make_env(task, seed=0, config=_cfg(task, image_size=96, robot="visible"))
    _hand_only(hand)
    try:
        frames = {}
        for mode, env in [*envs.items(), ("hand", hand)]:
            env.reset()
            for _ in range(10):
                env.step(np.array([0, 0, -1, 0], np.float32))
            frames[mode] = env.render_frame()
    finally:
        for env in [*envs.values(), hand]:
            env.close()
    arm = _mask(frames["visible"], frames["transparent"])
    hand_pixels = _mask(frames["hand"], frames["transparent"])
    assert arm.mean() > 0.02
    assert hand_pixels.sum() > 20 and arm[hand_pixels].mean() > 0.9  # the hand is part of what differs
    # Without shadows or reflections the robot changes nothing but its own silhouette: the ghost
    # differs from the transparent frame where the visible arm does (up to a few pixels where the
    # visible arm happens to match the background colour), and by less.
    ghost = _mask(frames["ghost"], frames["transparent"])
    assert ghost.sum() > 0.3 * arm.sum() and (ghost & ~arm).sum() <= 0.1 * arm.sum()
    diff = lambda x: np.abs(x.astype(int) - frames["transparent"].astype(int))[arm].mean()  # noqa: E731
    assert 0 < diff(frames["ghost"]) < diff(frames["visible"])


def _hand_rows(camera, rotation, task="push"):
    """Mean image row of the hand when low and when high (image rows grow downwards)."""
    kw = dict(image_size=96, camera=camera, rotation=rotation)
    env = make_env(task, seed=0, config=_cfg(task, robot="visible", **kw))
    ref = make_env(task, seed=0, config=_cfg(task, robot="transparent", **kw))
    _hand_only(env)
    rows, heights = [], []
    try:
        for e in (env, ref):
            e.reset(seed=1)
        for dz, n in ((-1.0, 15), (1.0, 25)):
            for e in (env, ref):
                for _ in range(n):
                    e.step(np.array([0, 0, dz, 0], np.float32))
            pixels = np.nonzero(_mask(env.render_frame(), ref.render_frame()))[0]
            assert pixels.size > 10, f"hand not in view of camera {camera}"
            rows.append(pixels.mean())
            heights.append(float(env.unwrapped_env.tcp_center[2]))
    finally:
        env.close()
        ref.close()
    assert heights[1] - heights[0] > 0.15
    return rows


@pytest.mark.parametrize("camera, rotation", [("task", 180), ("corner", 180), ("corner4", 180)])
def test_frames_are_upright_a_raised_hand_moves_up_the_image(camera, rotation):
    low, high = _hand_rows(camera, rotation)
    assert high < low - 5


def test_corner_camera_is_upside_down_without_rotation():
    # Why rotation exists: Meta-World's corner cameras have their up-vector pointing down.
    low, high = _hand_rows("corner", 0)
    assert high > low + 5


def test_goal_marker_shown_only_where_the_goal_is_a_point_in_space():
    def green(task):
        env = make_env(task, seed=0, config=_cfg(task, image_size=96))
        try:
            env.reset()
            f = env.render_frame().astype(int)
        finally:
            env.close()
        # push's goal marker is pure green (0, 0.8, 0); nothing else in these scenes is.
        return int(((f[..., 1] > 120) & (f[..., 0] < 60) & (f[..., 2] < 60)).sum())

    assert green("push") > 3
    assert green("drawer-open") == 0  # the drawer is pale green; its goal marker is hidden


def test_bad_camera_and_robot_values_are_rejected():
    with pytest.raises(ConfigError, match="corner"):
        make_env("drawer-open", 0, _cfg("drawer-open", camera="nope"))
    with pytest.raises(ConfigError, match="transparent"):
        make_env("drawer-open", 0, _cfg("drawer-open", robot="invisible"))


def _frames_alone(task, n=3):
    env = make_env(task, seed=0, config=_cfg(task, image_size=48))
    obs, _ = env.reset()
    frames = [env.render_frame()]
    for _ in range(n):
        obs, *_ = env.step(env.scripted_action(obs))
        frames.append(env.render_frame())
    env.close()
    return frames


def test_two_envs_in_one_process_render_the_same_frames_as_alone():
    alone = {"drawer-open": _frames_alone("drawer-open", 3), "door-close": _frames_alone("door-close", 4)}
    late_alone = _frames_alone("button-press", 0)[0]
    envs = {t: make_env(t, seed=0, config=_cfg(t, image_size=48)) for t in alone}
    obs = {t: e.reset()[0] for t, e in envs.items()}
    together = {t: [e.render_frame()] for t, e in envs.items()}
    for _ in range(3):
        for t, e in envs.items():  # interleaved: each render follows the other env's
            obs[t], *_ = e.step(e.scripted_action(obs[t]))
            together[t].append(e.render_frame())
    # Closing one env (while the other's GL context is current) must not disturb the other
    # env's frames, nor those of an env created afterwards.
    envs["drawer-open"].close()
    door = envs["door-close"]
    door.step(door.scripted_action(obs["door-close"]))
    together["door-close"].append(door.render_frame())
    late = make_env("button-press", seed=0, config=_cfg("button-press", image_size=48))
    late.reset()
    late_frame = late.render_frame()
    late.close()
    door.close()
    for t in alone:
        assert len(alone[t]) == len(together[t])
        assert all(np.array_equal(a, b) for a, b in zip(alone[t], together[t])), t
    assert np.array_equal(late_frame, late_alone)
    assert not np.array_equal(alone["drawer-open"][0], alone["door-close"][0])


def test_no_teardown_errors_at_interpreter_exit():
    script = textwrap.dedent(
        """
        from rankrl.config import EnvConfig
        from rankrl.envs import make_env
        a = make_env("drawer-open", 0, EnvConfig(image_size=32))
        b = make_env("cartpole", 0, EnvConfig(image_size=32))
        c = make_env("door-close", 0, EnvConfig(image_size=32))
        for e in (a, b, c):
            e.reset(); e.render_frame()
        c.close()
        # a is left open on purpose: the exit hook must free it cleanly
        """
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr and "Exception ignored" not in result.stderr, result.stderr
    assert "EGL" not in result.stderr, result.stderr


# --------------------------------------------------------------------------- initial states


def _starts(env, seeds):
    """(hand xyz, object xyz) after reset with each seed."""
    out = []
    for s in seeds:
        obs, _ = env.reset(seed=s)
        out.append(np.concatenate([obs[0:3], obs[4:7]]))
    return np.array(out)


def test_fixed_start_pins_the_object_and_rl_vlm_f_moves_the_hand():
    env = make_env("drawer-open", 0, _cfg("drawer-open", init_states="fixed", hand_init="rl-vlm-f"))
    try:
        starts = _starts(env, range(5))
        assert np.ptp(starts, axis=0).max() < 1e-6  # every episode starts the same
        assert env.unwrapped_env.obj_init_pos.tolist() == [0.0, 0.9, 0.0]
        assert np.abs(starts[0, :3] - [0.0, 0.75, 0.15]).max() < 0.01  # RL-VLM-F's hand start
    finally:
        env.close()
    moved = make_env(
        "drawer-open", 0, _cfg("drawer-open", init_states="fixed", start_position=(0.05, 0.9, 0.0), hand_start=(0.0, 0.6, 0.2))
    )
    try:
        start = _starts(moved, [0])[0]
        assert moved.unwrapped_env.obj_init_pos.tolist() == [0.05, 0.9, 0.0]
        assert np.abs(start[:3] - [0.0, 0.6, 0.2]).max() < 0.01
    finally:
        moved.close()


def test_the_hand_start_is_its_own_setting_in_every_start_mode():
    for mode in ("random", "mt1", "fixed"):
        metaworld_hand = make_env("drawer-open", 0, _cfg("drawer-open", init_states=mode))
        rl_vlm_f_hand = make_env("drawer-open", 0, _cfg("drawer-open", init_states=mode, hand_init="rl-vlm-f"))
        given = make_env("drawer-open", 0, _cfg("drawer-open", init_states=mode, hand_start=(0.05, 0.6, 0.2)))
        try:
            assert np.abs(_starts(metaworld_hand, [0])[0, :3] - [0.0, 0.6, 0.2]).max() < 0.01  # Meta-World's
            rl_vlm_f = _starts(rl_vlm_f_hand, range(3))
            assert np.abs(rl_vlm_f[:, :3] - [0.0, 0.75, 0.15]).max() < 0.01
            assert np.abs(_starts(given, [0])[0, :3] - [0.05, 0.6, 0.2]).max() < 0.01
            if mode != "fixed":
                assert np.ptp(rl_vlm_f[:, 3]) > 0.01  # the drawer still moves between episodes
        finally:
            for env in (metaworld_hand, rl_vlm_f_hand, given):
                env.close()
    # Door Close has no RL-VLM-F hand: Meta-World's stays.
    door = make_env("door-close", 0, _cfg("door-close", hand_init="rl-vlm-f"))
    try:
        assert door.hand is None
    finally:
        door.close()


def test_configs_saved_before_hand_init_and_eval_starts_keep_their_meaning():
    from rankrl.config import TrainConfig
    from rankrl.validation import validate

    saved = TrainConfig(env=EnvConfig(init_states="fixed")).to_dict()
    del saved["env"]["hand_init"], saved["eval"]["starts"]
    old = TrainConfig.from_dict(saved)
    assert old.env.hand_init == "rl-vlm-f" and old.eval.starts == "training"  # what fixed meant then
    saved["env"]["init_states"] = "mt1"
    assert TrainConfig.from_dict(saved).env.hand_init == "metaworld"
    partial = TrainConfig.from_dict({"env": {"init_states": "fixed"}, "eval": {"episodes": 5}})
    assert partial.env.hand_init == "metaworld" and partial.eval.starts == "varied"  # today's defaults
    with pytest.raises(ConfigError, match="env.hand_init.*metaworld.*rl-vlm-f"):
        validate(TrainConfig(env=EnvConfig(hand_init="near")))
    with pytest.raises(ConfigError, match="eval.starts.*varied.*training"):
        validate(TrainConfig.from_dict({"eval": {"starts": "fixed"}}))


def test_random_starts_differ_between_episodes():
    env = make_env("drawer-open", 0, _cfg("drawer-open"))
    try:
        assert np.ptp(_starts(env, range(5))[:, 3]) > 0.02  # the drawer's x varies
    finally:
        env.close()


def test_mt1_starts_come_from_metaworlds_50_positions():
    import pickle

    import metaworld

    pool = np.stack([pickle.loads(t.data)["rand_vec"] for t in metaworld.MT1("button-press-v3", seed=3).train_tasks])
    train = make_env("button-press", 3, _cfg("button-press", init_states="mt1"))
    evaluation = make_env("button-press", 99, _cfg("button-press", init_states="mt1"), pool_seed=3)
    try:
        seen = []
        for env in (train, evaluation):
            for s in range(6):
                env.reset(seed=s)
                vec = env.unwrapped_env._last_rand_vec
                assert np.isclose(pool, vec).all(axis=1).any()  # one of MT1's positions
                seen.append(tuple(np.round(vec, 6)))
        assert len(set(seen)) > 3
        train.reset(seed=4)
        first = train.unwrapped_env._last_rand_vec.copy()
        train.reset(seed=4)
        assert np.array_equal(first, train.unwrapped_env._last_rand_vec)  # same seed, same start
    finally:
        train.close()
        evaluation.close()


def test_bad_initial_state_settings_are_rejected_with_the_choices():
    from rankrl.config import TrainConfig
    from rankrl.validation import validate

    with pytest.raises(ConfigError, match="env.init_states.*random.*mt1.*fixed"):
        validate(TrainConfig(env=EnvConfig(init_states="sometimes")))
    with pytest.raises(ConfigError, match="env.start_position.*unless env.init_states is 'fixed'"):
        validate(TrainConfig(env=EnvConfig(start_position=(0.0, 0.9, 0.0))))
    with pytest.raises(ConfigError, match="env.hand_start.*3 numbers"):
        validate(TrainConfig(env=EnvConfig(init_states="fixed", hand_start=(0.0, 0.6))))
    with pytest.raises(ConfigError, match="env.hand_start.*cartpole"):
        validate(TrainConfig(env=EnvConfig(task="cartpole", hand_start=(0.0, 0.6, 0.2))))
    with pytest.raises(ConfigError, match="env.init_states.*cartpole"):
        validate(TrainConfig(env=EnvConfig(task="cartpole", init_states="fixed")))
    with pytest.raises(ConfigError, match="env.start_position.*3 numbers for drawer-open"):
        make_env("drawer-open", 0, _cfg("drawer-open", init_states="fixed", start_position=(0.0, 0.9)))


def test_fingertips_mode_draws_only_the_fingers():
    from rankrl.envs.render import FINGERTIP_BODIES

    env = make_env("button-press", 0, _cfg("button-press", robot="fingertips"))
    try:
        model = env.unwrapped_env.model
        ids = robot_geom_ids(model)
        fingers = np.array([model.body(b).name in FINGERTIP_BODIES for b in model.geom_bodyid[ids]])
        assert fingers.sum() == 4
        assert (model.geom_rgba[ids[fingers], 3] == 1.0).all() and (model.geom_rgba[ids[~fingers], 3] == 0.0).all()
    finally:
        env.close()
