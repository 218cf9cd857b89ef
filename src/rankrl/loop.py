"""The training loop: the paper's Algorithms 1-4 end to end.

One iteration (``loop.steps_per_iteration`` steps, one fresh trajectory):

* warm-up (Algorithm 1, the first ``loop.warmup_iterations``): collect a
  trajectory, then SAC updates on PEBBLE's state-entropy reward.  No teacher
  and no ground-truth reward.  Afterwards the critic is reset, the actor kept.
* feedback (Algorithms 2-4): collect a trajectory, then in this order
  1. issue M queries of K (or 2) distinct buffer frames,
  2. get the teacher's answers (concurrently),
  3. add the labels to the preference dataset,
  4. refit the reward model on all labels,
  5. relabel every stored transition with the new reward model,
  6. run the SAC updates on the learned reward.
* Oracle: the same loop on Meta-World's ground-truth reward, with no teacher.

Everything a resumed run needs is checkpointed every ``log.checkpoint_every``
iterations; see :mod:`rankrl.checkpoint`.
"""

from __future__ import annotations

import dataclasses
import math
import random
import time
from collections import defaultdict
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Optional

import numpy as np
import torch

from rankrl import feedback
from rankrl.buffer.frames import FrameStore
from rankrl.buffer.replay import ReplayBuffer
from rankrl.checkpoint import load_checkpoint, save_checkpoint
from rankrl.config import TrainConfig, replace
from rankrl.devices import resolve_device
from rankrl.envs import make_env
from rankrl.envs.tasks import prompt_cue
from rankrl.evaluation import EvalResult, evaluate, evaluation_env_config, write_video
from rankrl.methods import method_spec
from rankrl.progress import TrainProgress
from rankrl.provenance import extend_history, provenance
from rankrl.resume import capture_rng, extension_record, open_run, restore_rng, resume_checkpoint
from rankrl.reward import PreferenceDataset, RewardModel, kendall_tau
from rankrl.rl.entropy import StateEntropyReward, intrinsic_batch
from rankrl.rl.sac import SAC
from rankrl.run_names import run_name
from rankrl.runlog import RunLog, feedback_without_labels, read_metrics, training_successes
from rankrl.teachers import make_teacher
from rankrl.teachers.base import Query, TeacherResult, got_no_answer, summarize, teacher_stalled
from rankrl.validation import validated

PHASES = ("env", "render", "teacher", "reward_train", "relabel", "sac", "eval", "checkpoint")
EVAL_SEED_OFFSET = 1_000_003
"""Evaluation episodes use seeds far from the training episodes' seeds."""


def default_run_dir(cfg: TrainConfig) -> Path:
    """``runs/<run name>`` (:func:`rankrl.run_names.run_name`), where a run goes without ``log.out``."""
    return Path("runs") / run_name(cfg)


class PhaseTimer:
    """Wall-clock seconds per phase, for the iteration and for the whole run."""

    def __init__(self) -> None:
        self.total: dict[str, float] = defaultdict(float)
        self.current: dict[str, float] = defaultdict(float)

    @contextmanager
    def __call__(self, phase: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            elapsed = time.perf_counter() - start
            self.current[phase] += elapsed
            self.total[phase] += elapsed

    def pop_iteration(self) -> dict[str, float]:
        out = {p: round(self.current.get(p, 0.0), 4) for p in PHASES}
        self.current = defaultdict(float)
        return out


@dataclass
class PendingFeedback:
    """Queries handed to the teacher, what the reward model will read for their frames (taken when
    they were drawn: the buffer may overwrite the frames before the answers come), the iteration
    that drew them and, once known, the answers."""

    queries: list[Query]
    inputs: dict[int, Any]
    iteration: int
    results: Optional[list[TeacherResult]] = None

    def state_dict(self) -> dict[str, Any]:
        return {
            "queries": [dataclasses.asdict(q) for q in self.queries],
            "inputs": self.inputs,
            "iteration": self.iteration,
            "results": None if self.results is None else [r.to_dict() for r in self.results],
        }

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> "PendingFeedback":
        results = state["results"]
        return cls(
            [Query(**q) for q in state["queries"]], dict(state["inputs"]), int(state["iteration"]),
            None if results is None else [TeacherResult(**r) for r in results],
        )


class Trainer:
    """Owns every part of one run and steps through its iterations.

    Building it makes the environments, the buffer, SAC and (for a method with a
    teacher) the reward model, the preference dataset and the teacher, and opens
    the run log; with ``resume`` it then restores the newest complete checkpoint.
    :meth:`run` runs the remaining iterations; :func:`train` adds the run
    directory's lock and overwrite rules and is what callers normally use.

    Args:
        cfg: the run's configuration (validated here).
        run_dir: the run directory (created; its files are listed in docs/architecture.md).
        resume: continue from the newest complete checkpoint in ``run_dir``.

    Raises:
        ConfigError: ``cfg`` does not validate, or a part rejects it (a device that is
            unavailable, a teacher that cannot start).
        RunDirError: ``resume`` and ``run_dir`` holds no complete checkpoint.
    """

    def __init__(self, cfg: TrainConfig, run_dir: Path, resume: bool = False):
        self.cfg = cfg = validated(cfg)
        self.run_dir = Path(run_dir)
        self.method = cfg.loop.method
        self.spec = method_spec(self.method)
        self.seed = cfg.loop.seed
        self.n_iterations = cfg.iterations
        self.device = resolve_device(cfg.sac.device, "sac.device")
        random.seed(self.seed)
        np.random.seed(self.seed % 2**32)
        torch.manual_seed(self.seed)
        self.rng = np.random.default_rng(self.seed)

        self.env = make_env(cfg.env.task, self.seed, cfg.env)
        # Evaluation starts per eval.starts; under "training" with mt1, the run's seed draws the one pool both share.
        self.eval_env = make_env(
            cfg.env.task, self.seed + EVAL_SEED_OFFSET, evaluation_env_config(cfg.env, cfg.eval.starts), pool_seed=self.seed
        )
        obs_dim = int(np.prod(self.env.observation_space.shape))
        act_dim = int(np.prod(self.env.action_space.shape))
        self.uses_teacher = self.spec.uses_teacher
        # Frames are rendered whenever a teacher or an image reward will look at them.
        # The Oracle never does, so it skips rendering (videos come from evaluation).
        self.needs_frames = self.uses_teacher and (cfg.reward.input == "image" or cfg.teacher.kind != "sim")
        capacity = cfg.loop.buffer_capacity
        self.frames = (
            FrameStore(
                capacity, cfg.env.image_size, cfg.reward.image_size, cfg.loop.jpeg_quality,
                reward_device=resolve_device(cfg.reward.device, "reward.device"),
            )
            if self.needs_frames
            else None
        )
        self.buffer = ReplayBuffer(capacity, obs_dim, act_dim, self.frames, device=self.device)
        self.sample_gen = torch.Generator(device=self.device).manual_seed(self.seed + 2)
        self.sac = SAC(
            obs_dim,
            act_dim,
            cfg.sac,
            action_low=self.env.action_space.low,
            action_high=self.env.action_space.high,
            seed=self.seed,
        )
        self.entropy = StateEntropyReward(k=cfg.loop.entropy_k)
        self.reward_scale = self._reward_scale()
        self.reward_model = None
        self.dataset = None
        self.teacher = None
        if self.uses_teacher:
            self.reward_model = RewardModel(cfg.reward, obs_dim=obs_dim, seed=self.seed)
            self.dataset = PreferenceDataset()
            self.teacher = make_teacher(cfg.teacher, cfg.env.task, self.seed, self.run_dir)
        self.cue = prompt_cue(cfg.env.task)
        self.timer = PhaseTimer()
        self.iteration = 0
        self.env_step = 0
        self.last_eval: Optional[EvalResult] = None
        self.reward_metrics: dict[str, Any] = {}
        self.reward_fitted = False
        self.budget_notice_logged = False
        self._pending: Optional[PendingFeedback] = None
        """loop.async_feedback: queries being answered in the background, stored next iteration."""
        self._pending_future: Optional[Future] = None
        self._counters_before_pending: dict[str, Any] = {}
        self._executor: Optional[ThreadPoolExecutor] = None
        self.unanswered: list[list[Any]] = []  # the results of the latest feedback iterations that got no answer

        start_iteration = None
        self.provenance: list[dict[str, Any]] = []
        self.extensions: list[dict[str, int]] = []
        self.resume_notes: list[str] = []
        if resume:
            ckpt, self.resume_notes = resume_checkpoint(self.run_dir, cfg.log.checkpoint_every)
            self._restore(ckpt)
            start_iteration = self.iteration
        self.provenance = extend_history(self.provenance, provenance())
        self.log = RunLog(self.run_dir, cfg.log, cfg.to_dict(), resume_iteration=start_iteration)
        self.resume_notes += self.log.notes

    @property
    def in_warmup(self) -> bool:
        """Whether the current iteration is one of the warm-up's (Algorithm 1)."""
        return self.iteration < self.cfg.loop.warmup_iterations

    def _reward_scale(self) -> float:
        """The factor SAC's rewards are multiplied by (``loop.reward_scale``): 1 / the reward's bound."""
        if self.cfg.loop.reward_scale == "none":
            return 1.0
        bound = self.cfg.reward.reward_clip if self.spec.learns_reward else self.env.reward_bound
        return 1.0 / float(bound)

    # ------------------------------------------------------------------ collection

    def _policy(self, deterministic: bool):
        return lambda obs: self.sac.act(obs, deterministic=deterministic)

    def collect(self) -> dict[str, float]:
        """One fresh trajectory of ``steps_per_iteration`` steps into the buffer (Algorithm 1/4, line 2).

        When episodes end inside the iteration (CartPole falls, or a short
        ``env.max_episode_steps``), the env is reset and collection goes on.  The
        returned ``episode_return`` is then the mean over the episodes that ended in
        the iteration (the one cut off by the iteration's end counts only when no
        other ended), ``episode_success`` whether any of them succeeded, and
        ``episodes`` how many began.  With ``loop.update_schedule = step`` SAC also learns
        after every step (:meth:`sac_updates` then only reports).
        """
        cfg = self.cfg.loop
        warmup = self.in_warmup
        per_step = cfg.update_schedule == "step"
        episode_seed = self.seed * 100_000 + self.iteration
        with self.timer("env"):
            obs, _ = self.env.reset(seed=episode_seed)
        ret, success, progress = 0.0, 0.0, 0.0
        ended_returns: list[float] = []
        episodes = 1
        for t in range(cfg.steps_per_iteration):
            with self.timer("env"):
                if self.env_step < cfg.random_steps:
                    action = self.rng.uniform(self.env.action_space.low, self.env.action_space.high).astype(np.float32)
                else:
                    action = self.sac.act(obs, deterministic=False)
                next_obs, reward, terminated, truncated, info = self.env.step(action)
            with self.timer("render"):
                frame = self.env.render_frame() if self.needs_frames else None
                self.buffer.add(obs, action, next_obs, terminated, info["progress"], reward, frame)
            self.env_step += 1
            if per_step:
                self._update_sac(warmup, self._updates_after_step())
            ret += float(reward)
            success = max(success, float(info.get("success", 0.0)))
            progress = float(info["progress"])
            obs = next_obs
            if terminated or truncated:
                ended_returns.append(ret)
                ret = 0.0
                if t + 1 < cfg.steps_per_iteration:
                    episodes += 1
                    with self.timer("env"):
                        obs, _ = self.env.reset(seed=episode_seed + 7_919 * (t + 1))
        mean_return = float(np.mean(ended_returns)) if ended_returns else ret
        return {"episode_return": mean_return, "episode_success": success, "episode_final_progress": progress,
                "episodes": float(episodes)}

    # ------------------------------------------------------------------ feedback

    def _inputs(self, uids: list[int]) -> Any:
        slots = self.buffer.uid_to_slot(np.asarray(uids))
        if self.cfg.reward.input == "image":
            return self.frames.jpegs(slots)
        return self.buffer.states(slots)

    def _reward_inputs(self, slots: np.ndarray) -> Any:
        if self.cfg.reward.input == "image":
            return self.frames.reward_frames(slots)
        return self.buffer.states(slots)

    def _query_jpegs(self, uids: np.ndarray) -> list[bytes]:
        """JPEG bytes of frames for the teacher; without rendered frames (state reward and the
        simulated teacher, which ranks by progress alone) the images are empty placeholders."""
        if self.frames is None:
            return [b""] * len(uids)
        return self.frames.jpegs(self.buffer.uid_to_slot(np.asarray(uids)))

    def _member_scores(self, slots: np.ndarray) -> np.ndarray:
        return self.reward_model.member_scores(self._reward_inputs(np.asarray(slots)))

    def feedback_round(self) -> dict[str, Any]:
        """Algorithms 2-3: M queries, the teacher's answers, the dataset update.

        With ``loop.async_feedback`` the queries drawn now are answered in the background while
        this iteration trains, and the labels stored now are the previous iteration's
        (:meth:`_feedback_async`).
        """
        if self.teacher.budget_exhausted and self._pending is None:
            return {"queries": 0, "budget_exhausted": True}
        queries = self._draw_queries() if not self.teacher.budget_exhausted else []
        if self.cfg.loop.async_feedback:
            return self._feedback_async(queries)
        with self.timer("teacher"):
            results = self.teacher.answer(queries)
        return self._store_answers(PendingFeedback(queries, self._captured_inputs(queries), self.iteration), results)

    def _draw_queries(self) -> list[Query]:
        """The iteration's M queries of K (or 2) distinct buffer frames (Algorithm 2, line 1)."""
        cfg = self.cfg.loop
        n = self.spec.frames(cfg.k)
        valid = self.buffer.valid_slots()
        slot_groups = feedback.sample_queries(
            cfg.sampling,
            valid,
            cfg.m,
            n,
            self.rng,
            pool=cfg.candidate_pool,
            member_scores=self._member_scores if self.reward_fitted else None,
            states=self.buffer.states,
        )
        uid_groups = self.buffer.slot_to_uid(slot_groups)
        progress = self.buffer.progress_of(slot_groups)
        cues = None
        if self.cue is not None:
            cues = self.cue(self.buffer.states(slot_groups.reshape(-1))).reshape(slot_groups.shape)
        return feedback.build_queries(
            self.method,
            uid_groups,
            self._query_jpegs,
            progress,
            self.cfg.env.task,
            self.iteration,
            cues,
        )

    def _captured_inputs(self, queries: list[Query]) -> dict[int, Any]:
        """What the reward model will read for each queried frame, taken from the buffer now."""
        uids = sorted({u for q in queries for u in q.uids})
        if not uids:
            return {}
        return dict(zip(uids, self._inputs(uids)))

    def _feedback_async(self, queries: list[Query]) -> dict[str, Any]:
        """``loop.async_feedback``: store the labels of the queries drawn one iteration ago, then
        hand this iteration's queries to the teacher on a background thread.

        The first feedback iteration waits for its own labels, since there is no reward to train
        on without them; the last one draws no queries, whose labels no fit could use.  Which
        labels reach which fit does not depend on the teacher's speed, so a run is as
        deterministic as a synchronous one.
        """
        stats: dict[str, Any] = {}
        last = self.iteration + 1 == self.n_iterations
        if last:
            queries = []
        if self._pending is None and len(self.dataset) == 0 and queries:  # the first feedback iteration
            with self.timer("teacher"):
                results = self.teacher.answer(queries)
            return self._store_answers(PendingFeedback(queries, self._captured_inputs(queries), self.iteration), results)
        if self._pending is not None:
            stats = self._store_answers(self._pending, self._await_pending())
        self._pending = None
        if queries:
            self._pending = PendingFeedback(queries, self._captured_inputs(queries), self.iteration)
            self._counters_before_pending = self.teacher.counters()
            self._pending_future = self._teacher_thread().submit(self.teacher.answer, queries)
        stats.setdefault("queries", 0)
        stats["queries_issued"] = len(queries)
        return stats

    def _logged_counters(self) -> dict[str, Any]:
        """The teacher's counters as of the answers the run has waited for: answers still in
        flight are left out, so that the log does not depend on how fast the teacher is."""
        if self._pending_future is not None:
            return self._counters_before_pending
        return self.teacher.counters()

    def _teacher_thread(self) -> ThreadPoolExecutor:
        if self._executor is None:
            self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="rankrl-teacher")
        return self._executor

    def _await_pending(self) -> list[TeacherResult]:
        """The answers to the pending queries, waiting for them if need be (timed as ``teacher``)."""
        assert self._pending is not None
        if self._pending.results is None:
            with self.timer("teacher"):
                self._pending.results = self._pending_future.result()
            self._pending_future = None
        return self._pending.results

    def _store_answers(self, pending: PendingFeedback, results: list[TeacherResult]) -> dict[str, Any]:
        """Add the usable answers to the dataset (Algorithm 3) and report the round."""
        self.unanswered = self.unanswered + [results] if got_no_answer(results) else []
        stats = feedback.store_labels(
            self.method, pending.queries, results, self.dataset,
            lambda uids: [pending.inputs[u] for u in uids] if self.cfg.reward.input == "image"
            else np.stack([pending.inputs[u] for u in uids]),
            pending.iteration, self.cfg.teacher.kind,
        )
        batch = summarize(results)
        audit = {k: batch[f"label_{k}"] for k in ("kendall_tau", "pairwise_accuracy", "top1_accuracy")}
        return {
            "queries": len(pending.queries),
            "labels_stored": stats.stored,
            "discarded": stats.discarded,
            "abstained": stats.abstained,
            "ties": stats.ties,
            "label_audit": audit,
            "requests": batch["teacher_requests"],
            "input_tokens": batch["input_tokens"],
            "output_tokens": batch["output_tokens"],
            "cost": batch["estimated_cost"],
            "retries": batch["retries"],
            "budget_exhausted": self.teacher.budget_exhausted,
        }

    def update_reward(self, new_labels: bool) -> dict[str, Any]:
        """Algorithm 4, lines 4-5: refit on all labels, then relabel every stored transition.

        The fit also calibrates the normalisation, on the labelled frames: a uniform
        sample of the buffer under the paper's sampling.  Without new labels (the
        spend cap was reached) the model is unchanged and only the relabel runs,
        so that the new trajectory gets rewards too.
        """
        if len(self.dataset) == 0:
            return {}
        metrics: dict[str, Any] = {}
        if new_labels or not self.reward_fitted:
            with self.timer("reward_train"):
                metrics = self.reward_model.fit(self.dataset, mode=self.spec.train_mode)
            self.reward_fitted = True
        with self.timer("relabel"):
            self.buffer.relabel(self._predict_slots, chunk=self.RELABEL_CHUNK)
        if metrics:
            metrics["reward_kendall_tau"] = self._heldout_kendall()
            self.reward_metrics = metrics
        return metrics

    RELABEL_CHUNK = 8192

    def _predict_slots(self, slots: np.ndarray) -> np.ndarray:
        """Learned rewards of buffer slots; decoding the next batch overlaps inference on this one."""
        return self.reward_model.predict_batched(self._reward_inputs, slots)

    def _heldout_kendall(self, n: int = 512) -> Optional[float]:
        """Kendall tau of the learned reward against ground-truth progress, on frames no label used."""
        valid = self.buffer.valid_slots()
        labelled = self.dataset.uids()
        free = valid[~np.isin(self.buffer.slot_to_uid(valid), labelled)]
        if len(free) < 3:
            return None
        pick = np.sort(self.rng.choice(free, size=min(n, len(free)), replace=False))
        tau = float(kendall_tau(self._predict_slots(pick), self.buffer.progress_of(pick)))
        return None if tau != tau else tau  # NaN: the held-out frames all show the same progress

    # ------------------------------------------------------------------ SAC

    def sac_updates(self, warmup: bool) -> dict[str, float]:
        """The iteration's SAC updates, on the state-entropy reward (``warmup``) or the run's reward.

        With ``loop.update_schedule = step`` they were made during :meth:`collect`, and this
        only reports them.

        Returns:
            :meth:`SAC.metrics` over the iteration's updates; empty when there were none
            (the buffer holds less than a batch).
        """
        cfg = self.cfg
        if cfg.loop.update_schedule == "iteration":
            self._update_sac(warmup, int(round(cfg.loop.steps_per_iteration * cfg.sac.updates_per_step)))
        return self.sac.metrics() if self.sac.updates_since_metrics else {}

    def _updates_after_step(self) -> int:
        """Updates due after environment step ``self.env_step`` when SAC learns every step.

        ``floor(t * updates_per_step)`` updates have been made after ``t`` steps, so a
        fractional rate (0.5: one update every second step) needs no state to resume.
        """
        rate = self.cfg.sac.updates_per_step
        return math.floor(self.env_step * rate) - math.floor((self.env_step - 1) * rate)

    def _update_sac(self, warmup: bool, n_updates: int) -> None:
        """``n_updates`` SAC updates on fresh batches, once the buffer holds a batch."""
        cfg = self.cfg
        if n_updates == 0 or self.buffer.size < cfg.sac.batch_size:
            return
        source = "learned" if self.spec.learns_reward else "gt"
        with self.timer("sac"):
            for _ in range(n_updates):
                if warmup:  # PEBBLE: the intrinsic reward of reaching a state novel to the buffer
                    batch = intrinsic_batch(self.buffer, cfg.sac.batch_size, self.sample_gen, self.entropy)
                else:
                    batch = self.buffer.sample(cfg.sac.batch_size, self.sample_gen, reward=source)
                    if self.reward_scale != 1.0:
                        batch = batch.with_reward(batch.reward * self.reward_scale)
                self.sac.update(batch)

    # ------------------------------------------------------------------ evaluation, checkpoints

    def run_eval(self, record_video: bool) -> EvalResult:
        """Evaluate the deterministic policy, log the row to ``eval.csv`` and maybe write a video."""
        with self.timer("eval"):
            result = evaluate(
                self.eval_env,
                self._policy(deterministic=True),
                self.cfg.eval.episodes,
                eval_seed=self.seed + EVAL_SEED_OFFSET,
                video_stride=self.cfg.log.video_stride if record_video else None,
            )
        self.last_eval = result
        self.log.log_eval(result.row(self.env_step, self.iteration))
        if record_video:
            write_video(result.frames, self.run_dir / "videos" / f"iter{self.iteration + 1:05d}.gif")
        return result

    def state_dict(self) -> dict[str, Any]:
        """Everything a resumed run needs but the preference dataset (saved beside it) and the config."""
        state = {
            "iteration": self.iteration,
            "env_step": self.env_step,
            "rng": self.rng.bit_generator.state,
            **capture_rng(),
            "sample_gen": self.sample_gen.get_state(),
            "buffer": self.buffer.state_dict(),
            "frames": self.frames.state_dict() if self.frames is not None else None,
            "sac": self.sac.state_dict(),
            "entropy": self.entropy.state_dict(),
            "timer": dict(self.timer.total),
            "reward_fitted": self.reward_fitted,
            "reward_metrics": self.reward_metrics,
            "last_eval": None if self.last_eval is None else self.last_eval.row(0, 0),
            "provenance": self.provenance,
            "total_steps": self.cfg.loop.total_steps,
            "extensions": self.extensions,
        }
        if self.uses_teacher:
            if self._pending is not None:
                self._await_pending()  # the teacher's state is complete only once its answers are in
            state["reward_model"] = self.reward_model.state_dict()
            state["teacher"] = self.teacher.state_dict()
            state["pending_feedback"] = None if self._pending is None else self._pending.state_dict()
        return state

    def _restore(self, ckpt: Path) -> None:
        state = load_checkpoint(ckpt)
        self.iteration = state["iteration"]
        self.env_step = state["env_step"]
        self.rng.bit_generator.state = state["rng"]
        restore_rng(state)
        self.sample_gen.set_state(state["sample_gen"])
        self.buffer.load_state_dict(state["buffer"])
        if self.frames is not None:
            self.frames.load_state_dict(state["frames"])
        self.sac.load_state_dict(state["sac"])
        self.entropy.load_state_dict(state["entropy"])
        self.timer.total.update(state["timer"])
        self.reward_fitted = state["reward_fitted"]
        self.reward_metrics = state["reward_metrics"]
        self.provenance = state.get("provenance", [])  # absent from checkpoints written before provenance
        planned = state.get("total_steps", self.cfg.loop.total_steps)  # absent before extensions existed
        self.extensions, note = extension_record(
            state.get("extensions", []), planned, self.cfg.loop.total_steps, self.iteration
        )
        if note is not None:
            self.resume_notes.append(note)
        if state["last_eval"] is not None:
            row = dict(state["last_eval"])
            self.last_eval = EvalResult(
                success_rate=row["success_rate"],
                success_rate_final=row["success_rate_final"],
                mean_return=row["mean_return"],
                mean_final_progress=row["mean_final_progress"],
                episodes=int(row["episodes"]),
            )
        if self.uses_teacher:
            self.reward_model.load_state_dict(state["reward_model"])
            self.teacher.load_state_dict(state["teacher"])
            self.dataset = PreferenceDataset().load(ckpt / "dataset")
            pending = state.get("pending_feedback")  # absent before loop.async_feedback existed
            self._pending = None if pending is None else PendingFeedback.from_state_dict(pending)

    def save(self) -> None:
        """Write a checkpoint of the current iteration (see :mod:`rankrl.checkpoint`)."""
        with self.timer("checkpoint"):
            writer = (lambda d: self.dataset.save(d / "dataset")) if self.dataset is not None else None
            save_checkpoint(self.run_dir, self.iteration, self.state_dict(), writer)

    # ------------------------------------------------------------------ the loop

    def step_iteration(self) -> dict[str, Any]:
        """Run iteration ``self.iteration``, log it, and checkpoint when one is due.

        Returns:
            The iteration's line of ``metrics.jsonl``.
        """
        cfg = self.cfg
        warm = self.in_warmup
        start = time.perf_counter()
        line: dict[str, Any] = {"iteration": self.iteration, "phase": "warmup" if warm else "feedback"}
        # Before collection, where SAC learns when loop.update_schedule is "step"; collection
        # itself only acts, so with "iteration" the reset could equally come after it.
        if not warm and self.iteration == cfg.loop.warmup_iterations and cfg.loop.warmup_iterations > 0:
            if cfg.loop.critic_reset:
                self.sac.reset_critic()
                line["critic_reset"] = True
        line.update(self.collect())
        if not warm and self.uses_teacher:
            fb = self.feedback_round()
            line["feedback"] = fb
            reward_metrics = self.update_reward(new_labels=fb.get("labels_stored", 0) > 0)
            if reward_metrics:
                line["reward"] = reward_metrics
            if fb.get("budget_exhausted") and not self.budget_notice_logged:
                self.budget_notice_logged = True
                line["notice"] = "teacher spend cap reached: querying stopped, training goes on with the labels it has"
        line["sac"] = self.sac_updates(warmup=warm)
        line["env_step"] = self.env_step
        if self.uses_teacher:
            line["teacher"] = self._logged_counters()
            line["dataset"] = {"labels": len(self.dataset)}
        last = self.iteration + 1 == self.n_iterations
        if (self.iteration + 1) % cfg.eval.every_iterations == 0 or last:
            video = cfg.log.video_every > 0 and ((self.iteration + 1) % cfg.log.video_every == 0 or last)
            line["eval"] = self.run_eval(record_video=video).row(self.env_step, self.iteration)
        line["timings"] = self.timer.pop_iteration()
        line["wall_seconds"] = round(time.perf_counter() - start, 4)
        self.log.log_iteration(line)
        self.iteration += 1
        stalled = None if last else teacher_stalled(self.unanswered, cfg.teacher.max_unanswered_iterations, self.iteration)
        # The last iteration is checkpointed too, so that a finished run can be extended.
        if self.iteration % cfg.log.checkpoint_every == 0 or last or stalled:
            self.save()
        if stalled:
            raise stalled
        return line

    def summary(self) -> dict[str, Any]:
        """The run's ``summary.json``: final evaluation, teacher counters, label quality, timings, provenance."""
        counters = self.teacher.counters() if self.teacher is not None else {}
        ev = self.last_eval
        return {
            "status": "finished",
            "task": self.cfg.env.task,
            "method": self.method,
            "k": self.cfg.loop.k,
            "m": self.cfg.loop.m,
            "seed": self.seed,
            "final_success_rate": ev.success_rate if ev else None,
            "final_success_rate_final": ev.success_rate_final if ev else None,
            "final_mean_return": ev.mean_return if ev else None,
            "final_mean_progress": ev.mean_final_progress if ev else None,
            "env_steps": self.env_step,
            "iterations": self.iteration,
            "teacher_requests": counters.get("teacher_requests", 0),
            "input_tokens": counters.get("input_tokens", 0),
            "output_tokens": counters.get("output_tokens", 0),
            "estimated_cost": counters.get("estimated_cost", 0.0),
            "discarded_queries": counters.get("discarded_queries", 0),
            "abstained_queries": counters.get("abstained_queries", 0),
            "labels": len(self.dataset) if self.dataset is not None else 0,
            "label_kendall_tau": counters.get("label_kendall_tau"),
            "label_pairwise_accuracy": counters.get("label_pairwise_accuracy"),
            "label_top1_accuracy": counters.get("label_top1_accuracy"),
            "reward_kendall_tau": self.reward_metrics.get("reward_kendall_tau"),
            "budget_exhausted": bool(self.teacher.budget_exhausted) if self.teacher is not None else False,
            # from the log rather than the trainer's state: a resumed run's log holds every iteration
            **training_successes(read_metrics(self.log.run_dir)),
            **feedback_without_labels(read_metrics(self.log.run_dir)),
            "teacher": counters,
            "wall_seconds": {p: round(self.timer.total.get(p, 0.0), 3) for p in PHASES},
            "provenance": self.provenance,
            "extensions": self.extensions,
        }

    def run(self, progress_bar: Optional[bool] = None) -> dict[str, Any]:
        """Run the remaining iterations, write ``summary.json`` and close every part.

        Args:
            progress_bar: show the live progress bar (default: ``cfg.log.progress_bar``).

        Returns:
            The summary (see :meth:`summary`).
        """
        show = self.cfg.log.progress_bar if progress_bar is None else progress_bar
        try:
            with TrainProgress(self.n_iterations, self.cfg.loop.total_steps, enabled=show) as bar:
                for note in self.resume_notes:
                    bar.note(note)
                if self.teacher is not None:
                    self.teacher.on_status(bar.status)  # e.g. the human teacher: "waiting for labels at URL"
                    if self.iteration < self.n_iterations:
                        self.teacher.check_reachable()  # a wrong address fails now, not after the warm-up
                bar.update(self.iteration, self.env_step, self.last_eval, self._teacher_brief())
                while self.iteration < self.n_iterations:
                    line = self.step_iteration()
                    if "notice" in line:
                        bar.note(line["notice"])
                    bar.update(self.iteration, self.env_step, self.last_eval, self._teacher_brief())
            summary = self.summary()
            self.log.write_summary(summary)
            return summary
        finally:
            self.close()

    def _teacher_brief(self) -> dict[str, float]:
        if self.teacher is None:
            return {}
        c = self.teacher.counters()
        return {"requests": c["teacher_requests"], "cost": c["estimated_cost"]}

    def close(self) -> None:
        """Close the run log, the teacher and the environments (:meth:`run` does it at the end)."""
        self.log.close()
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None
        if self.teacher is not None:
            self.teacher.close()
        self.env.close()
        self.eval_env.close()


def train(
    cfg: TrainConfig,
    out: Optional[Path] = None,
    resume: bool = False,
    progress_bar: Optional[bool] = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Run (or resume) one training run.

    Args:
        cfg: the run's configuration (validated here).
        out: the run directory (default: ``cfg.log.out``, else ``runs/<task>-<method>-...``).
        resume: continue from the newest complete checkpoint.  A finished run is returned as it
            is, unless ``cfg.loop.total_steps`` is larger than the length it finished at: then
            it is extended, from the checkpoint written after its last iteration.
        progress_bar: show the live progress bar (default: ``cfg.log.progress_bar``).
        overwrite: a fresh run in a directory that holds another run moves that run aside
            (to ``<dir>.old-<time>``) instead of refusing.

    Returns:
        The run's summary, also written to ``summary.json`` (see :meth:`Trainer.summary`).

    Raises:
        ConfigError: ``cfg`` does not validate.
        RunDirError: the directory holds another run, is in use by another process, cannot
            be written, or (resume) has no complete checkpoint, or finished longer than ``cfg`` asks.
    """
    run_dir = Path(out) if out is not None else Path(cfg.log.out) if cfg.log.out else default_run_dir(cfg)
    if cfg.log.out != str(run_dir):
        cfg = replace(cfg, log={"out": str(run_dir)})
    cfg = validated(cfg)
    with open_run(run_dir, cfg, resume, overwrite) as opened:
        if opened.done is not None:
            return opened.done
        trainer = Trainer(cfg, run_dir, resume=resume)
        opened.started(trainer.iteration)
        trainer.resume_notes += opened.notes
        return trainer.run(progress_bar=progress_bar)
