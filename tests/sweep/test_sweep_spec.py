"""Sweep files: the shipped grids expand to the paper's runs; bad files fail with clear errors."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest

from rankrl.config import get_preset
from rankrl.errors import ConfigError
from rankrl.run_names import config_key, parse_config_key
from rankrl.sweep import estimate_run, load_sweep, parse_sweep

SWEEPS = Path(__file__).resolve().parents[2] / "sweeps"


def base(**grid):
    g = {"tasks": ["drawer-open"], "seeds": [0], "methods": ["pl"], **grid}
    return {"preset": "quickstart", "grid": g}


def test_paper_grid_is_the_papers_main_experiment():
    spec = load_sweep(SWEEPS / "paper.yaml")
    assert len(spec.runs) == 3 * 9 * 5
    ids = [r.run_id for r in spec.runs]
    assert len(set(ids)) == len(ids)
    assert "drawer-open/pl-k4-m4/seed0" in ids and "button-press/oracle/seed4" in ids
    assert "door-close/rl-vlm-f-m4/seed2" in ids and "door-close/bt-kwise-k5-m4/seed3" in ids
    per_method = Counter(r.method for r in spec.runs)
    assert per_method == {"pl": 45, "bt-kwise": 45, "bt-pairwise": 15, "rl-vlm-f": 15, "oracle": 15}
    assert {r.k for r in spec.runs if r.method == "pl"} == {3, 4, 5}
    assert {r.task for r in spec.runs} == {"drawer-open", "door-close", "button-press"}
    for run in spec.runs:
        cfg = run.config
        assert cfg.env.task == f"{run.task}-v3" and cfg.loop.method == run.method and cfg.loop.seed == run.seed
        assert cfg.teacher.kind == "openai" and cfg.teacher.model == "gpt-5.6-luna"
        assert cfg.loop.total_steps == 100_000 and cfg.loop.warmup_iterations == 18  # the paper preset
        if run.method in ("pl", "bt-kwise"):
            assert cfg.loop.k == run.k
        if run.method != "oracle":
            assert cfg.loop.m == 4
    assert spec.resources.num_gpus == 0.25 and spec.max_retries == 2


def test_ablation_and_state_diverse_share_runs_with_the_main_grid():
    paper = {r.run_id: r for r in load_sweep(SWEEPS / "paper.yaml").runs}
    ablation = load_sweep(SWEEPS / "ablation-m1.yaml")
    assert len(ablation.runs) == 2 * 2 * 5
    assert {(r.method, r.k, r.m) for r in ablation.runs} == {("pl", 3, 1), ("pl", 3, 4), ("bt-kwise", 3, 1), ("bt-kwise", 3, 4)}
    shared = [r for r in ablation.runs if r.m == 4]
    assert len(shared) == 10
    for run in shared:  # same id and the same configuration: the run is trained once
        assert paper[run.run_id].config.to_dict() == run.config.to_dict()
    diverse = load_sweep(SWEEPS / "state-diverse.yaml")
    assert sorted(r.run_id for r in diverse.runs if r.seed == 0) == [
        "door-close/pl-k3-m1-state-diverse/seed0", "door-close/pl-k3-m5-state-diverse/seed0",
        "drawer-open/pl-k3-m1-state-diverse/seed0", "drawer-open/pl-k3-m1/seed0"]
    assert len(diverse.runs) == 12 and {r.seed for r in diverse.runs} == {0, 1, 2}
    assert all(r.config.loop.sampling == r.sampling for r in diverse.runs)
    assert {r.run_id for r in diverse.runs if r.sampling == "uniform"} <= {r.run_id for r in ablation.runs}
    assert ablation.default_out() == diverse.default_out() == Path("runs/paper")



def _differing_fields(a: dict, b: dict, prefix: str = "") -> set[str]:
    """The dotted fields whose values differ between two nested config dicts."""
    out = set()
    for key in a.keys() | b.keys():
        x, y = a.get(key), b.get(key)
        if isinstance(x, dict) and isinstance(y, dict):
            out |= _differing_fields(x, y, f"{prefix}{key}.")
        elif x != y:
            out.add(f"{prefix}{key}")
    return out


def test_the_beta5_comparison_and_its_ablation_are_issue_45s_grids():
    compare = load_sweep(SWEEPS / "compare-beta5.yaml")
    ablation = load_sweep(SWEEPS / "ablation-m1-beta5.yaml")
    assert Counter(r.key for r in compare.runs) == {"pl-k4-m4": 15, "bt-kwise-k4-m4": 15, "bt-pairwise-m4": 15,
                                                    "rl-vlm-f-m4": 3}
    assert {r.run_id for r in compare.runs if r.method == "rl-vlm-f"} == {
        f"drawer-open/rl-vlm-f-m4/seed{s}" for s in (0, 1, 2)}
    assert {(r.task, r.seed) for r in compare.runs} == {
        (t, s) for t in ("drawer-open", "door-close", "button-press") for s in range(5)}
    assert Counter(r.key for r in ablation.runs) == {"pl-k3-m1": 5, "bt-kwise-k3-m1": 5}
    assert {r.task for r in ablation.runs} == {"drawer-open"}
    assert compare.default_out() == ablation.default_out() == Path("runs/compare-beta5")  # one report for both
    paper = get_preset("paper")
    for run in compare.runs + ablation.runs:
        cfg = run.config
        assert (cfg.teacher.kind, cfg.teacher.beta, cfg.teacher.equal_threshold) == ("sim", 5.0, None)
        assert cfg.reward.logit_scale == 10.0 and cfg.env.image_size == cfg.reward.image_size == 64
        assert (cfg.env.init_states, cfg.env.hand_init, cfg.eval.starts) == \
               (paper.env.init_states, paper.env.hand_init, paper.eval.starts)
        assert cfg.loop.total_steps == 100_000 and cfg.loop.warmup_iterations == 18
    by_id = {r.run_id: r.config.to_dict() for r in compare.runs}
    for seed in (0, 1, 2):  # RL-VLM-F's run is BT-Pairwise's with another method (docs/teachers.md)
        assert _differing_fields(by_id[f"drawer-open/rl-vlm-f-m4/seed{seed}"],
                                 by_id[f"drawer-open/bt-pairwise-m4/seed{seed}"]) == {"loop.method"}
    pl = by_id["drawer-open/pl-k4-m4/seed0"]
    for run in ablation.runs:  # the ablation differs from the comparison only where the grid says
        assert _differing_fields(run.config.to_dict(), pl) <= {"loop.method", "loop.k", "loop.m", "loop.seed"}
    requests = {r.key: estimate_run(r.config).requests for r in compare.runs + ablation.runs}
    assert requests == {"pl-k4-m4": 728, "bt-kwise-k4-m4": 728, "bt-pairwise-m4": 728, "rl-vlm-f-m4": 1456,
                        "pl-k3-m1": 182, "bt-kwise-k3-m1": 182}  # the paper's 182, 728 and 1,456 calls

def test_method_entries_carry_their_own_axes_and_queryless_runs_are_not_duplicated():
    spec = parse_sweep(base(methods=[{"method": "pl", "k": [3, 5]}, "bt-kwise", "oracle"], k=4, m=[1, 2],
                            sampling=["uniform", "state-diverse"], seeds=[0, 1]))
    keys = Counter(r.key for r in spec.runs)
    assert keys["oracle"] == 2  # once per seed, whatever M and sampling
    assert {k for k in keys if k.startswith("pl-")} == {
        "pl-k3-m1", "pl-k3-m2", "pl-k5-m1", "pl-k5-m2",
        "pl-k3-m1-state-diverse", "pl-k3-m2-state-diverse", "pl-k5-m1-state-diverse", "pl-k5-m2-state-diverse"}
    assert {k for k in keys if k.startswith("bt-kwise")} >= {"bt-kwise-k4-m1", "bt-kwise-k4-m2-state-diverse"}
    assert len(spec.runs) == (8 + 4 + 1) * 2


def test_extra_overrides_apply_after_the_files():
    spec = parse_sweep({**base(), "overrides": {"loop.total_steps": 5000}},
                       extra_overrides={"loop.total_steps": 2000, "teacher.kind": "sim"})
    assert spec.runs[0].config.loop.total_steps == 2000
    assert spec.runs[0].config.log.progress_bar is True  # progress lines, into the run's sweep.log


def test_a_blocks_overrides_apply_to_its_runs_only_and_the_command_line_still_wins():
    data = {"preset": "paper", "overrides": {"loop.total_steps": 5000, "reward.logit_scale": 2.0}, "grid": [
        {"tasks": ["drawer-open"], "methods": ["oracle"], "seeds": [0]},
        {"tasks": ["drawer-open"], "methods": [{"method": "pl", "k": [4]}], "seeds": [0],
         "overrides": {"reward.logit_scale": 10.0, "loop.total_steps": 3000}},
    ]}
    runs = {r.run_id: r.config for r in parse_sweep(data).runs}
    assert runs["drawer-open/oracle/seed0"].reward.logit_scale == 2.0
    assert runs["drawer-open/oracle/seed0"].loop.total_steps == 5000
    assert runs["drawer-open/pl-k4-m4/seed0"].reward.logit_scale == 10.0
    assert runs["drawer-open/pl-k4-m4/seed0"].loop.total_steps == 3000
    runs = {r.run_id: r.config for r in parse_sweep(data, extra_overrides={"loop.total_steps": 700}).runs}
    assert {c.loop.total_steps for c in runs.values()} == {700}
    assert runs["drawer-open/pl-k4-m4/seed0"].reward.logit_scale == 10.0


def test_one_run_listed_by_two_blocks_with_different_overrides_is_refused():
    data = {"preset": "paper", "grid": [
        {"tasks": ["door-close"], "methods": ["oracle"], "seeds": [0]},
        {"tasks": ["door-close"], "methods": ["oracle"], "seeds": [0, 1], "overrides": {"sac.batch_size": 128}},
    ]}
    with pytest.raises(ConfigError) as err:
        parse_sweep(data)
    assert err.value.field_name == "grid[1].overrides"
    assert "door-close/oracle/seed0" in str(err.value) and "sac.batch_size" in str(err.value)
    data["grid"][1]["overrides"] = {}  # the same run twice with the same settings is one run
    assert [r.run_id for r in parse_sweep(data).runs] == ["door-close/oracle/seed0", "door-close/oracle/seed1"]


def test_config_keys_round_trip():
    for key in ("pl-k4-m4", "bt-kwise-k3-m1-state-diverse", "bt-pairwise-m4", "rl-vlm-f-m8", "oracle"):
        method, k, m, sampling = parse_config_key(key)
        assert config_key(method, k, m, sampling) == key
    assert parse_config_key("rl-vlm-f-m4") == ("rl-vlm-f", None, 4, "uniform")
    with pytest.raises(ConfigError, match="'plx-k4'"):
        parse_config_key("plx-k4")
    with pytest.raises(ConfigError, match="K only for"):
        parse_config_key("bt-pairwise-k3-m4")
    with pytest.raises(ConfigError, match="sampling suffix"):
        parse_config_key("pl-k3-m1-clever")


@pytest.mark.parametrize("data, field, hint", [
    ({**base(), "grdi": {}}, "grdi", "a key from"),
    (base(method=["pl"]), "grid.method", "a key from"),
    (base(methods=["pl", "ppo"]), "grid.methods[1].method", "one of ['pl', 'bt-kwise', 'bt-pairwise', 'rl-vlm-f', 'oracle']"),
    (base(methods=[{"method": "bt-pairwise", "k": [3]}]), "grid.methods[0].k", "no K"),
    (base(methods=[{"method": "pl", "kk": 3}]), "grid.methods[0].kk", "a key from"),
    (base(methods=[{"k": 3}]), "grid.methods[0].method", "one of"),
    (base(tasks=["drawer-opn"]), "grid.tasks[0]", "drawer-open"),
    (base(seeds=[0, -1]), "grid.seeds[1]", "an integer >= 0"),
    (base(seeds=[]), "grid.seeds", "a non-empty list"),
    (base(m=[0]), "grid.methods[0].m[0]", "an integer >= 1"),
    (base(sampling="clever"), "grid.methods[0].sampling[0]", "one of ['uniform'"),
    ({**base(), "overrides": {"loop.k": 3}}, "overrides.loop.k", "the grid sets"),
    (base(overrides={"loop.seed": 3}), "grid.overrides.loop.seed", "the grid sets"),
    (base(overrides=[1]), "grid.overrides", "a mapping of dotted fields"),
    ({**base(), "overrides": {"loop.total_stepz": 3}}, "loop.total_stepz", "one of the fields"),
    ({**base(), "overrides": {"loop.total_steps": -5}}, "loop.total_steps", ">= 0"),
    ({**base(), "resources": {"num_gpus": -1}}, "resources.num_gpus", ">= 0"),
    ({**base(), "resources": {"gpus": 1}}, "resources.gpus", "a key from"),
    ({**base(), "max_retries": -1}, "max_retries", ">= 0"),
    ({**base(), "preset": "huge"}, "preset", "one of ['paper', 'quickstart']"),
    ({"preset": "paper"}, "grid", "a mapping"),
    ({**base(), "grid": {"tasks": ["drawer-open"], "seeds": [0]}}, "grid.methods", "a non-empty list"),
])
def test_bad_sweep_files_name_the_field_and_the_choices(data, field, hint):
    with pytest.raises(ConfigError) as err:
        parse_sweep(data)
    assert err.value.field_name == field
    assert hint in str(err.value)


def test_load_sweep_names_the_file(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("preset: paper\ngrid: {tasks: [drawer-open], seeds: [0], methods: [dpo]}\n")
    with pytest.raises(ConfigError, match=r"mine.yaml: grid.methods\[0\].method.*'dpo'"):
        load_sweep(path)
    path.write_text("grid: [unclosed\n")
    with pytest.raises(ConfigError, match="valid YAML"):
        load_sweep(path)
    with pytest.raises(ConfigError, match="an existing YAML file"):
        load_sweep(tmp_path / "missing.yaml")


def test_numbers_written_with_only_an_exponent_are_numbers(tmp_path):
    # PyYAML alone reads 3e-4 as the string "3e-4" (YAML 1.1 wants a dot), which validation refuses
    path = tmp_path / "lr.yaml"
    path.write_text(
        "preset: quickstart\noverrides: {sac.alpha_lr: 3e-4, sac.target_q_clip: 1E+9, sac.actor_lr: 1.5e-4}\n"
        "grid: {tasks: [drawer-open], seeds: [0], methods: [oracle]}\n"
    )
    (cfg,) = [run.config for run in load_sweep(path).runs]
    assert (cfg.sac.alpha_lr, cfg.sac.target_q_clip, cfg.sac.actor_lr) == (3e-4, 1e9, 1.5e-4)
    path.write_text(path.read_text().replace("3e-4", "'3e-4'"))  # quoted, it stays text and is refused
    with pytest.raises(ConfigError, match=r"sac.alpha_lr: '3e-4' \(expected a number"):
        load_sweep(path)


def test_set_values_are_yaml_with_exponent_floats_and_a_bad_one_is_named():
    from rankrl.sweep.cli import _parse_set

    assert _parse_set(["sac.alpha_lr=3e-4", "sac.init_alpha=1", "env.task=door-close", "sac.hidden=[64, 64]"]) == {
        "sac.alpha_lr": 3e-4, "sac.init_alpha": 1, "env.task": "door-close", "sac.hidden": [64, 64]
    }
    with pytest.raises(ConfigError, match=r"--set sac.hidden: '\[64' \(expected a YAML value"):
        _parse_set(["sac.hidden=[64"])
    with pytest.raises(ConfigError, match="FIELD=VALUE"):
        _parse_set(["sac.alpha_lr"])


def test_only_builds_just_the_runs_it_selects_so_their_own_settings_are_accepted():
    oracle_only = {"loop.update_schedule": "step"}  # PL refuses it: a learned reward is relabelled per iteration
    with pytest.raises(ConfigError, match=r"mt1.yaml: loop\.update_schedule.*'iteration' for loop\.method 'pl'"):
        load_sweep(SWEEPS / "mt1.yaml", oracle_only)
    spec = load_sweep(SWEEPS / "mt1.yaml", oracle_only, only=["drawer-open/oracle/seed0", "door-*/oracle/seed0"])
    assert [r.run_id for r in spec.runs] == ["drawer-open/oracle/seed0", "door-close/oracle/seed0"]
    assert all(r.config.loop.update_schedule == "step" for r in spec.runs)
    everything = load_sweep(SWEEPS / "mt1.yaml")
    assert len(everything.runs) > 2 and everything.runs[0].config == load_sweep(
        SWEEPS / "mt1.yaml", only=["drawer-open/oracle/seed0"]).runs[0].config


def test_only_matching_nothing_names_some_run_ids():
    with pytest.raises(ConfigError, match=r"--only.*e\.g\. drawer-open/oracle/seed0"):
        load_sweep(SWEEPS / "mt1.yaml", only=["drawer/*"])


def test_the_bfloat16_parity_runs_differ_from_their_float32_pairs_only_in_precision():
    varied = {r.run_id: r.config.to_dict() for r in load_sweep(SWEEPS / "varied.yaml").runs}
    parity = load_sweep(SWEEPS / "parity-bf16.yaml").runs
    assert sorted(r.run_id for r in parity) == sorted(
        f"drawer-open/{key}/seed{s}" for key in ("oracle", "pl-k4-m4") for s in (0, 1, 2))
    for run in parity:
        made, pair = run.config.to_dict(), varied[run.run_id]
        assert (made["sac"].pop("matmul_precision"), pair["sac"].pop("matmul_precision")) == ("medium", "highest")
        assert (made["reward"].pop("inference_precision"), pair["reward"].pop("inference_precision")) == (
            "bfloat16", "float32")
        for config in (made, pair):
            config["log"].pop("out", None)
        assert made == pair, run.run_id
