"""The study's frame pool: frames of one task with their ground-truth progress, state and episode, cached on disk.

Episodes come from :func:`rankrl.envs.episodes.run_episodes`: scripted
successes, scripted episodes with action noise that give up at a random step
(partial progress), and random (exploratory) episodes.  Every
``heldout_every``-th episode of each policy is held out whole for evaluation,
so no held-out frame shares an episode with a frame a teacher saw.

Successful and random episodes spend most of their steps at progress 0 or
1, so each split is balanced over ``bins`` equal progress bins: at most
``train_per_bin`` (``heldout_per_bin``) frames are drawn per bin.  The pool
then covers the whole progress range about evenly (see :func:`bin_counts`).

A pool is cached as ``pool-<task>-<key>.npz`` (JPEG bytes, states, progress,
episode, policy, split), where ``key`` hashes the task and every field of
:class:`PoolConfig`; a study with the same settings loads it instead of
rendering again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rankrl.buffer.frames import encode_jpegs
from rankrl.config import EnvConfig
from rankrl.envs.episodes import POLICIES, EpisodePlan, run_episodes
from rankrl.errors import ConfigError
from rankrl.task_names import short_name

_FORMAT_VERSION = 1


@dataclass(frozen=True)
class PoolConfig:
    """How a task's pool is rendered, split and balanced."""

    render_size: int = 64
    """Side of the rendered frames (the CNN input is resized from these JPEGs)."""
    scripted_episodes: int = 6
    noisy_episodes: int = 42
    random_episodes: int = 6
    noise_levels: tuple[float, ...] = (0.1, 0.3, 0.5)
    """Action-noise standard deviations of the noisy episodes, used in turn."""
    max_steps: int = 150
    stride: int = 1
    heldout_every: int = 4
    """Every ``heldout_every``-th episode of each policy is held out for evaluation."""
    bins: int = 10
    train_per_bin: int = 48
    heldout_per_bin: int = 24
    jpeg_quality: int = 95
    seed: int = 0

    def key(self, task: str) -> str:
        """A short hash of the task and every setting (the cache file's name)."""
        payload = json.dumps({"task": short_name(task), "version": _FORMAT_VERSION, **dataclasses.asdict(self)},
                             sort_keys=True)
        return hashlib.sha256(payload.encode()).hexdigest()[:16]


@dataclass
class StudyPool:
    """One task's frames: JPEG bytes, states and progress, split into train (shown to teachers) and held-out."""

    task: str
    jpegs: list[bytes]
    states: np.ndarray  # float32 [N, D]
    progress: np.ndarray  # float64 [N]
    episode: np.ndarray  # int64 [N]
    policy: np.ndarray  # str [N], one of POLICIES
    heldout: np.ndarray  # bool [N]

    def __len__(self) -> int:
        return len(self.jpegs)

    @property
    def train_ids(self) -> np.ndarray:
        """Frame indices a teacher may be shown."""
        return np.flatnonzero(~self.heldout)

    @property
    def heldout_ids(self) -> np.ndarray:
        """Frame indices kept for evaluation (whole episodes)."""
        return np.flatnonzero(self.heldout)


def episode_plans(config: PoolConfig, rng: np.random.Generator) -> list[EpisodePlan]:
    """Scripted, then noisy (noise levels in turn, give-up step uniform over the episode), then random plans."""
    plans = [EpisodePlan("scripted") for _ in range(config.scripted_episodes)]
    for i in range(config.noisy_episodes):
        noise = config.noise_levels[i % len(config.noise_levels)]
        plans.append(EpisodePlan("noisy", noise=noise, give_up=int(rng.integers(config.max_steps // 8, config.max_steps + 1))))
    plans += [EpisodePlan("random") for _ in range(config.random_episodes)]
    return plans


def heldout_episodes(plans: list[EpisodePlan], every: int) -> np.ndarray:
    """bool [episodes]: every ``every``-th episode of each policy (its ``every - 1``-th, ``2 every - 1``-th, ...)."""
    held = np.zeros(len(plans), dtype=bool)
    for policy in POLICIES:
        idx = [i for i, p in enumerate(plans) if p.policy == policy]
        held[idx[every - 1 :: every]] = True
    return held


def progress_bin(progress: np.ndarray, bins: int) -> np.ndarray:
    """The equal-width bin of [0, 1] each progress value falls in (1.0 in the last bin)."""
    return np.minimum((np.asarray(progress) * bins).astype(np.int64), bins - 1)


def balanced_sample(candidates: np.ndarray, progress: np.ndarray, bins: int, per_bin: int,
                    rng: np.random.Generator) -> np.ndarray:
    """Sorted indices: at most ``per_bin`` of ``candidates`` drawn at random from each progress bin.

    Args:
        candidates: frame indices to choose from.
        progress: progress of every frame (indexed by candidate).
        bins: progress bins.
        per_bin: frames at most per bin.
        rng: the draw's generator.
    """
    which = progress_bin(progress[candidates], bins)
    chosen = [rng.choice(candidates[which == b], size=min(per_bin, int(np.sum(which == b))), replace=False)
              for b in range(bins)]
    return np.sort(np.concatenate(chosen)).astype(np.int64)


def bin_counts(pool: StudyPool, bins: int, heldout: bool) -> np.ndarray:
    """Frames per progress bin in the train (or held-out) split.

    Args:
        pool: the frame pool.
        bins: progress bins.
        heldout: count the held-out split instead of the train split.
    """
    ids = pool.heldout_ids if heldout else pool.train_ids
    return np.bincount(progress_bin(pool.progress[ids], bins), minlength=bins)


def render_pool(task: str, config: PoolConfig) -> StudyPool:
    """Render the episodes of ``task``, split them by episode and balance each split over progress.

    Raises:
        ConfigError: a setting would leave a split empty.
    """
    if config.heldout_every < 2:
        raise ConfigError("pool.heldout_every", config.heldout_every, "an integer >= 2")
    rng = np.random.default_rng(config.seed)
    plans = episode_plans(config, rng)
    env_config = EnvConfig(task=task, image_size=config.render_size)
    frames = run_episodes(task, config.seed, env_config, plans, config.stride, config.max_steps)
    held_episode = heldout_episodes(plans, config.heldout_every)[frames.episode]
    train = balanced_sample(np.flatnonzero(~held_episode), frames.progress, config.bins, config.train_per_bin, rng)
    held = balanced_sample(np.flatnonzero(held_episode), frames.progress, config.bins, config.heldout_per_bin, rng)
    if len(train) < 8 or len(held) < 8:
        raise ConfigError("pool", dataclasses.asdict(config), "enough episodes for at least 8 train and 8 held-out frames")
    keep = np.concatenate([train, held])
    assert frames.states is not None
    return StudyPool(
        task=short_name(task),
        jpegs=encode_jpegs(frames.frames[keep], quality=config.jpeg_quality),
        states=frames.states[keep].astype(np.float32),
        progress=frames.progress[keep].astype(np.float64),
        episode=frames.episode[keep].astype(np.int64),
        policy=np.asarray(frames.policy)[keep],
        heldout=np.concatenate([np.zeros(len(train), bool), np.ones(len(held), bool)]),
    )


def pool_path(cache_dir: Path, task: str, config: PoolConfig) -> Path:
    """Where the pool of ``task`` with ``config`` is cached.

    Args:
        cache_dir: the study's pool cache.
        task: the task.
        config: how the pool is rendered (part of the file name).
    """
    return Path(cache_dir) / f"pool-{short_name(task)}-{config.key(task)}.npz"


def save_pool(pool: StudyPool, path: Path) -> None:
    """Write ``pool`` to ``path`` atomically (plain arrays, no pickles)."""
    lengths = np.array([len(b) for b in pool.jpegs], dtype=np.int64)
    arrays = {
        "jpeg_data": np.frombuffer(b"".join(pool.jpegs), dtype=np.uint8),
        "jpeg_offsets": np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
        "states": pool.states,
        "progress": pool.progress,
        "episode": pool.episode,
        "policy": pool.policy.astype("U8"),
        "heldout": pool.heldout,
        "task": np.asarray(pool.task),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        np.savez(f, **arrays)
    os.replace(tmp, path)


def load_pool(path: Path) -> StudyPool:
    """Read a pool written by :func:`save_pool`."""
    with np.load(path, allow_pickle=False) as data:
        blob, offsets = data["jpeg_data"].tobytes(), data["jpeg_offsets"]
        return StudyPool(
            task=str(data["task"]),
            jpegs=[blob[offsets[i] : offsets[i + 1]] for i in range(len(offsets) - 1)],
            states=data["states"],
            progress=data["progress"],
            episode=data["episode"],
            policy=data["policy"],
            heldout=data["heldout"],
        )


def get_pool(task: str, config: PoolConfig, cache_dir: Path) -> tuple[StudyPool, bool]:
    """The pool of ``task``: loaded from ``cache_dir`` when cached, else rendered and cached.

    Args:
        task: the task.
        config: how the pool is rendered.
        cache_dir: the study's pool cache.

    Returns:
        ``(pool, rendered)``: ``rendered`` is False when it came from the cache.
    """
    path = pool_path(cache_dir, task, config)
    if path.exists():
        try:
            return load_pool(path), False
        except (OSError, ValueError, KeyError):
            pass  # an unreadable cache file is rendered again and replaced
    pool = render_pool(task, config)
    save_pool(pool, path)
    return pool, True


def pool_summary(pool: StudyPool, bins: int) -> dict[str, object]:
    """Frames, episodes and frames per progress bin of each split (for the report)."""
    train, held = pool.train_ids, pool.heldout_ids
    return {
        "train_frames": int(len(train)),
        "heldout_frames": int(len(held)),
        "train_episodes": int(len(np.unique(pool.episode[train]))),
        "heldout_episodes": int(len(np.unique(pool.episode[held]))),
        "train_bins": bin_counts(pool, bins, heldout=False).tolist(),
        "heldout_bins": bin_counts(pool, bins, heldout=True).tolist(),
        "policies": {p: int(np.sum(pool.policy == p)) for p in POLICIES},
    }
