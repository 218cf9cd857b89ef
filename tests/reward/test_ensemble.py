"""RewardModel and its trainer: learning, the training protocol, normalisation, inference, persistence."""

import copy
import io

import numpy as np
import pytest
import torch
from PIL import Image

from rankrl.config import RewardConfig
from rankrl.errors import ConfigError
from rankrl.reward import (
    PreferenceDataset,
    RewardModel,
    kendall_tau,
    trainer,
)
from rankrl.reward.losses import bradley_terry_nll, plackett_luce_nll, rank_break

D = 6
W = np.array([1.0, -0.5, 0.8, 0.0, 0.3, -1.2])


def _progress(x: np.ndarray) -> np.ndarray:
    return 1 / (1 + np.exp(-x @ W))


def _state_config(**overrides) -> RewardConfig:
    base = {"input": "state", "mlp_hidden": (32, 32), "device": "cpu"}
    base.update(overrides)
    return RewardConfig(**base)


def _ranking_dataset(n: int, k: int = 4, seed: int = 0, noise_free: bool = True) -> PreferenceDataset:
    rng = np.random.default_rng(seed)
    ds = PreferenceDataset("state")
    for q in range(n):
        x = rng.normal(size=(k, D)).astype(np.float32)
        score = _progress(x) if noise_free else rng.random(k)
        ds.add_ranking(list(range(q * k, q * k + k)), np.argsort(-score).tolist(), "sim", q // 10, x)
    return ds


@pytest.fixture(scope="module")
def heldout():
    x = np.random.default_rng(99).normal(size=(400, D)).astype(np.float32)
    return x, _progress(x)


# --------------------------------------------------------------------------- learning


@pytest.mark.parametrize("mode", ["pl", "bt"])
def test_state_reward_learns_the_order_from_rankings(mode, heldout):
    ds = _ranking_dataset(150)
    model = RewardModel(_state_config(), obs_dim=D, seed=0)
    metrics = model.fit(ds, mode, heldout=heldout)
    assert metrics["kendall_tau"] > 0.8, metrics
    assert metrics["val_accuracy"] > 0.8 and metrics["train_accuracy"] > 0.8
    assert (metrics["num_train"], metrics["num_val"], metrics["num_frames"]) == (120, 30, 600)
    assert 1 <= metrics["epochs"] <= 25 and len(metrics["member_epochs"]) == 3
    assert all(1 <= b <= e for b, e in zip(metrics["best_epochs"], metrics["member_epochs"]))
    assert np.isfinite([metrics["train_loss"], metrics["val_loss"]]).all()
    # bt mode reports the mean BT loss per rank-broken pair, pl the mean PL loss per ranking
    assert metrics["val_loss"] < (np.log(2) if mode == "bt" else np.log(24))


def test_pairs_with_ties_and_mixed_ranking_sizes_train_together(heldout):
    rng = np.random.default_rng(1)
    ds = _ranking_dataset(40, k=3)
    for i in range(120):
        x = rng.normal(size=(2, D)).astype(np.float32)
        p = _progress(x)
        label = 0.5 if abs(p[0] - p[1]) < 0.05 else float(p[0] > p[1])
        ds.add_pair(10_000 + 2 * i, 10_001 + 2 * i, label, "sim", 0, x)
    x5 = rng.normal(size=(5, D)).astype(np.float32)
    ds.add_ranking([20_000 + i for i in range(5)], np.argsort(-_progress(x5)).tolist(), "sim", 0, x5)
    for mode in ("pl", "bt"):
        metrics = RewardModel(_state_config(), obs_dim=D, seed=1).fit(ds, mode, heldout=heldout)
        assert metrics["kendall_tau"] > 0.6 and np.isfinite(metrics["val_loss"]), metrics


def test_image_reward_decodes_each_labelled_frame_once(monkeypatch):
    """Synthetic 48x48 JPEG frames whose 'progress' is how far a bright bar extends."""
    size = 48
    decoded = []
    real = trainer.decode_jpegs
    monkeypatch.setattr(trainer, "decode_jpegs", lambda jpegs, s: decoded.extend(jpegs) or real(jpegs, s))

    def frame(p: float) -> bytes:
        img = np.full((size, size, 3), 40, np.uint8)
        img[20:28, : max(1, int(p * size))] = (230, 200, 60)
        buf = io.BytesIO()
        Image.fromarray(img).save(buf, format="JPEG", quality=95)
        return buf.getvalue()

    rng = np.random.default_rng(0)
    progress = rng.random(200)
    jpegs = [frame(p) for p in progress]
    ds = PreferenceDataset()
    model = RewardModel(RewardConfig(image_size=size, device="cpu", epochs=15), seed=0)
    for iteration in range(2):
        for _ in range(40):
            uids = rng.choice(150, size=4, replace=False)
            ds.add_ranking(uids.tolist(), np.argsort(-progress[uids]).tolist(), "sim", iteration, [jpegs[u] for u in uids])
        metrics = model.fit(ds, "pl")
    assert len(decoded) == ds.num_frames  # every frame decoded once over both fits
    test = real(jpegs[150:], size)
    assert kendall_tau(model.predict(test), progress[150:]) > 0.7, metrics


def test_empty_dataset_and_wrong_inputs_are_rejected():
    model = RewardModel(_state_config(), obs_dim=D)
    with pytest.raises(ValueError, match="no labels"):
        model.fit(PreferenceDataset(), "pl")
    with pytest.raises(ConfigError, match=r"reward loss.*'listwise'.*\['pl', 'bt'\]"):
        model.fit(_ranking_dataset(5), "listwise")
    image_ds = PreferenceDataset("jpeg")
    with pytest.raises(ValueError, match="'state' reward needs 'state' inputs"):
        model.fit(image_ds, "pl")


# --------------------------------------------------------------------------- training protocol


def test_validation_is_held_out_before_each_member_bootstraps(monkeypatch):
    calls = []
    real = trainer.train_member

    def spy(member, groups, train_ids, val_ids, *args):
        calls.append((np.array(train_ids), np.array(val_ids)))
        return real(member, groups, train_ids, val_ids, *args)

    monkeypatch.setattr(trainer, "train_member", spy)
    RewardModel(_state_config(epochs=1), obs_dim=D).fit(_ranking_dataset(100), "pl")
    assert len(calls) == 3
    val = calls[0][1]
    assert len(val) == 20 and all(np.array_equal(v, val) for _, v in calls)
    boots = [b for b, _ in calls]
    for boot in boots:
        assert len(boot) == 80 and not np.isin(boot, val).any()
        assert len(np.unique(boot)) < len(boot)  # drawn with replacement
    assert not np.array_equal(np.sort(boots[0]), np.sort(boots[1]))


def test_early_stopping_restores_the_best_epoch(monkeypatch):
    val_losses = iter([1.0, 0.5, 0.7, 0.6, 0.9] + [1.0] * 30)
    snapshots = []

    def scripted(member, *args):
        snapshots.append(copy.deepcopy(member.state_dict()))
        return next(val_losses)

    monkeypatch.setattr(trainer, "evaluate_loss", scripted)
    model = RewardModel(_state_config(ensemble_size=1, patience=3), obs_dim=D)
    metrics = model.fit(_ranking_dataset(50), "pl")
    assert metrics["member_epochs"] == [5] and metrics["best_epochs"] == [2] and metrics["val_loss"] == 0.5
    for key, value in model.members[0].state_dict().items():
        torch.testing.assert_close(value, snapshots[1][key])
    assert not torch.equal(snapshots[1]["body.0.weight"], snapshots[4]["body.0.weight"])


def test_without_validation_all_epochs_run():
    metrics = RewardModel(_state_config(val_fraction=0.0, epochs=4), obs_dim=D).fit(_ranking_dataset(20), "bt")
    assert metrics["num_val"] == 0 and metrics["member_epochs"] == [4, 4, 4]
    assert np.isnan(metrics["val_loss"]) and np.isnan(metrics["val_accuracy"])


def _group(rows, ranking, label=None, kind="ranking"):
    return trainer.QueryGroup(kind, torch.tensor(rows), torch.tensor(ranking), label)


def test_query_loss_pl_on_rankings_and_bt_on_their_broken_pairs():
    g = torch.Generator().manual_seed(0)
    ranking = torch.stack([torch.randperm(4, generator=g) for _ in range(6)])
    group = _group(torch.arange(24).view(6, 4).tolist(), ranking.tolist())
    scores = torch.randn(6, 4, generator=g)
    idx = torch.arange(6)
    total, count = trainer.query_loss(group, idx, scores, "pl")
    assert count == 6
    torch.testing.assert_close(total / count, plackett_luce_nll(scores, ranking))
    total, count = trainer.query_loss(group, idx, scores, "bt")
    winner, loser = rank_break(ranking)
    assert count == 36
    torch.testing.assert_close(total / count, bradley_terry_nll(scores.gather(1, winner), scores.gather(1, loser), 1.0))


def test_logit_scale_multiplies_the_scores_inside_both_likelihoods():
    g = torch.Generator().manual_seed(1)
    ranking = torch.stack([torch.randperm(4, generator=g) for _ in range(5)])
    group = _group(torch.arange(20).view(5, 4).tolist(), ranking.tolist())
    scores = torch.tanh(torch.randn(5, 4, generator=g))
    idx = torch.arange(5)
    total, count = trainer.query_loss(group, idx, scores, "pl", logit_scale=7.0)
    torch.testing.assert_close(total / count, plackett_luce_nll(7.0 * scores, ranking))
    total, count = trainer.query_loss(group, idx, scores, "bt", logit_scale=7.0)
    winner, loser = rank_break(ranking)
    torch.testing.assert_close(total / count, bradley_terry_nll(7.0 * scores.gather(1, winner), 7.0 * scores.gather(1, loser), 1.0))
    pairs = trainer.QueryGroup("pair", torch.arange(10).view(5, 2), torch.tensor([[0, 1]] * 5), torch.tensor([1.0, 0.0, 0.5, 1.0, 0.0]))
    total, count = trainer.query_loss(pairs, idx, scores[:, :2], "bt", logit_scale=7.0)
    torch.testing.assert_close(total / count, bradley_terry_nll(7.0 * scores[:, 0], 7.0 * scores[:, 1], pairs.label))


def test_a_larger_logit_scale_keeps_the_order_among_the_best_frames():
    """With scores bounded by tanh, a consistent teacher pushes the best frames towards the bound
    under the paper's likelihood (scale 1); a larger scale keeps their order."""
    x = np.random.default_rng(99).normal(size=(2000, D)).astype(np.float32)
    progress = _progress(x)
    best = progress > np.quantile(progress, 0.75)
    tau_best = {}
    for scale in (1.0, 10.0):
        taus = []
        for seed in (0, 1):
            model = RewardModel(_state_config(logit_scale=scale), obs_dim=D, seed=seed)
            model.fit(_ranking_dataset(600, seed=seed), "pl")
            reward = model.predict(x)
            taus.append(kendall_tau(reward[best], progress[best]))
        tau_best[scale] = float(np.mean(taus))
    assert tau_best[10.0] >= tau_best[1.0] + 0.03, tau_best


def test_warm_start_continues_the_members_and_its_opposite_refits_from_fresh_ones():
    data = _ranking_dataset(40)
    for warm, expect_same in ((True, True), (False, False)):
        model = RewardModel(_state_config(epochs=2, warm_start=warm), obs_dim=D, seed=0)
        model.fit(data, "pl")
        first = model.members[0]
        model.fit(data, "pl")
        assert (model.members[0] is first) is expect_same
    # an explicit reinit overrides the setting, both ways
    model = RewardModel(_state_config(epochs=2, warm_start=True), obs_dim=D, seed=0)
    model.fit(data, "pl")
    first = model.members[0]
    model.fit(data, "pl", reinit=True)
    assert model.members[0] is not first


def _ranking_group(n: int, k: int = 4):
    return trainer.QueryGroup("ranking", torch.arange(n * k).view(n, k), torch.arange(k).repeat(n, 1), None)


def test_a_fixed_split_keeps_every_query_on_its_side_as_the_dataset_grows():
    pairs = trainer.QueryGroup("pair", torch.arange(20).view(10, 2), torch.tensor([[0, 1]] * 10), torch.ones(10))
    _, val_50 = trainer.fixed_split([_ranking_group(50)], 0.2, seed=3)
    train_80, val_80 = trainer.fixed_split([_ranking_group(80)], 0.2, seed=3)
    assert set(val_50) == set(val_80[val_80 < 50])  # the first 50 queries kept their sides
    assert sorted(np.concatenate([train_80, val_80])) == list(range(80))
    # a group of another kind or size does not move the rankings' sides
    _, val_mixed = trainer.fixed_split([_ranking_group(80), pairs], 0.2, seed=3)
    assert set(val_mixed[val_mixed < 80]) == set(val_80)
    # about the fraction asked for; another seed, another split
    _, val_big = trainer.fixed_split([_ranking_group(2000)], 0.2, seed=3)
    assert 0.17 < len(val_big) / 2000 < 0.23
    assert set(trainer.fixed_split([_ranking_group(80)], 0.2, seed=4)[1]) != set(val_80)
    # at least one query on each side from two queries on; none held out without a fraction
    for n in (2, 3):
        train, val = trainer.fixed_split([_ranking_group(n)], 0.2, seed=0)
        assert len(train) >= 1 and len(val) >= 1
    assert len(trainer.fixed_split([_ranking_group(5)], 0.0, seed=0)[1]) == 0


@pytest.mark.parametrize("n, fraction, n_val", [(1, 0.2, 0), (2, 0.01, 1), (2, 0.99, 1), (10, 0.99, 9), (10, 0.0, 0)])
def test_both_splits_keep_a_query_on_each_side_at_the_edges(n, fraction, n_val):
    resampled = trainer.split_queries(n, fraction, np.random.default_rng(0))
    fixed = trainer.fixed_split([_ranking_group(n)], fraction, seed=0)
    for train_ids, val_ids in (resampled, fixed):
        assert len(val_ids) == n_val and sorted(np.concatenate([train_ids, val_ids])) == list(range(n))
    with pytest.raises(ValueError, match="no labels"):
        trainer.split_queries(0, 0.2, np.random.default_rng(0))
    with pytest.raises(ValueError, match="no labels"):
        trainer.fixed_split([], 0.2, seed=0)


def test_fixed_split_fits_validate_on_the_same_queries_as_before(monkeypatch):
    seen = []
    real = trainer.train_member
    monkeypatch.setattr(trainer, "train_member", lambda member, groups, boot, val_ids, *a, **k: (seen.append(set(val_ids)), real(member, groups, boot, val_ids, *a, **k))[1])
    model = RewardModel(_state_config(epochs=2, ensemble_size=1, val_split="fixed"), obs_dim=D, seed=0)
    model.fit(_ranking_dataset(30), "pl")
    model.fit(_ranking_dataset(60), "pl")  # the same first 30 queries, then 30 more
    assert seen[0] == {i for i in seen[1] if i < 30}
    with pytest.raises(ConfigError, match=r"reward.val_split.*resample.*fixed"):
        from rankrl.config import apply_overrides, paper_preset
        from rankrl.validation import validate

        validate(apply_overrides(paper_preset(), {"reward.val_split": "random"}))


def test_weak_orders_use_tied_pl_and_only_the_strict_pairs_for_bt():
    from rankrl.reward.losses import strict_pairs

    g = torch.Generator().manual_seed(0)
    ranking = torch.stack([torch.randperm(4, generator=g) for _ in range(5)])
    tiers = torch.tensor([[0, 0, 1, 2], [0, 1, 1, 1], [0, 1, 2, 3], [0, 0, 1, 1], [0, 1, 2, 2]])
    group = trainer.QueryGroup("ranking", torch.arange(20).view(5, 4), ranking, None, tiers)
    scores = torch.randn(5, 4, generator=g)
    idx = torch.arange(5)
    total, count = trainer.query_loss(group, idx, scores, "pl")
    torch.testing.assert_close(total / count, plackett_luce_nll(scores, ranking, tiers=tiers))
    total, count = trainer.query_loss(group, idx, scores, "bt")
    keep = strict_pairs(tiers)
    assert count == int(keep.sum()) == 5 + 3 + 6 + 4 + 5
    winner, loser = rank_break(ranking)
    expected = bradley_terry_nll(scores.gather(1, winner)[keep], scores.gather(1, loser)[keep], 1.0)
    torch.testing.assert_close(total / count, expected)
    # the accuracy audit skips tied pairs too: a score that ties nothing right scores 1.0
    row_scores = torch.zeros(20)
    ordered = ranking + torch.arange(0, 20, 4).view(5, 1)
    row_scores[ordered.reshape(-1)] = -tiers.reshape(-1).float()
    assert trainer.pairwise_accuracy([group], np.arange(5), row_scores) == 1.0


def test_pairwise_accuracy_counts_implied_pairs_and_skips_ties():
    rankings = _group([[0, 1, 2]], [[2, 0, 1]])  # row 2 best, then 0, then 1
    pairs = _group([[0, 1], [1, 2], [0, 2]], [[0, 1]] * 3, torch.tensor([1.0, 0.5, 0.0]), kind="pair")
    row_scores = torch.tensor([0.0, 1.0, 2.0])
    # ranking: (2>0) right, (2>1) right, (0>1) wrong; pairs: 0>1 wrong, tie skipped, 2>0 right
    assert trainer.pairwise_accuracy([rankings, pairs], np.arange(4), row_scores) == pytest.approx(3 / 5)
    assert trainer.pairwise_accuracy([rankings, pairs], np.array([0]), torch.zeros(3)) == pytest.approx(0.5)


# --------------------------------------------------------------------------- normalisation and inference


@pytest.fixture(scope="module")
def fitted():
    model = RewardModel(_state_config(epochs=5), obs_dim=D, seed=3)
    model.fit(_ranking_dataset(60), "pl")
    return model


def test_zscore_normalises_each_member_before_averaging(fitted, heldout):
    x = heldout[0]
    fitted.calibrate(x)
    z = fitted.member_scores(x)
    np.testing.assert_allclose(z.mean(axis=1), 0, atol=1e-4)
    np.testing.assert_allclose(z.std(axis=1), 1, atol=1e-4)
    raw = fitted.member_scores(x, normalized=False)
    np.testing.assert_allclose(z, (raw - raw.mean(1, keepdims=True)) / raw.std(1, keepdims=True), atol=1e-4)
    np.testing.assert_allclose(fitted.predict(x), np.clip(z.mean(0), -5, 5), atol=1e-6)
    np.testing.assert_allclose(fitted.disagreement(x), z.std(axis=0), atol=1e-6)
    assert fitted.disagreement(x).mean() > 0.01  # members differ: own bootstraps, own initialisation


def test_minmax_none_and_clipping(fitted, heldout):
    x = heldout[0]
    state = fitted.state_dict()
    for normalization in ("minmax", "none"):
        model = RewardModel(_state_config(normalization=normalization), obs_dim=D)
        model.load_state_dict(state)
        model.calibrate(x)
        z = model.member_scores(x)
        raw = model.member_scores(x, normalized=False)
        if normalization == "minmax":
            np.testing.assert_allclose(z.min(1), 0, atol=1e-6)
            np.testing.assert_allclose(z.max(1), 1, atol=1e-6)
        else:
            np.testing.assert_array_equal(z, raw)
        clip = 0.5 * float(np.abs(z.mean(0)).max())
        model.config.reward_clip = clip
        pred = model.predict(x)
        assert np.abs(pred).max() == pytest.approx(clip)
        np.testing.assert_allclose(pred, np.clip(z.mean(0), -clip, clip), atol=1e-6)


def test_fit_calibrates_on_the_labelled_frames():
    ds = _ranking_dataset(30)
    model = RewardModel(_state_config(epochs=2), obs_dim=D)
    model.fit(ds, "pl")
    z = model.member_scores(ds.inputs(ds.uids()))
    np.testing.assert_allclose(z.mean(1), 0, atol=1e-4)
    np.testing.assert_allclose(z.std(1), 1, atol=1e-4)


def test_predict_batched_matches_predict_and_fetches_in_chunks(fitted, heldout):
    x = heldout[0]
    slots = np.arange(len(x))[::-1].copy()
    asked = []

    def fetch(chunk):
        asked.append(chunk.copy())
        return x[chunk]

    out = fitted.predict_batched(fetch, slots, batch_size=64)
    np.testing.assert_allclose(out, fitted.predict(x[slots]), atol=1e-6)
    assert [len(c) for c in asked] == [64] * 6 + [16]
    np.testing.assert_array_equal(np.concatenate(asked), slots)
    assert fitted.predict_batched(fetch, np.zeros(0, np.int64)).shape == (0,)
    with pytest.raises(ValueError, match="fetch returned"):
        fitted.predict_batched(lambda c: x[: len(c) - 1], slots, batch_size=64)


@pytest.mark.parametrize("input_kind", ["state", "image"])
def test_vmap_evaluation_matches_the_member_loop(input_kind):
    rng = np.random.default_rng(0)
    if input_kind == "state":
        cfg, obs_dim, x = _state_config(), D, rng.normal(size=(50, D)).astype(np.float32)
    else:
        cfg, obs_dim, x = RewardConfig(image_size=48, device="cpu"), None, rng.integers(0, 256, (20, 48, 48, 3), np.uint8)
    loop = RewardModel(cfg, obs_dim=obs_dim, seed=5, evaluation="loop")
    vmap = RewardModel(cfg, obs_dim=obs_dim, seed=5, evaluation="vmap")
    np.testing.assert_allclose(vmap.member_scores(x, normalized=False), loop.member_scores(x, normalized=False), atol=1e-5)


@pytest.mark.parametrize("evaluation", ["loop", "vmap"])
def test_bfloat16_inference_stays_close_to_float32_and_training_is_untouched(fitted, heldout, evaluation):
    low = RewardModel(_state_config(inference_precision="bfloat16"), obs_dim=D, seed=0, evaluation=evaluation)
    low.load_state_dict(fitted.state_dict())
    exact, approx = fitted.predict(heldout[0]), low.predict(heldout[0])
    assert approx.dtype == np.float32
    # Measured: at most 4% of the rewards' spread, correlation 0.99996.
    assert np.abs(approx - exact).max() < 0.1 * exact.std()
    assert np.corrcoef(approx, exact)[0, 1] > 0.9995
    assert not np.array_equal(approx, exact)  # the trunk really ran in bfloat16

    # Fitting never runs in bfloat16: the same seed learns the same weights.
    twin = RewardModel(_state_config(inference_precision="bfloat16"), obs_dim=D, seed=0)
    twin.fit(_ranking_dataset(30), "pl")
    reference = RewardModel(_state_config(), obs_dim=D, seed=0)
    reference.fit(_ranking_dataset(30), "pl")
    for a, b in zip(twin.members, reference.members):
        for pa, pb in zip(a.parameters(), b.parameters()):
            assert torch.equal(pa, pb)


def test_bfloat16_inference_of_the_cnn_keeps_the_frame_order():
    frames = np.random.default_rng(0).integers(0, 256, (40, 48, 48, 3), np.uint8)
    exact = RewardModel(RewardConfig(image_size=48, device="cpu"), seed=5).member_scores(frames, normalized=False)
    low = RewardModel(RewardConfig(image_size=48, device="cpu", inference_precision="bfloat16"), seed=5)
    approx = low.member_scores(frames, normalized=False)
    for e, a in zip(exact, approx):
        assert np.abs(a - e).max() < 0.1 * e.std()  # measured: at most 2.5%
        assert np.corrcoef(a, e)[0, 1] > 0.9995


def test_state_dict_round_trips_through_torch_save(fitted, heldout, tmp_path):
    torch.save(fitted.state_dict(), tmp_path / "reward.pt")
    restored = RewardModel(_state_config(), obs_dim=D, seed=123)
    restored.load_state_dict(torch.load(tmp_path / "reward.pt", weights_only=True))
    np.testing.assert_array_equal(restored.predict(heldout[0]), fitted.predict(heldout[0]))
    assert restored.fits == fitted.fits
    with pytest.raises(ValueError, match="obs_dim"):
        RewardModel(_state_config(), obs_dim=D + 1).load_state_dict(fitted.state_dict())
    with pytest.raises(ValueError, match="ensemble_size"):
        RewardModel(_state_config(ensemble_size=2), obs_dim=D).load_state_dict(fitted.state_dict())


def test_bad_configuration_is_reported_with_choices():
    with pytest.raises(ConfigError, match="obs_dim"):
        RewardModel(_state_config())
    with pytest.raises(ConfigError, match="reward.device"):
        RewardModel(_state_config(device="tpu"), obs_dim=D)
    with pytest.raises(ConfigError, match="evaluation"):
        RewardModel(_state_config(), obs_dim=D, evaluation="fast")
    if torch.cuda.is_available():
        assert RewardModel(_state_config(device="cuda"), obs_dim=D).device.type == "cuda"
    else:
        with pytest.raises(ConfigError, match="CUDA is not available"):
            RewardModel(_state_config(device="cuda"), obs_dim=D)
    assert RewardModel(_state_config(device="auto"), obs_dim=D).device.type == (
        "cuda" if torch.cuda.is_available() else "cpu"
    )
    with pytest.raises(ValueError, match=r"\[N, 6\]"):
        RewardModel(_state_config(), obs_dim=D).predict(np.zeros((3, 5), np.float32))


# --------------------------------------------------------------------------- Kendall tau


def _brute_tau(pred, progress):
    i, j = np.triu_indices(len(pred), 1)
    dp, dq = np.sign(progress[i] - progress[j]), np.sign(pred[i] - pred[j])
    return (dp * dq).sum() / (dp != 0).sum()


def test_kendall_tau_over_pairs_that_progress_orders():
    rng = np.random.default_rng(0)
    progress = np.round(rng.random(80) * 5) / 5  # many ties
    pred = np.round(progress + rng.normal(0, 0.3, 80), 1)  # ties too
    assert kendall_tau(pred, progress) == pytest.approx(_brute_tau(pred, progress))
    # a perfect continuous reward scores 1 however many frames share a progress value
    assert kendall_tau(progress + 1e-3 * rng.random(80), progress) == pytest.approx(1.0)
    assert kendall_tau(-progress, progress) == pytest.approx(-1.0)
    # float noise at rest is a tie
    assert kendall_tau([0.0, 1.0, 2.0], [1e-14, 0.0, 0.5]) == pytest.approx(1.0)
    assert kendall_tau(np.ones(5), np.arange(5)) == 0.0
    assert np.isnan(kendall_tau(np.arange(5), np.zeros(5)))
    with pytest.raises(ValueError, match="differ in length"):
        kendall_tau([1, 2], [1, 2, 3])


def test_cpu_inference_runs_in_cache_sized_chunks_with_the_same_result():
    paper = RewardModel(RewardConfig(image_size=300, inference_batch_size=512, device="cpu"))
    quick = RewardModel(RewardConfig(image_size=64, inference_batch_size=1024, device="cpu"))
    assert (paper.compute_chunk, quick.compute_chunk) == (11, 256)
    assert RewardModel(_state_config(inference_batch_size=512), obs_dim=D).compute_chunk == 512
    frames = np.random.default_rng(0).integers(0, 256, (40, 64, 64, 3), np.uint8)
    whole = quick.member_scores(frames, normalized=False)
    quick.config.inference_batch_size = 7  # chunks of 7 frames
    np.testing.assert_allclose(quick.member_scores(frames, normalized=False), whole, atol=1e-6)
