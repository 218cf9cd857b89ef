"""PEBBLE state entropy: k-NN distances against brute force, running statistics against numpy."""

import numpy as np
import pytest
import torch

from rankrl.buffer.replay import ReplayBuffer
from rankrl.config import SACConfig
from rankrl.rl.entropy import (
    RunningMeanStd,
    StateEntropyReward,
    intrinsic_batch,
    knn_distance,
    knn_neighbour,
)
from rankrl.rl.sac import SAC


def _brute_knn(batch: np.ndarray, buffer: np.ndarray, k: int) -> np.ndarray:
    d = np.sqrt(((batch[:, None, :] - buffer[None, :, :]) ** 2).sum(-1))
    return np.sort(d, axis=1)[:, k]  # index k = (k+1)-th smallest: skips the point itself


def test_running_stats_match_numpy_over_batches_of_varying_size():
    rng = np.random.default_rng(1)
    stats = RunningMeanStd()
    seen = []
    for size in [1, 7, 512, 3, 1000, 2, 64]:
        x = rng.normal(loc=5.0, scale=3.0, size=size)
        seen.append(x)
        stats.update(torch.as_tensor(x, dtype=torch.float32))
        allx = np.concatenate(seen).astype(np.float32).astype(np.float64)
        assert float(stats.count) == len(allx)
        assert float(stats.mean) == pytest.approx(allx.mean(), rel=1e-9, abs=1e-9)
        assert float(stats.var) == pytest.approx(allx.var(), rel=1e-9)


def test_running_mean_is_weighted_not_added():
    """PEBBLE's bug added batch_count / tot_count to the mean; a correct merge of {0} and {10} has mean 5."""
    stats = RunningMeanStd()
    stats.update(torch.tensor([0.0]))
    stats.update(torch.tensor([10.0]))
    assert float(stats.mean) == pytest.approx(5.0)
    assert float(stats.var) == pytest.approx(25.0)


@pytest.mark.parametrize("chunk", [7, 64, 10_000])
def test_knn_distance_matches_brute_force_and_skips_self(chunk):
    rng = np.random.default_rng(2)
    buffer = rng.normal(size=(300, 6)).astype(np.float32)
    idx = rng.choice(300, size=40, replace=False)
    got = knn_distance(torch.from_numpy(buffer[idx]), torch.from_numpy(buffer), k=5, chunk=chunk)
    want = _brute_knn(buffer[idx].astype(np.float64), buffer.astype(np.float64), 5)
    np.testing.assert_allclose(got.numpy(), want, rtol=1e-4, atol=1e-4)
    assert (got.numpy() > 0).all()


@pytest.mark.parametrize("chunk", [7, 64, 10_000])
def test_knn_neighbour_names_the_row_at_that_distance(chunk):
    rng = np.random.default_rng(3)
    buffer = rng.normal(size=(300, 6))
    idx = rng.choice(300, size=40, replace=False)
    dist, rows = knn_neighbour(torch.from_numpy(buffer[idx]), torch.from_numpy(buffer), k=5, chunk=chunk)
    d = np.sqrt(((buffer[idx][:, None, :] - buffer[None, :, :]) ** 2).sum(-1))
    np.testing.assert_array_equal(rows.numpy(), np.argsort(d, axis=1)[:, 5])  # no ties among random normals
    np.testing.assert_allclose(dist.numpy(), np.linalg.norm(buffer[idx] - buffer[rows.numpy()], axis=1), rtol=1e-6)


def test_knn_distance_with_tiny_buffer_uses_largest_rank():
    buffer = torch.tensor([[0.0], [1.0], [3.0]])
    got = knn_distance(buffer, buffer, k=5)
    np.testing.assert_allclose(got.numpy(), [3.0, 2.0, 3.0], atol=1e-5)


def test_state_entropy_reward_divides_by_running_std_without_centering():
    rng = np.random.default_rng(3)
    buffer = torch.from_numpy(rng.normal(size=(500, 4)).astype(np.float32))
    reward = StateEntropyReward(k=5)
    dists = []
    for _ in range(3):
        batch = buffer[torch.from_numpy(rng.choice(500, size=64))]
        r = reward(batch, buffer)
        d = knn_distance(batch, buffer, 5)
        dists.append(d.double().numpy())
        std = np.concatenate(dists).std()
        np.testing.assert_allclose(r.numpy(), d.numpy() / std, rtol=1e-5)
        assert (r.numpy() > 0).all()  # the mean is not subtracted


def test_state_entropy_reward_is_larger_for_isolated_states():
    cluster = torch.randn(200, 3) * 0.01
    outlier = torch.tensor([[5.0, 5.0, 5.0]])
    buffer = torch.cat([cluster, outlier, outlier + 0.5, outlier - 0.5, outlier + 1.0, outlier - 1.0, outlier + 2.0])
    r = StateEntropyReward(k=5)(buffer[[0, 200]], buffer)
    assert r[1] > 10 * r[0]


def test_state_entropy_state_dict_round_trip():
    buffer = torch.randn(100, 3)
    a = StateEntropyReward(k=5)
    a(buffer[:32], buffer)
    b = StateEntropyReward(k=5)
    b.load_state_dict(a.state_dict())
    torch.testing.assert_close(a(buffer[32:64], buffer), b(buffer[32:64], buffer))
    with pytest.raises(ValueError, match="k=5"):
        StateEntropyReward(k=3).load_state_dict(a.state_dict())


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="k must be"):
        StateEntropyReward(k=0)
    with pytest.raises(ValueError, match="batch_obs"):
        knn_distance(torch.zeros(3, 2), torch.zeros(5, 3), k=1)
    with pytest.raises(ValueError, match="at least one"):
        knn_distance(torch.zeros(3, 2), torch.zeros(0, 2), k=1)


def test_warm_up_uses_no_ground_truth_and_then_resets_the_critic():
    """Algorithm 1 on a toy buffer whose ground truth is NaN: any use of it would poison the update."""
    rng = np.random.default_rng(4)
    buffer = ReplayBuffer(400, 3, 2)
    for _ in range(300):
        buffer.add(rng.normal(size=3), rng.uniform(-1, 1, 2), rng.normal(size=3), False, float("nan"), float("nan"))
    sac = SAC(3, 2, SACConfig(hidden=(16, 16), device="cpu"), -np.ones(2), np.ones(2), seed=0)
    entropy = StateEntropyReward(k=5)
    generator = torch.Generator().manual_seed(0)
    for _ in range(4):
        batch = intrinsic_batch(buffer, 32, generator, entropy)
        assert torch.isfinite(batch.reward).all() and (batch.reward > 0).all()
        sac.update(batch)
    metrics = sac.metrics()
    assert metrics["skipped_updates"] == 0 and np.isfinite(metrics["critic_loss"])
    assert float(entropy.stats.count) == 4 * 32
    actor = [p.detach().clone() for p in sac.actor.parameters()]
    sac.reset_critic()
    assert all(torch.equal(a, b) for a, b in zip(actor, sac.actor.parameters()))
