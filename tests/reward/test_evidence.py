"""Evidence: the image reward ensemble learns progress from rankings of real Meta-World frames.

Frames come from drawer-open episodes (rankrl's task camera, transparent robot,
64x64): scripted episodes with action noise that stop pulling at a random step
and continue with random actions, plus purely random episodes.  A rational
teacher ranks by ground-truth progress.  Four whole episodes (three scripted,
one random) are never shown to the teacher, so no held-out frame has a
neighbouring frame of its own episode in training; on those the trained reward
must order frames like progress (Kendall tau >= 0.7), for PL with K = 4 and for
BT-Pairwise given the same number of frames shown, and clearly better than the
same network before training.
"""

import numpy as np
import pytest

from rankrl.buffer.frames import decode_jpegs, encode_jpegs
from rankrl.config import EnvConfig, RewardConfig
from rankrl.envs import make_env
from rankrl.methods import method_spec
from rankrl.reward import PreferenceDataset, RewardModel, kendall_tau

pytestmark = pytest.mark.slow

SIZE = 64
FRAMES_SHOWN = 480  # PL: 120 rankings of 4; BT-Pairwise: 240 pairs
HELDOUT_EPISODES = (1, 4, 8, 11)  # three scripted episodes and one random one (10 and 11 are random)
TEACHER_RESOLUTION = 1e-6  # progress differences below this are float noise (as in the label audit)


@pytest.fixture(scope="module")
def frames():
    """(JPEG bytes, decoded uint8 [N, 64, 64, 3], progress [N], episode [N]) from 12 drawer-open episodes."""
    env = make_env("drawer-open", seed=0, config=EnvConfig(image_size=SIZE))
    rng = np.random.default_rng(0)
    images, progress, episodes = [], [], []
    try:
        for episode in range(12):
            obs, _ = env.reset()
            stop = int(rng.integers(60, 160)) if episode < 10 else 0  # the last two episodes are random
            for t in range(150):
                if t < stop:
                    action = np.clip(env.scripted_action(obs) + rng.normal(0.0, 0.3, 4), -1.0, 1.0)
                else:
                    action = rng.uniform(-1.0, 1.0, 4)
                obs, _, _, _, info = env.step(action)
                if t % 3 == 0:
                    images.append(env.render_frame())
                    progress.append(info["progress"])
                    episodes.append(episode)
    finally:
        env.close()
    jpegs = encode_jpegs(np.stack(images), quality=95)
    return jpegs, decode_jpegs(jpegs, SIZE), np.asarray(progress), np.asarray(episodes)


def _label(method: str, jpegs: list[bytes], progress: np.ndarray, pool: np.ndarray, seed: int) -> PreferenceDataset:
    """A rational teacher's labels on frames drawn uniformly from ``pool``, FRAMES_SHOWN frames in all."""
    rng = np.random.default_rng(seed)
    seen = np.round(progress / TEACHER_RESOLUTION)
    ds = PreferenceDataset()
    if method == "pl":
        for _ in range(FRAMES_SHOWN // 4):
            uids = rng.choice(pool, size=4, replace=False)
            order = np.argsort(-seen[uids], kind="stable")
            ds.add_ranking(uids.tolist(), order.tolist(), "rational", 0, [jpegs[u] for u in uids])
    else:
        for _ in range(FRAMES_SHOWN // 2):
            a, b = rng.choice(pool, size=2, replace=False)
            label = 0.5 if seen[a] == seen[b] else float(seen[a] > seen[b])
            ds.add_pair(int(a), int(b), label, "rational", 0, [jpegs[a], jpegs[b]])
    return ds


def test_frames_cover_the_task(frames):
    _, images, progress, _ = frames
    assert images.shape[1:] == (SIZE, SIZE, 3)
    assert (progress < 0.05).mean() > 0.2 and (progress > 0.95).mean() > 0.1
    assert ((progress > 0.05) & (progress < 0.95)).sum() >= 30


@pytest.mark.parametrize("method", ["pl", "bt-pairwise"])
def test_reward_orders_heldout_frames_by_progress(frames, method):
    jpegs, images, progress, episodes = frames
    is_heldout = np.isin(episodes, HELDOUT_EPISODES)
    heldout, pool = np.flatnonzero(is_heldout), np.flatnonzero(~is_heldout)
    assert set(episodes[pool]).isdisjoint(episodes[heldout])
    # the held-out episodes span the task, so ordering them is not trivial
    assert progress[heldout].min() < 0.05 and progress[heldout].max() > 0.95

    ds = _label(method, jpegs, progress, pool, seed=2)
    assert ds.frames_shown == FRAMES_SHOWN and not ds.has_uids(heldout).any()

    model = RewardModel(RewardConfig(image_size=SIZE, device="cpu"), seed=0)
    untrained_tau = kendall_tau(model.predict(images[heldout]), progress[heldout])
    metrics = model.fit(ds, method_spec(method).train_mode, heldout=(images[heldout], progress[heldout]))

    assert metrics["kendall_tau"] >= 0.7, metrics
    assert metrics["kendall_tau"] >= untrained_tau + 0.4, (untrained_tau, metrics)
    # PL's validation rankings include orders among frames of equal progress, which no reward can learn
    assert metrics["val_accuracy"] > 0.65, metrics
    # the reward SAC sees is the same ordering, normalised and clipped
    pred = model.predict(images[heldout])
    assert kendall_tau(pred, progress[heldout]) == pytest.approx(metrics["kendall_tau"])
    assert np.abs(pred).max() <= model.config.reward_clip
