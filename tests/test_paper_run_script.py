"""benchmarks/paper_run.py: its FLOP counts and its projection of a whole run, against hand-computed values."""

from __future__ import annotations

import json

import pytest

from rankrl.config import get_preset
from rankrl.reward.nets import RewardCNN
from script_loader import load_script

bench = load_script("paper_run", folder="benchmarks")


def test_cnn_multiply_adds_are_the_paper_cnns_layer_by_layer():
    # 64x64: Conv(16,5,s3) -> 20x20, Conv(32,3,s2) -> 9x9, Conv(64,3,s2) -> 4x4, Conv(128,3,s2) -> 1x1, Linear(128 -> 1).
    per_layer_64 = [16 * 20 * 20 * 3 * 25, 32 * 9 * 9 * 16 * 9, 64 * 4 * 4 * 32 * 9, 128 * 1 * 1 * 64 * 9, 128]
    assert bench.conv_linear_macs(RewardCNN(64), 64) == sum(per_layer_64) == 1_222_016
    # 300x300: 99x99, 49x49, 24x24, 11x11, then Linear(128 * 11 * 11 -> 1).
    per_layer_300 = [16 * 99 * 99 * 3 * 25, 32 * 49 * 49 * 16 * 9, 64 * 24 * 24 * 32 * 9, 128 * 11 * 11 * 64 * 9, 128 * 121]
    assert bench.conv_linear_macs(RewardCNN(300), 300) == sum(per_layer_300) == 42_378_416
    assert bench.cnn_flops(64) == 2 * 1_222_016


def test_fit_flops_count_every_epoch_each_member_ran_and_the_normalisation():
    metrics = {"member_epochs": [6, 8, 10], "num_train": 10, "num_val": 3, "num_frames": 52}
    # Per epoch: 4 frames x 2 FLOPs x (3 x 10 training queries + 3 validation queries) = 264;
    # 24 member-epochs; then 3 members x 52 frames x 2 FLOPs for the statistics.
    assert bench.fit_flops(2.0, metrics, frames_per_query=4, members=3) == 24 * 264 + 3 * 52 * 2 == 6648


SCHEDULE = bench.Schedule(
    iterations=4, steps_per_iteration=10, warmup_iterations=2, buffer_capacity=25, batch_size=15,
    updates_per_iteration=10, queries_per_iteration=2, labels_per_query=0.5, eval_every=2, checkpoint_every=4,
    feedback=True,
)
COSTS = bench.UnitCosts(
    env_step=1, render_step=2, teacher_iteration=3, reward_label=7, relabel_frame=11, sac_update=13, knn_state=0.5,
    eval=17, checkpoint_frame=19, other_iteration=23,
)


def test_projection_follows_the_trainers_schedule():
    # Buffer after each iteration's collection: 10, 20, 25, 25 (capacity 25).
    got = bench.project(SCHEDULE, COSTS)
    assert got == {
        "env": 40 * 1,
        "render": 40 * 2,
        "teacher": 2 * 3,  # feedback iterations 2 and 3
        "reward_train": (1 + 2) * 7,  # 0.5 labels per query x 2 queries x 1, then x 2 feedback iterations
        "relabel": (25 + 25) * 11,
        # no updates in iteration 0 (10 < batch 15); iteration 1 is warm-up: 10 x (13 + 0.5 x 20 states)
        "sac": 10 * (13 + 0.5 * 20) + 2 * 10 * 13,
        "eval": 2 * 17,  # after iterations 1 and 3
        "checkpoint": 25 * 19,  # after iteration 3 only
        "other": 4 * 23,
    }
    assert list(got) == list(bench.ROWS)


def test_oracle_projection_has_no_feedback_phases():
    oracle = bench.project(
        bench.Schedule(**{**SCHEDULE.__dict__, "feedback": False, "queries_per_iteration": 0}), COSTS
    )
    assert oracle["teacher"] == oracle["reward_train"] == oracle["relabel"] == 0
    assert oracle["render"] == 40 * 2  # ReplayBuffer.add, which the render phase times, with or without frames
    assert oracle["sac"] == 10 * (13 + 0.5 * 20) + 2 * 10 * 13


def test_schedule_sizes_labels_and_the_warmup_buffer():
    assert [SCHEDULE.buffer_size(i) for i in range(4)] == [10, 20, 25, 25]
    assert SCHEDULE.labels(3) == 0.5 * 2 * 2
    assert SCHEDULE.warmup_mean_buffer() == 20  # iteration 0 holds less than a batch
    paper = bench.Schedule(**{**SCHEDULE.__dict__, "iterations": 200, "steps_per_iteration": 500, "warmup_iterations": 18,
                              "buffer_capacity": 100_000, "batch_size": 512})
    assert paper.warmup_mean_buffer() == pytest.approx(5_000)  # 1,000 .. 9,000 over iterations 1..17


def test_projection_line_is_the_issues_format():
    line = bench.projection_line(45.0, 20.5, threads=2, steps=100_000)
    assert line == "projected 100k-step run: 45.0 min on 2 cores (floor 20.5 min)"


def test_a_real_runs_minutes_per_phase_come_from_its_summary(tmp_path):
    seconds = {"env": 120.0, "render": 240.0, "teacher": 0.0, "reward_train": 60.0, "relabel": 30.0, "sac": 600.0,
               "eval": 90.0, "checkpoint": 6.0}
    (tmp_path / "summary.json").write_text(json.dumps({"status": "finished", "wall_seconds": seconds}))
    expected = {p: s / 60 for p, s in seconds.items()}
    assert bench.run_phase_minutes(tmp_path) == expected
    assert bench.run_phase_minutes(tmp_path / "summary.json") == expected


def test_report_prints_both_tables_beside_a_real_run(capsys):
    from rich.console import Console

    floor = bench.UnitCosts(env_step=0.5, sac_update=6.5)
    late = dict.fromkeys(bench.ROWS, 1.0)
    cell = {
        "schedule": SCHEDULE, "measured": COSTS, "floor": floor, "floors": {}, "late": late,
        "late_floor": {**dict.fromkeys(bench.ROWS, 0.0), "sac": 0.5}, "buffer_sizes": [25, 25], "labels": [1, 2],
        "timed_iterations": 2, "checkpoint_bytes": 1,
    }
    out = bench.report("PL", cell, Console(width=200), run={"sac": 3.0, "env": 1.0})
    printed = capsys.readouterr().out
    assert "one late-run iteration" in printed and "the real run's minutes" in printed and "2.00x" in printed
    assert out["projected_min"] == pytest.approx(sum(bench.project(SCHEDULE, COSTS).values()) / 60)
    assert out["projected_floor_min"] == pytest.approx((40 * 0.5 + 30 * 6.5) / 60)  # 30 updates (see above)


def test_the_cells_are_the_paper_presets_protocol():
    """The benchmark measures what a paper run is today: the preset's starts and evaluation, the sweep's PL cell."""
    preset = get_preset("paper")
    pl, oracle = bench.cell_config("pl", {}), bench.cell_config("oracle", {})
    for cfg in (pl, oracle):
        assert (cfg.env.task, cfg.loop.seed, cfg.loop.total_steps) == ("drawer-open-v3", 0, 100_000)
        assert (cfg.env.init_states, cfg.env.hand_init, cfg.eval.starts) == (
            preset.env.init_states, preset.env.hand_init, preset.eval.starts)
        assert cfg.env.image_size == cfg.reward.image_size == 64
    assert (pl.loop.method, pl.loop.k, pl.loop.m, pl.reward.logit_scale) == ("pl", 4, 4, 10)
    assert oracle.loop.method == "oracle"
