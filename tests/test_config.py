"""Configuration: presets, the paper's hyperparameter table, overrides, validation, round trips."""

from __future__ import annotations

import json

import pytest

from rankrl.config import (
    TrainConfig,
    apply_overrides,
    get_preset,
    paper_preset,
    quickstart_preset,
)
from rankrl.errors import ConfigError
from rankrl.validation import is_validated, validate, validated

# The paper's appendix table "Primary Training and Evaluation Hyperparameters",
# row by row, mapped onto the configuration field that carries it.
PAPER_TABLE = [
    ("VLM model: GPT-5.6 Luna", "teacher.model", "gpt-5.6-luna"),
    ("Image detail: Original", "teacher.image_detail", "original"),
    ("Reasoning effort: None", "teacher.reasoning_effort", None),
    ("VLM timeout: 180 s", "teacher.timeout_s", 180.0),
    ("Query workers: 5", "teacher.workers", 5),
    ("Request limit: 80 requests/min", "teacher.requests_per_minute", 80.0),
    ("Candidate pool size: 1024", "loop.candidate_pool", 1024),
    ("Query sampling: Uniform", "loop.sampling", "uniform"),
    ("Reward input: Image", "reward.input", "image"),
    ("Reward image size: 300x300", "reward.image_size", 300),
    ("Reward learning rate: 3e-4", "reward.lr", 3e-4),
    ("Reward ensemble size: 3", "reward.ensemble_size", 3),
    ("Reward training epochs: 25", "reward.epochs", 25),
    ("Reward batch size: 40", "reward.batch_size", 40),
    ("Early-stopping patience: 5 epochs", "reward.patience", 5),
    ("Preference validation fraction: 0.20", "reward.val_fraction", 0.2),
    ("Reward clipping: 5", "reward.reward_clip", 5.0),
    ("Reward inference batch size: 512", "reward.inference_batch_size", 512),
    ("Warm-up iterations: 18", "loop.warmup_iterations", 18),
    ("Critic reset after warm-up: Enabled", "loop.critic_reset", True),
    ("Replay-buffer capacity: 100,000", "loop.buffer_capacity", 100_000),
    ("JPEG quality: 95", "loop.jpeg_quality", 95),
    ("SAC batch size: 512", "sac.batch_size", 512),
    ("Updates per environment step: 1.0", "sac.updates_per_step", 1.0),
    ("Policy learning rate: 3e-4", "sac.actor_lr", 3e-4),
    ("Critic learning rate: 3e-4", "sac.critic_lr", 3e-4),
    ("Temperature learning rate: 1e-4", "sac.alpha_lr", 1e-4),
    ("Initial temperature: 0.1", "sac.init_alpha", 0.1),
    ("Critic loss: Huber", "sac.huber", True),
    ("Target Q clipping: 200", "sac.target_q_clip", 200.0),
    ("Gradient clipping norm: 10", "sac.grad_clip", 10.0),
    ("Maximum critic loss: 1000", "sac.max_critic_loss", 1000.0),
    ("Policy hidden architecture: 3x256", "sac.hidden", (256, 256, 256)),
    ("Target-update frequency: 2", "sac.target_update_every", 2),
    ("Environment: Meta-World, Drawer Open", "env.task", "drawer-open"),
    ("Maximum episode length: 500", "env.max_episode_steps", 500),
    ("Training iterations: 200 (500 steps each)", "loop.steps_per_iteration", 500),
    ("Total environment steps: 100,000", "loop.total_steps", 100_000),
    ("Render resolution: 300x300", "env.image_size", 300),
    ("Render rotation: 180", "env.rotation", 180),
    ("Evaluation interval: 20 iterations", "eval.every_iterations", 20),
    ("Evaluation episodes: 20", "eval.episodes", 20),
    ("Checkpoint interval: 20 iterations", "log.checkpoint_every", 20),
    ("Video interval: 20 iterations", "log.video_every", 20),
    ("Video frame stride: 5", "log.video_stride", 5),
    ("Primary setup: M = 4", "loop.m", 4),
]


def _get(cfg: TrainConfig, dotted: str):
    section, name = dotted.split(".")
    return getattr(getattr(cfg, section), name)


@pytest.mark.parametrize("row,field,expected", PAPER_TABLE)
def test_paper_preset_matches_the_paper_table(row, field, expected):
    assert _get(paper_preset(), field) == expected, row


def test_paper_preset_derived_values():
    cfg = paper_preset()
    assert cfg.iterations == 200
    assert cfg.loop.warmup_iterations * cfg.loop.steps_per_iteration == 9_000
    assert cfg.sac.tau == 0.005 and cfg.sac.gamma == 0.99
    assert cfg.sac.target_entropy is None  # -|A|
    validate(cfg)


def test_quickstart_is_smaller_and_valid():
    q, p = quickstart_preset(), paper_preset()
    validate(q)
    assert q.loop.total_steps < p.loop.total_steps
    assert q.reward.image_size < p.reward.image_size
    assert q.teacher.kind == "sim"


def test_unknown_preset_lists_choices():
    with pytest.raises(ConfigError) as err:
        get_preset("papr")
    assert "papr" in str(err.value) and "paper" in str(err.value) and "quickstart" in str(err.value)


@pytest.mark.parametrize(
    "overrides,field",
    [
        ({"env.task": "drawer-opne"}, "env.task"),
        ({"loop.k": 1}, "loop.k"),
        ({"loop.m": 0}, "loop.m"),
        ({"loop.total_steps": -5}, "loop.total_steps"),
        ({"loop.method": "dpo"}, "loop.method"),
        ({"loop.sampling": "random"}, "loop.sampling"),
        ({"env.robot": "invisible"}, "env.robot"),
        ({"env.rotation": 45}, "env.rotation"),
        ({"teacher.kind": "claude"}, "teacher.kind"),
        ({"teacher.mistake_prob": 1.5}, "teacher.mistake_prob"),
        ({"reward.val_fraction": 1.0}, "reward.val_fraction"),
        ({"reward.normalization": "l2"}, "reward.normalization"),
        ({"reward.inference_precision": "float16"}, "reward.inference_precision"),
        ({"reward.input": "video"}, "reward.input"),
        ({"reward.ensemble_size": 0}, "reward.ensemble_size"),
        ({"reward.logit_scale": 0.0}, "reward.logit_scale"),
        ({"sac.batch_size": 0}, "sac.batch_size"),
        ({"sac.device": "tpu"}, "sac.device"),
    ],
)
def test_bad_values_name_the_field(overrides, field):
    cfg = apply_overrides(paper_preset(), overrides)
    with pytest.raises(ConfigError) as err:
        validate(cfg)
    assert err.value.field_name == field
    assert repr(list(overrides.values())[0]) in str(err.value)


def test_unknown_task_lists_valid_tasks():
    cfg = apply_overrides(paper_preset(), {"env.task": "drawer-opne"})
    with pytest.raises(ConfigError) as err:
        validate(cfg)
    assert "drawer-open" in err.value.expected and "button-press" in err.value.expected


def test_choices_are_listed():
    with pytest.raises(ConfigError) as err:
        validate(apply_overrides(paper_preset(), {"loop.method": "dpo"}))
    for m in ("pl", "bt-kwise", "bt-pairwise", "rl-vlm-f", "oracle"):
        assert m in str(err.value)


def test_unknown_override_field_is_rejected():
    with pytest.raises(ConfigError, match="loop.kk"):
        apply_overrides(paper_preset(), {"loop.kk": 3})
    with pytest.raises(ConfigError, match="optimizer"):
        apply_overrides(paper_preset(), {"optimizer.lr": 3})


def test_validate_returns_a_normalised_copy_and_leaves_its_argument_alone():
    cfg = apply_overrides(quickstart_preset(), {"env.task": "door-close", "env.init_states": "fixed",
                                                "env.hand_start": [0, 0.6, 0.2]})
    before = cfg.to_dict()
    checked = validate(cfg)
    assert cfg.to_dict() == before and not is_validated(cfg)
    assert checked.env.task == "door-close-v3" and checked.env.hand_start == (0.0, 0.6, 0.2)
    assert is_validated(checked) and validated(checked) is checked


def test_a_validated_config_changed_afterwards_is_checked_again():
    checked = validate(quickstart_preset())
    checked.loop.k = 1
    assert not is_validated(checked)
    with pytest.raises(ConfigError, match="loop.k"):
        validated(checked)


def test_task_names_resolve_short_and_full():
    for name in ("drawer-open", "drawer-open-v3"):
        cfg = apply_overrides(paper_preset(), {"env.task": name})
        assert validate(cfg).env.task == "drawer-open-v3"


def test_config_json_round_trip(tmp_path):
    cfg = apply_overrides(quickstart_preset(), {"loop.k": 5, "sac.hidden": [64, 64], "teacher.beta": 3.0})
    path = tmp_path / "config.json"
    cfg.save(path)
    loaded = TrainConfig.load(path)
    assert loaded == cfg
    assert json.loads(path.read_text())["loop"]["k"] == 5


def test_loading_a_config_with_unknown_keys_fails(tmp_path):
    data = paper_preset().to_dict()
    data["loop"]["speed"] = 3
    path = tmp_path / "config.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match="loop.speed"):
        TrainConfig.load(path)
