"""SAC: the update against a textbook reference, its guards and counters, reset, resume and the fast paths."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from rankrl.buffer.replay import Batch
from rankrl.config import SACConfig
from rankrl.errors import ConfigError
from rankrl.rl.sac import SAC, soft_bellman_target, tanh_gaussian, td_loss
from rankrl.rl.sac_machinery import load_optimizer_in_place, make_adam, optimizer_tensors

OBS, ACT, B = 5, 2, 64
LOW, HIGH = np.array([-2.0, 0.0]), np.array([2.0, 1.0])


def small_config(**overrides) -> SACConfig:
    return SACConfig(hidden=(32, 32), batch_size=B, device="cpu", **overrides)


def make_batch(seed: int = 0, reward_scale: float = 1.0, b: int = B) -> Batch:
    g = torch.Generator().manual_seed(seed)
    low, high = torch.as_tensor(LOW, dtype=torch.float32), torch.as_tensor(HIGH, dtype=torch.float32)
    return Batch(
        obs=torch.randn(b, OBS, generator=g),
        action=low + (high - low) * torch.rand(b, ACT, generator=g),
        reward=reward_scale * torch.randn(b, generator=g),
        next_obs=torch.randn(b, OBS, generator=g),
        not_done=(torch.rand(b, generator=g) > 0.3).float(),
    )


def snapshot(sac: SAC) -> list[torch.Tensor]:
    return [t.detach().clone() for t in sac._learned_tensors()]


def assert_all_close(a: list[torch.Tensor], b: list[torch.Tensor], **tol) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        torch.testing.assert_close(x, y, **tol)


# --------------------------------------------------------------------------- the update against a reference


class ReferenceSAC:
    """A textbook SAC written independently: unfused critics, torch.optim.Adam, clip_grad_norm_, .backward()."""

    def __init__(self, sac: SAC):
        cfg = sac.config
        self.cfg = cfg
        self.actor_w = [p.detach().clone().requires_grad_() for p in sac.actor.parameters()]
        self.critic_w = [p.detach().clone().requires_grad_() for p in sac.critic.parameters()]
        self.target_w = [p.detach().clone() for p in sac.target_critic.parameters()]
        self.log_alpha = sac.log_alpha.detach().clone().requires_grad_()
        self.opt_actor = torch.optim.Adam(self.actor_w, lr=cfg.actor_lr)
        self.opt_critic = torch.optim.Adam(self.critic_w, lr=cfg.critic_lr)
        self.opt_alpha = torch.optim.Adam([self.log_alpha], lr=cfg.alpha_lr)
        self.center = torch.as_tensor((HIGH + LOW) / 2, dtype=torch.float32)
        self.scale = torch.as_tensor((HIGH - LOW) / 2, dtype=torch.float32)
        self.n = 0

    def policy(self, obs, noise):
        n_layers = len(self.actor_w) // 2
        weights, biases = self.actor_w[:n_layers], self.actor_w[n_layers:]
        h = obs
        for i, (w, b) in enumerate(zip(weights, biases)):
            h = h @ w + b
            if i < n_layers - 1:
                h = F.relu(h)
        mean, raw = h.chunk(2, -1)
        lo, hi = self.cfg.log_std_bounds
        if self.cfg.log_std_squash == "tanh":
            log_std = lo + 0.5 * (hi - lo) * (torch.tanh(raw) + 1)
        else:
            log_std = raw.clamp(lo, hi)
        u = mean + log_std.exp() * noise
        logp = torch.distributions.Normal(mean, log_std.exp()).log_prob(u).sum(-1)
        logp = logp - torch.log1p(-torch.tanh(u).pow(2)).sum(-1)
        return torch.tanh(u), logp

    def q(self, params, obs, action, j):
        n_layers = len(params) // 2
        h = torch.cat([obs, action], -1)
        for i in range(n_layers):
            h = h @ params[i][j] + params[n_layers + i][j, 0]
            if i < n_layers - 1:
                h = F.relu(h)
        return h.squeeze(-1)

    def update(self, batch: Batch, noise: torch.Tensor) -> None:
        cfg = self.cfg
        alpha = self.log_alpha.detach().exp()
        action = (batch.action - self.center) / self.scale
        with torch.no_grad():
            next_a, next_logp = self.policy(batch.next_obs, noise[0])
            next_q = torch.min(self.q(self.target_w, batch.next_obs, next_a, 0), self.q(self.target_w, batch.next_obs, next_a, 1))
            y = (batch.reward + cfg.gamma * batch.not_done * (next_q - alpha * next_logp)).clamp(-cfg.target_q_clip, cfg.target_q_clip)
        loss_fn = F.smooth_l1_loss if cfg.huber else (lambda a, b: 0.5 * F.mse_loss(a, b))
        critic_loss = sum(loss_fn(self.q(self.critic_w, batch.obs, action, j), y) for j in range(2))
        self.opt_critic.zero_grad()
        critic_loss.backward()
        torch.nn.utils.clip_grad_norm_(self.critic_w, cfg.grad_clip)
        self.opt_critic.step()

        a, logp = self.policy(batch.obs, noise[1])
        q_pi = torch.min(self.q(self.critic_w, batch.obs, a, 0), self.q(self.critic_w, batch.obs, a, 1))
        actor_loss = (alpha * logp - q_pi).mean()
        self.opt_actor.zero_grad()
        actor_loss.backward()
        torch.nn.utils.clip_grad_norm_(self.actor_w, cfg.grad_clip)
        self.opt_actor.step()

        target_entropy = -ACT if cfg.target_entropy is None else cfg.target_entropy
        alpha_loss = -(self.log_alpha * (logp.detach() + target_entropy)).mean()
        self.opt_alpha.zero_grad()
        alpha_loss.backward()
        self.opt_alpha.step()

        self.n += 1
        if self.n % cfg.target_update_every == 0:
            with torch.no_grad():
                for t, s in zip(self.target_w, self.critic_w):
                    t.mul_(1 - cfg.tau).add_(cfg.tau * s)


def next_noise(sac: SAC, b: int = B) -> torch.Tensor:
    """The noise SAC's next update will draw."""
    g = torch.Generator()
    g.set_state(sac._gen.get_state())
    return torch.randn((2, b, ACT), generator=g)


@pytest.mark.parametrize(
    "overrides",
    [
        {},  # the paper's settings (Huber, clip 200, grad clip 10)
        {"huber": False, "target_q_clip": 0.5, "grad_clip": 0.05, "target_update_every": 1},  # clipping active
        {"log_std_squash": "clamp", "log_std_bounds": (-20.0, 2.0)},  # SB3's actor
        {"log_std_bounds": (-3.0, 1.0)},
    ],
)
def test_update_matches_textbook_reference(overrides):
    sac = SAC(OBS, ACT, small_config(**overrides), LOW, HIGH, seed=3)
    ref = ReferenceSAC(sac)
    for step in range(5):
        batch = make_batch(step, reward_scale=3.0)
        noise = next_noise(sac)
        sac.update(batch)
        ref.update(batch, noise)
    assert_all_close(list(sac.actor.parameters()), ref.actor_w, rtol=1e-4, atol=1e-6)
    assert_all_close(list(sac.critic.parameters()), ref.critic_w, rtol=1e-4, atol=1e-6)
    assert_all_close(list(sac.target_critic.parameters()), ref.target_w, rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(sac.log_alpha.detach(), ref.log_alpha.detach(), rtol=1e-5, atol=1e-7)
    m = sac.metrics()
    assert m["updates"] == 5 and m["skipped_updates"] == 0
    if "grad_clip" in overrides:
        assert m["critic_grad_norm"] > overrides["grad_clip"]  # the clip was really active
        assert abs(m["target_q"]) <= overrides["target_q_clip"] + 1e-6


# --------------------------------------------------------------------------- pure pieces


def test_soft_bellman_target_bootstraps_unless_terminated_and_clips():
    r = torch.tensor([1.0, 1.0, 300.0])
    not_done = torch.tensor([1.0, 0.0, 1.0])  # a truncated transition is stored with not_done = 1
    next_q = torch.tensor([10.0, 10.0, 10.0])
    next_logp = torch.tensor([-1.0, -1.0, -1.0])
    y = soft_bellman_target(r, not_done, next_q, next_logp, torch.tensor(0.1), gamma=0.99, clip=200.0)
    torch.testing.assert_close(y, torch.tensor([1.0 + 0.99 * 10.1, 1.0, 200.0]))


def test_td_loss_huber_is_linear_for_large_errors():
    q = torch.tensor([[0.0, 0.5], [10.0, 0.0]])
    y = torch.tensor([0.0, 0.0])
    # critic 0: errors 0, 0.5 -> (0 + 0.125) / 2; critic 1: errors 10, 0 -> (9.5 + 0) / 2
    assert float(td_loss(q, y, huber=True)) == pytest.approx(0.0625 + 4.75)
    assert float(td_loss(q, y, huber=False)) == pytest.approx(0.0625 + 25.0)


@pytest.mark.parametrize("grad_clip", [0.01, 1e6])
def test_gradients_are_clipped_to_global_norm(grad_clip):
    sac = SAC(OBS, ACT, small_config(grad_clip=grad_clip), LOW, HIGH, seed=0)
    sac.update(make_batch(0, reward_scale=5.0))
    raw = sac.metrics()
    for net, raw_norm in ((sac.critic, raw["critic_grad_norm"]), (sac.actor, raw["actor_grad_norm"])):
        applied = float(torch.linalg.vector_norm(torch.stack([p.grad.norm() for p in net.parameters()])))
        assert raw_norm > 0.01
        assert applied == pytest.approx(min(raw_norm, grad_clip), rel=1e-4)


def test_tanh_gaussian_log_prob_matches_change_of_variables():
    mean, log_std = torch.randn(1000, 3), torch.rand(1000, 3) - 1
    noise = torch.randn(1000, 3)
    action, logp = tanh_gaussian(mean, log_std, noise)
    u = mean + log_std.exp() * noise
    want = torch.distributions.Normal(mean, log_std.exp()).log_prob(u).sum(-1) - torch.log1p(-torch.tanh(u) ** 2).sum(-1)
    torch.testing.assert_close(logp, want, rtol=1e-4, atol=1e-4)
    assert action.abs().max() < 1


def test_gated_adam_matches_plain_adam_and_skips_exactly():
    torch.manual_seed(0)
    p = torch.randn(10, requires_grad=True)
    q = p.detach().clone().requires_grad_()
    skip = torch.zeros(())
    ours = make_adam([p], lr=1e-2, skip=skip)
    theirs = torch.optim.Adam([q], lr=1e-2)
    for i in range(6):
        g = torch.randn(10)
        if i == 3:  # a skipped step, even with NaN gradients, changes nothing
            before = [t.clone() for t in (p.detach(), *optimizer_tensors(ours))]
            skip.fill_(1.0)
            p.grad = torch.full((10,), float("nan"))
            ours.step()
            skip.fill_(0.0)
            assert_all_close([p.detach(), *optimizer_tensors(ours)], before, rtol=0, atol=0)
            continue
        p.grad, q.grad = g.clone(), g.clone()
        ours.step()
        theirs.step()
    torch.testing.assert_close(p.detach(), q.detach(), rtol=1e-5, atol=1e-7)
    assert float(ours.state[p]["step"]) == 5


def test_optimizer_loads_in_place():
    p = torch.randn(4, requires_grad=True)
    opt = make_adam([p], lr=0.1, skip=torch.zeros(()))
    tensors = optimizer_tensors(opt)
    other = torch.optim.Adam([torch.randn(4, requires_grad=True)], lr=0.1)
    other.param_groups[0]["params"][0].grad = torch.ones(4)
    other.step()
    load_optimizer_in_place(opt, other.state_dict())
    assert all(a is b for a, b in zip(optimizer_tensors(opt), tensors))
    torch.testing.assert_close(opt.state[p]["exp_avg"], torch.full((4,), 0.1))
    assert float(opt.state[p]["step"]) == 1


# --------------------------------------------------------------------------- SAC behaviour


def test_act_shapes_bounds_and_determinism():
    sac = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=0)
    obs = np.random.default_rng(0).normal(size=(100, OBS)).astype(np.float32)
    single = sac.act(obs[0])
    assert single.shape == (ACT,) and single.dtype == np.float32
    many = sac.act(obs)
    assert many.shape == (100, ACT)
    assert (many >= LOW).all() and (many <= HIGH).all()
    det = sac.act(obs, deterministic=True)
    np.testing.assert_array_equal(det, sac.act(obs, deterministic=True))
    threads = torch.get_num_threads()
    np.testing.assert_allclose(sac.act(obs[3], deterministic=True), det[3], rtol=1e-5, atol=1e-6)  # one-thread path
    assert torch.get_num_threads() == threads
    mean, _ = sac.actor(torch.as_tensor(obs))
    want = LOW + (np.tanh(mean.detach().numpy()) + 1) / 2 * (HIGH - LOW)
    np.testing.assert_allclose(det, want, rtol=1e-5, atol=1e-6)
    assert not np.allclose(sac.act(obs), sac.act(obs))  # stochastic actions differ
    with pytest.raises(ValueError, match="low < high"):
        SAC(OBS, ACT, small_config(), HIGH, LOW, seed=0)


def test_same_seed_same_network_and_no_global_rng_use():
    torch.manual_seed(123)
    before = torch.get_rng_state()
    a = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=7)
    assert torch.equal(torch.get_rng_state(), before)
    b = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=7)
    c = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=8)
    assert_all_close(list(a.actor.parameters()), list(b.actor.parameters()), rtol=0, atol=0)
    assert not torch.equal(next(a.actor.parameters()), next(c.actor.parameters()))
    assert_all_close(list(a.target_critic.parameters()), list(a.critic.parameters()), rtol=0, atol=0)


def test_target_update_rule_and_frequency():
    sac = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=0)
    target0 = [p.detach().clone() for p in sac.target_critic.parameters()]
    sac.update(make_batch(0))
    assert_all_close(list(sac.target_critic.parameters()), target0, rtol=0, atol=0)  # update 1: no target update
    sac.update(make_batch(1))
    tau = sac.config.tau
    want = [(1 - tau) * t + tau * c.detach() for t, c in zip(target0, sac.critic.parameters())]
    assert_all_close(list(sac.target_critic.parameters()), want, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("target_entropy, direction", [(50.0, 1), (-50.0, -1)])
def test_alpha_moves_towards_target_entropy(target_entropy, direction):
    sac = SAC(OBS, ACT, small_config(target_entropy=target_entropy), LOW, HIGH, seed=0)
    alpha0 = sac.alpha
    assert alpha0 == pytest.approx(0.1)
    for step in range(3):
        sac.update(make_batch(step))
    assert (sac.alpha - alpha0) * direction > 0


def test_adam_lowers_log_alpha_by_its_learning_rate_per_update():
    """While the entropy is above target, alpha = alpha0 * exp(-lr * t) whatever the gradient's size.

    This is why the paper's alpha_lr = 1e-4 leaves the policy near-uniform for ~30k updates
    (docs/sac.md, docs/learning.md section 7).
    """
    lr, updates = 1e-2, 20
    sac = SAC(OBS, ACT, small_config(target_entropy=-50.0, alpha_lr=lr), LOW, HIGH, seed=0)
    for step in range(updates):
        sac.update(make_batch(step))
    assert math.log(sac.alpha) == pytest.approx(math.log(0.1) - lr * updates, abs=1e-3)


def test_default_target_entropy_is_minus_action_dim():
    assert SAC(OBS, ACT, small_config(), LOW, HIGH, seed=0).target_entropy == -ACT


def test_critic_loss_guard_skips_the_whole_update():
    sac = SAC(OBS, ACT, small_config(huber=False), LOW, HIGH, seed=0)
    sac.update(make_batch(0))
    sac.metrics()
    before = snapshot(sac)
    # MSE against rewards of 1e4 clipped at 200: critic loss ~ 2e4 > 1000.  Two calls: one reaches the target update.
    sac.update(make_batch(1, reward_scale=1e4))
    sac.update(make_batch(2, reward_scale=1e4))
    assert_all_close(snapshot(sac), before, rtol=0, atol=0)
    m = sac.metrics()
    assert m["skipped_updates"] == 2 and math.isnan(m["critic_loss"])
    sac.update(make_batch(3))
    assert any(not torch.equal(x, y) for x, y in zip(snapshot(sac), before))
    assert sac.metrics()["skipped_updates"] == 0


def test_non_finite_loss_is_skipped_without_poisoning_parameters():
    sac = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=0)
    before = snapshot(sac)
    bad = make_batch(0)
    bad = bad.with_reward(torch.full_like(bad.reward, float("nan")))
    sac.update(bad)
    assert_all_close(snapshot(sac), before, rtol=0, atol=0)
    assert sac.metrics()["skipped_updates"] == 1


def test_truncation_keeps_bootstrapping_in_the_update():
    """With not_done = 1 (truncated) the critic regresses on r + gamma * V(s'); with 0 (terminated) on r."""
    def critic_after(not_done: float) -> list[torch.Tensor]:
        sac = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=0)
        batch = make_batch(0)
        sac.update(Batch(batch.obs, batch.action, batch.reward, batch.next_obs, torch.full((B,), not_done)))
        return [p.detach() for p in sac.critic.parameters()], sac.metrics()["target_q"]

    (boot, boot_target), (term, term_target) = critic_after(1.0), critic_after(0.0)
    assert term_target == pytest.approx(float(make_batch(0).reward.mean()), rel=1e-5)
    assert boot_target != pytest.approx(term_target)
    assert any(not torch.equal(x, y) for x, y in zip(boot, term))


def test_update_makes_no_host_sync(monkeypatch):
    sac = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=0)
    batch = make_batch(0)

    def forbidden(*args, **kwargs):
        raise AssertionError("host sync inside SAC.update")

    for name in ("item", "tolist", "numpy", "__bool__", "__float__", "__int__"):
        monkeypatch.setattr(torch.Tensor, name, forbidden)
    for _ in range(2):
        sac.update(batch)
    monkeypatch.undo()
    assert sac.metrics()["updates"] == 2


def test_metrics_average_applied_updates():
    sac = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=0)
    sac.update(make_batch(0))
    first = sac.metrics()
    sac.update(make_batch(1))
    sac.update(make_batch(2))
    both = sac.metrics()
    assert set(first) >= {"critic_loss", "actor_loss", "alpha_loss", "alpha", "q", "entropy", "skipped_updates", "updates"}
    assert both["updates"] == 3 and first["updates"] == 1
    assert both["alpha"] == pytest.approx(sac.alpha)
    assert math.isnan(sac.metrics()["critic_loss"])  # nothing since the last call


def test_reset_critic_keeps_actor_and_alpha():
    sac = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=0)
    for step in range(4):
        sac.update(make_batch(step))
    actor = [p.detach().clone() for p in sac.actor.parameters()]
    actor_moments = [t.clone() for t in optimizer_tensors(sac.actor_opt)]
    critic = [p.detach().clone() for p in sac.critic.parameters()]
    log_alpha = sac.log_alpha.detach().clone()
    sac.reset_critic()
    assert_all_close(list(sac.actor.parameters()), actor, rtol=0, atol=0)
    assert_all_close(optimizer_tensors(sac.actor_opt), actor_moments, rtol=0, atol=0)
    torch.testing.assert_close(sac.log_alpha.detach(), log_alpha, rtol=0, atol=0)
    assert all(not torch.equal(a, b.detach()) for a, b in zip(critic, sac.critic.parameters()))
    assert_all_close(list(sac.target_critic.parameters()), [p.detach() for p in sac.critic.parameters()], rtol=0, atol=0)
    assert all(float(t.abs().sum()) == 0 for t in optimizer_tensors(sac.critic_opt))
    sac.update(make_batch(9))  # still trains
    assert sac.metrics()["skipped_updates"] == 0


def test_state_dict_round_trip_gives_identical_next_update():
    a = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=0)
    for step in range(3):
        a.update(make_batch(step))
    buffer = io.BytesIO()
    torch.save(a.state_dict(), buffer)
    buffer.seek(0)
    b = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=99)
    b.load_state_dict(torch.load(buffer, weights_only=False))
    obs = np.zeros(OBS, np.float32)
    np.testing.assert_array_equal(a.act(obs), b.act(obs))  # the policy RNG is restored too
    a.metrics()
    for step in range(3, 5):  # update 4 also updates the targets
        a.update(make_batch(step))
        b.update(make_batch(step))
    assert_all_close(snapshot(a), snapshot(b), rtol=0, atol=0)
    assert a.metrics() == b.metrics()
    assert a.n_updates == b.n_updates == 5


def test_fused_and_unfused_critics_give_the_same_updates():
    fused = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=1)
    plain = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=1, fused_critics=False)
    for step in range(4):
        fused.update(make_batch(step))
        plain.update(make_batch(step))
    assert_all_close(snapshot(fused), snapshot(plain), rtol=1e-4, atol=1e-6)


def precision_state() -> tuple[str, str, str]:
    return (
        torch.get_float32_matmul_precision(),
        torch.backends.mkldnn.matmul.fp32_precision,
        torch.backends.cuda.matmul.fp32_precision,
    )


def test_medium_matmul_precision_stays_close_to_exact_and_leaves_torch_as_it_was():
    exact = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=3)
    medium = SAC(OBS, ACT, small_config(matmul_precision="medium"), LOW, HIGH, seed=3)
    start = snapshot(exact)
    before = precision_state()
    for step in range(5):
        exact.update(make_batch(step))
        medium.update(make_batch(step))
    assert precision_state() == before
    medium.act(np.zeros(OBS, np.float32))
    assert precision_state() == before
    # bfloat16 products carry 8 mantissa bits; the two paths part by a few percent of how far
    # the updates moved each tensor (measured: at most 4%).
    for a, b, a0 in zip(snapshot(exact), snapshot(medium), start):
        assert float((a - b).abs().sum()) <= 0.1 * float((a - a0).abs().sum())
    me, mm = exact.metrics(), medium.metrics()
    assert mm["critic_loss"] == pytest.approx(me["critic_loss"], rel=2e-2)
    assert mm["q"] == pytest.approx(me["q"], rel=2e-2, abs=1e-3)


def test_matmul_precision_is_restored_even_when_the_update_raises():
    sac = SAC(OBS, ACT, small_config(matmul_precision="medium"), LOW, HIGH, seed=0)
    before = precision_state()
    batch = make_batch(0)
    with pytest.raises(ValueError):
        sac.update(batch.with_reward(batch.reward[:, None]))
    assert precision_state() == before


def test_the_clamped_log_std_starts_wide_and_both_squashes_keep_their_bounds():
    obs = torch.randn(4096, OBS)
    smooth = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=0)
    clamped = SAC(OBS, ACT, small_config(log_std_squash="clamp", log_std_bounds=(-20.0, 2.0)), LOW, HIGH, seed=0)
    with torch.no_grad():
        _, smooth_log_std = smooth.actor(obs)
        _, clamped_log_std = clamped.actor(obs)
    # the same initial weights: tanh maps a raw output near 0 to the interval's middle, clamp keeps it
    assert smooth_log_std.mean().item() == pytest.approx(-1.5, abs=0.5)  # std about 0.22
    assert clamped_log_std.mean().item() == pytest.approx(0.0, abs=0.5)  # std about 1
    for sac, (lo, hi) in ((smooth, (-5.0, 2.0)), (clamped, (-20.0, 2.0))):
        last = sac.actor.biases[-1]
        for value, bound in ((-1e3, lo), (1e3, hi)):
            with torch.no_grad():
                last[ACT:] = value
                _, log_std = sac.actor(obs)
            torch.testing.assert_close(log_std, torch.full_like(log_std, bound))


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("log_std_squash", "softplus", r"sac\.log_std_squash.*\['tanh', 'clamp'\]"),
        ("log_std_bounds", (2.0, -5.0), r"sac\.log_std_bounds.*low < high"),
        ("log_std_bounds", (-5.0,), r"sac\.log_std_bounds.*two numbers"),
    ],
)
def test_bad_log_std_settings_are_config_errors(field, value, match):
    from rankrl.config import get_preset
    from rankrl.validation import validate

    cfg = get_preset("quickstart")
    setattr(cfg.sac, field, value)
    with pytest.raises(ConfigError, match=match):
        validate(cfg)


def test_bad_matmul_precision_is_a_config_error():
    from rankrl.config import get_preset
    from rankrl.validation import validate

    cfg = get_preset("quickstart")
    cfg.sac.matmul_precision = "low"
    with pytest.raises(ConfigError, match=r"sac.matmul_precision.*highest.*high.*medium"):
        validate(cfg)


def test_bad_device_raises_config_error():
    with pytest.raises(ConfigError, match="sac.device"):
        SAC(OBS, ACT, small_config().__class__(device="tpu"), LOW, HIGH, seed=0)
    if not torch.cuda.is_available():
        with pytest.raises(ConfigError, match="CUDA is not available"):
            SAC(OBS, ACT, SACConfig(device="cuda"), LOW, HIGH, seed=0)


def test_batch_shape_errors_name_the_shapes():
    sac = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=0)
    batch = make_batch(0)
    with pytest.raises(ValueError, match="reward and not_done"):
        sac.update(batch.with_reward(batch.reward[:, None]))
    with pytest.raises(ValueError, match=r"obs \[B, 5\]"):
        sac.update(Batch(batch.obs[:, :3], batch.action, batch.reward, batch.next_obs, batch.not_done))


@pytest.mark.slow
def test_compiled_update_matches_eager():
    eager = SAC(OBS, ACT, small_config(), LOW, HIGH, seed=2)
    compiled = SAC(OBS, ACT, small_config(compile=True), LOW, HIGH, seed=2)
    for step in range(3):
        eager.update(make_batch(step))
        compiled.update(make_batch(step))
    assert_all_close(snapshot(compiled), snapshot(eager), rtol=1e-4, atol=1e-6)
    assert compiled.metrics()["critic_loss"] == pytest.approx(eager.metrics()["critic_loss"], rel=1e-5)
    before = snapshot(compiled)
    bad = make_batch(9)
    compiled.update(bad.with_reward(torch.full_like(bad.reward, float("nan"))))  # the guard also works compiled
    assert_all_close(snapshot(compiled), before, rtol=0, atol=0)
    assert compiled.metrics()["skipped_updates"] == 1
