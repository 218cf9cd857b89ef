"""The loop's evaluation and warm-up, checked on the Trainer itself (spies on its env and its SAC).

* Every evaluation runs the same deterministic episodes: the same reset seeds, hence the same
  initial states, and the same returns for the same policy.
* Warm-up trains SAC on PEBBLE's state-entropy reward (k-NN distance of the reached state to the
  buffer, over a running std), not on the true or the learned reward; after warm-up SAC sees the
  method's reward.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from loop_configs import tiny_config
from rankrl.loop import EVAL_SEED_OFFSET, Trainer


def test_every_evaluation_runs_the_same_episodes(tmp_path):
    # Oracle: no rendering, so the run is quick; two 50-step iterations, an evaluation after each.
    cfg = tiny_config(**{"loop.method": "oracle", "loop.total_steps": 100, "loop.steps_per_iteration": 50, "env.max_episode_steps": 25,
                         "loop.warmup_iterations": 1, "eval.every_iterations": 1, "eval.episodes": 2,
                         "log.video_every": 0})
    trainer = Trainer(cfg, tmp_path)
    resets: list[tuple[int, np.ndarray]] = []
    reset = trainer.eval_env.reset

    def spy(*args, **kwargs):
        obs, info = reset(*args, **kwargs)
        resets.append((kwargs.get("seed"), np.array(obs, copy=True)))
        return obs, info

    trainer.eval_env.reset = spy
    try:
        evaluations = [line["eval"] for line in (trainer.step_iteration() for _ in range(cfg.iterations)) if "eval" in line]
        assert len(evaluations) == 2 and len(resets) == 2 * 2
        first, second = resets[:2], resets[2:]
        base = cfg.loop.seed + EVAL_SEED_OFFSET
        assert [s for s, _ in first] == [s for s, _ in second] == [base, base + 1]
        for (_, a), (_, b) in zip(first, second):
            np.testing.assert_array_equal(a, b)
        # the episodes differ from one another (the seeds matter), so the check above is not vacuous
        assert not np.array_equal(first[0][1], first[1][1])
        # the same policy evaluated twice: identical returns and success
        again = [trainer.run_eval(record_video=False) for _ in range(2)]
        assert again[0].mean_return == again[1].mean_return
        assert again[0].success_rate == again[1].success_rate
    finally:
        trainer.close()


@pytest.mark.parametrize("method", ["oracle", "pl"])
def test_warmup_trains_sac_on_the_state_entropy_reward(tmp_path, method):
    # Two warm-up iterations, then one with the method's reward; pl with a state reward needs no frames.
    cfg = tiny_config(**{"loop.method": method, "loop.total_steps": 150, "loop.steps_per_iteration": 50,
                         "reward.input": "state",
                         "loop.reward_scale": "none", "eval.every_iterations": 100, "log.video_every": 0})
    trainer = Trainer(cfg, tmp_path)
    k = cfg.loop.entropy_k
    seen: list[dict[str, np.ndarray]] = []
    update = trainer.sac.update

    def spy(batch):
        states = trainer.buffer.state_tensor()
        # the (k+1)-th nearest next_obs in the buffer (the 1st is the state itself), computed here
        knn = torch.cdist(batch.next_obs, states).topk(k + 1, dim=1, largest=False).values[:, k]
        seen.append({"iteration": trainer.iteration, "reward": batch.reward.numpy().copy(),
                     "knn": knn.numpy(), "next_obs": batch.next_obs.numpy().copy()})
        update(batch)

    trainer.sac.update = spy
    try:
        for _ in range(cfg.iterations):
            trainer.step_iteration()
        next_obs, gt = trainer.buffer.column("next_obs"), trainer.buffer.column("gt_reward")
        learned = trainer.buffer.column("learned_reward")
    finally:
        trainer.close()

    def stored(batch: dict[str, np.ndarray], column: np.ndarray) -> np.ndarray:
        """The buffer's ``column`` at each transition of the batch (matched by its next_obs)."""
        rows = [np.flatnonzero((next_obs == o).all(axis=1))[0] for o in batch["next_obs"]]
        return column[rows]

    warmup = [b for b in seen if b["iteration"] < cfg.loop.warmup_iterations]
    after = [b for b in seen if b["iteration"] >= cfg.loop.warmup_iterations]
    assert warmup and after
    for batch in warmup:
        reward, knn = batch["reward"], batch["knn"]
        assert (knn > 0).all()
        # entropy reward = k-NN distance / one running std per batch: a single positive ratio
        ratio = reward / knn
        np.testing.assert_allclose(ratio, ratio[0], rtol=1e-4)
        assert ratio[0] > 0
        assert not np.allclose(reward, stored(batch, gt), atol=1e-3)
        assert not np.allclose(reward, stored(batch, learned), atol=1e-3)
    reference = gt if method == "oracle" else learned
    for batch in after:
        np.testing.assert_allclose(batch["reward"], stored(batch, reference), rtol=1e-5, atol=1e-6)


def test_collect_reports_the_mean_return_of_the_episodes_that_ended(tmp_path):
    # CartPole under a near-random policy falls within tens of steps, so one 200-step iteration holds several episodes.
    cfg = tiny_config(**{"env.task": "cartpole", "env.init_states": "random", "loop.method": "oracle",
                         "loop.total_steps": 400, "loop.steps_per_iteration": 200, "loop.warmup_iterations": 1,
                         "eval.every_iterations": 100, "log.video_every": 0})
    trainer = Trainer(cfg, tmp_path)
    steps: list[tuple[float, bool]] = []
    step = trainer.env.step

    def spy(action):
        out = step(action)
        steps.append((float(out[1]), bool(out[2] or out[3])))
        return out

    trainer.env.step = spy
    try:
        line = trainer.collect()
    finally:
        trainer.close()
    returns, current = [], 0.0
    for reward, ended in steps:
        current += reward
        if ended:
            returns.append(current)
            current = 0.0
    assert len(steps) == 200 and len(returns) >= 2
    assert line["episodes"] == len(returns) + (0 if steps[-1][1] else 1)
    assert line["episode_return"] == pytest.approx(np.mean(returns))
    assert line["episode_return"] < sum(r for r, _ in steps)  # not the iteration's total, as before


def _update_times(trainer: Trainer) -> list[int]:
    """Spy on SAC's updates: the buffer's size at each one."""
    times: list[int] = []
    update = trainer.sac.update

    def spy(batch):
        times.append(trainer.buffer.size)
        update(batch)

    trainer.sac.update = spy
    return times


@pytest.mark.parametrize("rate", [1.0, 0.5])
def test_the_step_schedule_learns_after_every_step(tmp_path, rate):
    # An Oracle without warm-up: 3 iterations of 50 steps, learning from the 32nd transition on.
    cfg = tiny_config(**{"loop.method": "oracle", "loop.update_schedule": "step", "sac.updates_per_step": rate,
                         "loop.total_steps": 150, "loop.steps_per_iteration": 50, "loop.warmup_iterations": 0,
                         "eval.every_iterations": 100, "log.video_every": 0})
    trainer = Trainer(cfg, tmp_path)
    times = _update_times(trainer)
    try:
        lines = [trainer.step_iteration() for _ in range(3)]
    finally:
        trainer.close()
    batch = cfg.sac.batch_size
    every = int(round(1 / rate))
    # one update after each step once the buffer holds a batch (every second step at rate 0.5)
    assert times == [t for t in range(batch, 151) if t % every == 0]
    assert [line["sac"]["updates"] for line in lines] == [
        sum(1 for t in times if t <= 50 * (i + 1)) for i in range(3)
    ]


def test_the_iteration_schedule_learns_after_the_trajectory(tmp_path):
    cfg = tiny_config(**{"loop.method": "oracle", "loop.total_steps": 150, "loop.steps_per_iteration": 50,
                         "loop.warmup_iterations": 0, "eval.every_iterations": 100, "log.video_every": 0})
    assert cfg.loop.update_schedule == "iteration"
    trainer = Trainer(cfg, tmp_path)
    times = _update_times(trainer)
    try:
        for _ in range(3):
            trainer.step_iteration()
    finally:
        trainer.close()
    assert times == [50] * 50 + [100] * 50 + [150] * 50


def test_the_step_schedule_resets_the_critic_before_it_learns(tmp_path):
    # The first feedback iteration's updates must be made by the fresh critic, not the warm-up's.
    cfg = tiny_config(**{"loop.method": "oracle", "loop.update_schedule": "step", "loop.total_steps": 100,
                         "loop.steps_per_iteration": 50, "loop.warmup_iterations": 1, "eval.every_iterations": 100, "log.video_every": 0})
    trainer = Trainer(cfg, tmp_path)
    events: list[str] = []
    reset, update = trainer.sac.reset_critic, trainer.sac.update
    trainer.sac.reset_critic = lambda: (events.append("reset"), reset())[1]
    trainer.sac.update = lambda batch: (events.append(f"update {trainer.iteration}"), update(batch))[1]
    try:
        for _ in range(2):
            trainer.step_iteration()
    finally:
        trainer.close()
    assert events.index("reset") + 1 == events.index("update 1")
    assert events.count("reset") == 1 and "update 0" in events


def test_the_step_schedule_is_refused_for_a_learned_reward():
    from rankrl.validation import validate
    from rankrl.errors import ConfigError

    with pytest.raises(ConfigError, match=r"loop\.update_schedule.*'iteration' for loop\.method 'pl'"):
        validate(tiny_config(**{"loop.update_schedule": "step"}))
    with pytest.raises(ConfigError, match=r"loop\.update_schedule.*\['iteration', 'step'\]"):
        validate(tiny_config(**{"loop.method": "oracle", "loop.update_schedule": "episode"}))
