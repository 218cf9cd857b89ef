"""The training loop end to end: every method, the order of the steps, relabeling, the spend cap, outputs."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

from loop_configs import STATE_RUN, record_answers, tiny_config
from rankrl.checkpoint import latest_checkpoint
from rankrl.config import TrainConfig, replace
from rankrl.loop import Trainer, train
from rankrl.methods import method_spec
from rankrl.validation import validate

SUMMARY_KEYS = {
    "final_success_rate",
    "env_steps",
    "teacher_requests",
    "input_tokens",
    "output_tokens",
    "estimated_cost",
    "discarded_queries",
    "label_kendall_tau",
    "wall_seconds",
    "status",
}


def _lines(run_dir):
    return [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]


@pytest.mark.parametrize("method", ["pl", "bt-kwise", "bt-pairwise", "rl-vlm-f", "oracle"])
def test_every_method_runs_end_to_end(tmp_path, method):
    cfg = tiny_config(**{"loop.method": method})
    summary = train(cfg, tmp_path)

    assert summary["status"] == "finished"
    assert SUMMARY_KEYS <= set(summary)
    assert summary["env_steps"] == 600 and summary["iterations"] == 6
    assert set(summary["wall_seconds"]) >= {"env", "render", "teacher", "reward_train", "relabel", "sac"}

    lines = _lines(tmp_path)
    assert [line["iteration"] for line in lines] == list(range(6))
    assert [line["phase"] for line in lines] == ["warmup"] * 2 + ["feedback"] * 4
    # the policy's own trajectories, after warm-up, as its log records them
    assert summary["training_trajectories"] == 4
    assert summary["training_successes"] == sum(line["episode_success"] > 0 for line in lines[2:])
    assert all("feedback" not in line for line in lines[:2])  # no teacher during warm-up

    feedback_iterations, m = 4, 2
    expected_requests = feedback_iterations * m * method_spec(method).calls_per_label
    assert summary["teacher_requests"] == expected_requests
    if method == "oracle":
        assert summary["labels"] == 0 and "reward" not in lines[-1]
    else:
        # the rational teacher answers every query but those whose frames all look alike (weak ties)
        assert summary["labels"] + summary["abstained_queries"] == feedback_iterations * m
        assert summary["labels"] >= 1
        assert lines[-1]["dataset"]["labels"] == summary["labels"]
        refits = [line["reward"] for line in lines if "reward" in line]  # iterations that stored labels
        assert refits and refits[-1]["val_accuracy"] is not None
        assert summary["label_kendall_tau"] == pytest.approx(1.0)  # rational teacher agrees with ground truth

    with (tmp_path / "eval.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["env_step"]) for r in rows] == [300, 600]
    assert {"success_rate", "success_rate_final", "mean_return", "mean_final_progress"} <= set(rows[0])
    assert summary["final_success_rate"] == float(rows[-1]["success_rate"])

    # the run saves its validated configuration, and leaves the caller's alone
    assert TrainConfig.load(tmp_path / "config.json") == replace(validate(cfg), log={"out": str(tmp_path)})
    assert cfg == tiny_config(**{"loop.method": method})
    assert json.loads((tmp_path / "summary.json").read_text())["env_steps"] == 600
    assert latest_checkpoint(tmp_path).name == "ckpt-00006"  # the last iteration too, for an extension
    assert any(p.name.startswith("events.out.tfevents") for p in (tmp_path / "tb").iterdir())
    videos = sorted((tmp_path / "videos").glob("*.gif"))
    assert [v.name for v in videos] == ["iter00003.gif", "iter00006.gif"]
    assert all(v.stat().st_size > 1000 for v in videos)


def test_critic_is_reset_once_after_warmup(tmp_path):
    trainer = Trainer(tiny_config(), tmp_path)
    try:
        lines = [trainer.step_iteration() for _ in range(4)]
    finally:
        trainer.close()
    assert [bool(line.get("critic_reset")) for line in lines] == [False, False, True, False]


def test_relabel_covers_every_transition_after_the_buffer_wraps(tmp_path):
    cfg = tiny_config(**{"loop.buffer_capacity": 250, "loop.total_steps": 700})
    trainer = Trainer(cfg, tmp_path)
    try:
        for _ in range(cfg.iterations):
            trainer.step_iteration()
        buf = trainer.buffer
        assert buf.total_added == 700 and buf.size == 250
        # every stored transition carries the current model's reward: the slots written
        # before the write index (the newest) and after it (the oldest) alike
        slots = buf.valid_slots()
        expected = trainer.reward_model.predict(trainer.frames.reward_frames(slots))
        np.testing.assert_allclose(buf.column("learned_reward"), expected, rtol=1e-5, atol=1e-5)
        # labels of frames the buffer has overwritten are still trained on
        evicted = ~buf.is_live(trainer.dataset.uids())
        assert evicted.any()
        assert trainer.reward_metrics["num_train"] + trainer.reward_metrics["num_val"] == len(trainer.dataset)
    finally:
        trainer.close()


def test_spend_cap_stops_querying_and_the_run_finishes(tmp_path):
    # ties broken at random: every answered request is a label, none abstains
    cfg = tiny_config(**{"teacher.max_requests": 3, "teacher.ties": "random"})
    summary = train(cfg, tmp_path)
    assert summary["status"] == "finished" and summary["env_steps"] == 600
    assert summary["teacher_requests"] == 3
    assert summary["budget_exhausted"] is True
    assert summary["labels"] == 3
    notices = [line["notice"] for line in _lines(tmp_path) if "notice" in line]
    assert len(notices) == 1 and "spend cap" in notices[0]


def test_state_reward_and_sampling_options_run(tmp_path):
    random_ties = {"teacher.ties": "random"}  # every query becomes a label
    cfg = tiny_config(
        **{"reward.input": "state", "loop.sampling": "state-diverse", "loop.method": "bt-kwise", **random_ties}
    )
    summary = train(cfg, tmp_path)
    assert summary["labels"] == 8
    cfg = tiny_config(**{"loop.sampling": "entropy", "loop.k": 4, **random_ties})
    summary = train(cfg, tmp_path / "entropy")
    assert summary["labels"] == 8


@pytest.mark.parametrize("method", ["oracle", "pl"])
@pytest.mark.parametrize("scale", ["bound", "none"])
def test_sac_sees_rewards_divided_by_their_bound(tmp_path, method, scale):
    """``loop.reward_scale = bound``: the Oracle's Meta-World reward / 10, the learned reward / its clip."""
    cfg = tiny_config(
        **{"loop.method": method, "loop.reward_scale": scale, "loop.total_steps": 200, "loop.warmup_iterations": 0}
    )
    trainer = Trainer(cfg, tmp_path)
    seen = []
    column = "gt_reward" if method == "oracle" else "learned_reward"
    update = trainer.sac.update

    def spy(batch):
        seen.append(batch.reward.clone())
        update(batch)

    trainer.sac.update = spy
    try:
        for _ in range(cfg.iterations):
            trainer.step_iteration()
            if seen:
                break
        rewards = trainer.buffer.column(column)
    finally:
        trainer.close()
    bound = 10.0 if method == "oracle" else cfg.reward.reward_clip
    factor = 1.0 / bound if scale == "bound" else 1.0
    assert trainer.reward_scale == pytest.approx(factor)
    got = np.concatenate([s.numpy() for s in seen])
    assert got.size > 0
    if scale == "bound":
        assert np.abs(got).max() <= 1.0 + 1e-6
    # every reward SAC saw is a stored reward times the factor
    assert np.isin(np.round(got / factor, 4), np.round(rewards, 4)).all()


def test_evaluating_more_often_does_not_change_training(tmp_path):
    # Evaluation has its own env and seeds, and the deterministic policy draws no
    # randomness, so how often a run is evaluated must not move what it learns.
    weights = []
    for every in (1, 100):
        cfg = tiny_config(**{"eval.every_iterations": every, "loop.total_steps": 400, "log.video_every": 0})
        trainer = Trainer(cfg, tmp_path / f"every{every}")
        try:
            for _ in range(cfg.iterations):
                trainer.step_iteration()
            weights.append({k: v.clone() for k, v in trainer.sac.actor.state_dict().items()})
        finally:
            trainer.close()
    assert weights[0].keys() == weights[1].keys()
    for name in weights[0]:
        assert torch.equal(weights[0][name], weights[1][name]), name


def test_every_method_at_one_seed_evaluates_from_the_same_distinct_starts(tmp_path):
    from rankrl.loop import EVAL_SEED_OFFSET

    def eval_starts(method: str, seed: int) -> np.ndarray:
        cfg = tiny_config(**{"loop.method": method, "loop.seed": seed, "env.init_states": "fixed"})
        trainer = Trainer(cfg, tmp_path / f"{method}-{seed}")
        try:
            return np.array([trainer.eval_env.reset(seed=seed + EVAL_SEED_OFFSET + i)[0][4:7] for i in range(6)])
        finally:
            trainer.close()

    oracle = eval_starts("oracle", 1)
    assert np.array_equal(oracle, eval_starts("pl", 1))
    assert len({tuple(row) for row in oracle.round(6)}) == 6  # fixed training start, varied evaluation
    assert not np.allclose(oracle, eval_starts("oracle", 2))


def _numbers(run_dir):
    """Every logged number but the wall-clock ones."""
    out = []
    for line in _lines(run_dir):
        line = {k: v for k, v in line.items() if k not in ("timings", "wall_seconds")}
        if "reward" in line:
            line["reward"] = {k: v for k, v in line["reward"].items() if "seconds" not in k}
        if "teacher" in line:
            line["teacher"] = {k: v for k, v in line["teacher"].items() if "latency" not in k}
        out.append(line)
    return out


def test_async_feedback_adds_each_iterations_labels_to_the_next_fit(tmp_path):
    cfg = tiny_config(**{"loop.async_feedback": True})
    summary = train(cfg, tmp_path / "async")
    rounds = [line["feedback"] for line in _lines(tmp_path / "async") if line["phase"] == "feedback"]
    # 4 feedback iterations, M = 2: the first waits for its own answers, each later one stores the
    # previous one's, and the last draws none (no fit could use them)
    assert [r["queries"] for r in rounds] == [2, 0, 2, 2]
    assert [r.get("queries_issued") for r in rounds] == [None, 2, 2, 0]
    assert summary["teacher"]["queries"] == 6
    # a slow teacher changes when answers arrive, never which labels reach which fit
    slow = train(tiny_config(**{"loop.async_feedback": True, "teacher.latency_s": 0.3}), tmp_path / "slow")
    assert _numbers(tmp_path / "slow") == _numbers(tmp_path / "async")
    assert slow["final_mean_return"] == summary["final_mean_return"]


def test_async_feedback_resumes_with_the_answers_it_was_waiting_for(tmp_path):
    cfg = tiny_config(**{"loop.async_feedback": True, "log.checkpoint_every": 2})
    train(cfg, tmp_path / "whole")
    # stop after the checkpoint of iteration 3, the second feedback iteration: its queries are
    # answered (the checkpoint waited for them), not yet stored
    partial = Trainer(cfg, tmp_path / "cut")
    try:
        for _ in range(4):
            partial.step_iteration()
        assert partial._pending is not None and partial._pending.iteration == 3
    finally:
        partial.close()
    resumed = Trainer(cfg, tmp_path / "cut", resume=True)
    assert resumed._pending is not None and resumed._pending.results is not None
    resumed.run(progress_bar=False)
    assert _numbers(tmp_path / "cut") == _numbers(tmp_path / "whole")


def test_the_summarys_label_agreement_is_the_teachers_on_the_frames_it_was_shown(tmp_path):
    """summary.json's label_pairwise_accuracy: per answered query, the fraction of its pairs of frames of
    different progress that the answer orders as the progress does; then the mean over those queries."""
    cfg = tiny_config(**{**STATE_RUN, "loop.method": "bt-kwise", "teacher.beta": 5.0})
    trainer = Trainer(cfg, tmp_path)
    asked = record_answers(trainer)
    summary = trainer.run(progress_bar=False)
    accuracies = []
    for query, result in asked:
        position = {frame: rank for rank, frame in enumerate(result.ranking)}
        progress = query.progress
        right = wrong = 0
        for i in range(len(progress)):
            for j in range(len(progress)):
                if progress[i] - progress[j] > 1e-6:  # frame i is truly ahead of frame j
                    right += position[i] < position[j]
                    wrong += position[i] > position[j]
        if right + wrong:
            accuracies.append(right / (right + wrong))
    assert len(asked) == 4 * 3 and len(accuracies) >= 3  # Reach's frames often show no progress at all
    assert summary["label_pairwise_accuracy"] == pytest.approx(np.mean(accuracies))
    assert 0 < summary["label_pairwise_accuracy"] < 1  # the stochastic teacher errs on these frames
