"""Soft Actor-Critic (Haarnoja et al., 2018), the way rankrl's loop needs it.

Read top to bottom:

1. small pure functions: the tanh-Gaussian policy sample, the soft Bellman
   target, the TD loss;
2. the networks: a tanh-Gaussian ``Actor`` and ``TwinCritic``, both critics
   in one module with stacked weights, so each layer of both critics is one
   batched matmul;
3. ``SAC``: owns the networks and runs the update (critic loss, actor loss,
   temperature, target update), ``act``, ``metrics``, ``reset_critic`` and the
   exact-resume ``state_dict``.

The speed machinery lives beside it in :mod:`rankrl.rl.sac_machinery`: the
optimisers' on-device skip flag (how an update whose critic loss exceeds
``max_critic_loss`` is skipped without reading the loss back to the host), the
precision and thread contexts, and CUDA-graph capture (the update runs eager,
compiled, or replayed from a graph; the same numbers either way).

Equations (``B`` the batch, ``a~`` fresh policy samples, ``alpha = exp(log_alpha)``)::

    y        = clip(r + gamma * (1 - terminated) * (min_j Qtarg_j(s', a~') - alpha * log pi(a~'|s')), +-target_q_clip)
    L_Q      = sum_j mean_B huber(Q_j(s, a) - y)
    L_pi     = mean_B (alpha * log pi(a~|s) - min_j Q_j(s, a~))           (with the critics just updated)
    L_alpha  = -mean_B log_alpha * (log pi(a~|s) + target_entropy)
    Qtarg   <- (1 - tau) Qtarg + tau Q                                    every target_update_every updates

An update is applied only if ``L_Q <= max_critic_loss`` (and finite); otherwise
nothing changes: not the critics, the actor, alpha, the targets, nor any
optimiser moment.  Gradients are clipped to ``grad_clip`` in global norm per
network.  Actions are learnt in ``[-1, 1]`` and mapped to the environment's
bounds in ``act``; the buffer's actions (environment scale) are mapped back.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.nn.utils import clip_grad_norm_

from rankrl.config import SACConfig
from rankrl.devices import resolve_device
from rankrl.errors import ConfigError
from rankrl.rl.sac_machinery import (
    SMALL_ACT_BATCH,
    CapturedUpdate,
    capture_update,
    load_optimizer_in_place,
    make_adam,
    matmul_precision,
    one_cpu_thread,
    optimizer_tensors,
    to_cpu,
)

if TYPE_CHECKING:
    from rankrl.buffer.replay import Batch

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
METRIC_NAMES = (
    "critic_loss",
    "actor_loss",
    "alpha_loss",
    "q",
    "target_q",
    "entropy",
    "critic_grad_norm",
    "actor_grad_norm",
)
"""Per-update values that ``SAC.metrics`` averages over the updates applied since its last call."""


# ----------------------------------------------------------------------------- pure functions


def tanh_gaussian(mean: Tensor, log_std: Tensor, noise: Tensor) -> tuple[Tensor, Tensor]:
    """Reparameterised sample ``tanh(mean + std * noise)`` and its log-density ``[B]``.

    The tanh correction ``log(1 - tanh(u)^2)`` is written as
    ``2 * (log 2 - u - softplus(-2u))``, which is exact and stable for large |u|.

    Args:
        mean: [B, A] the Gaussian's mean before tanh.
        log_std: [B, A] its log standard deviation.
        noise: [B, A] standard normal draws.
    """
    u = mean + log_std.exp() * noise
    gauss = (-0.5 * noise.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
    squash = (2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))).sum(-1)
    return torch.tanh(u), gauss - squash


def soft_bellman_target(
    reward: Tensor,
    not_done: Tensor,
    next_q: Tensor,
    next_logp: Tensor,
    alpha: Tensor,
    gamma: float,
    clip: float,
) -> Tensor:
    """``clip(r + gamma * not_done * (next_q - alpha * next_logp), -clip, clip)``.

    ``not_done`` is ``1 - terminated``: a time-limit truncation still bootstraps.

    Args:
        reward: [B] rewards.
        not_done: [B] 1 unless the transition ended in a terminal state.
        next_q: [B] the smaller target critic's value of the next state and sampled action.
        next_logp: [B] the log-probability of that action.
        alpha: the entropy temperature.
        gamma: the discount.
        clip: the bound on the target (``sac.target_q_clip``).
    """
    target = reward + gamma * not_done * (next_q - alpha * next_logp)
    return target.clamp(-clip, clip)


def td_loss(q: Tensor, target: Tensor, huber: bool) -> Tensor:
    """Sum over critics of the mean Huber (delta 1) or squared (halved) TD error; ``q`` is ``[n_critics, B]``.

    Args:
        q: [n_critics, B] the critics' values.
        target: [B] the TD target.
        huber: Huber (delta 1) rather than halved squared error.
    """
    target = target.expand_as(q)
    if huber:
        per_item = F.huber_loss(q, target, reduction="none", delta=1.0)
    else:
        per_item = 0.5 * (q - target).pow(2)
    return per_item.mean(-1).sum()


# ----------------------------------------------------------------------------- networks


def _fill_uniform_(tensor: Tensor, fan_in: int, generator: torch.Generator) -> None:
    """PyTorch's default Linear init, U(-1/sqrt(fan_in), 1/sqrt(fan_in)), drawn on the CPU.

    Drawing on the CPU from the SAC's own generator makes the initial weights
    the same on every device and leaves torch's global RNG untouched.
    """
    bound = 1.0 / math.sqrt(fan_in)
    values = torch.empty(tensor.shape, dtype=tensor.dtype).uniform_(-bound, bound, generator=generator)
    with torch.no_grad():
        tensor.copy_(values)


class Actor(nn.Module):
    """MLP ``obs -> (mean, log_std)`` of a tanh-squashed Gaussian over ``[-1, 1]^A``.

    ``log_std_squash`` maps the raw output into ``log_std_bounds``: ``tanh`` smoothly (PEBBLE's
    and CleanRL's actor; gradients never vanish), ``clamp`` by clamping (Stable-Baselines3's).
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int],
        generator: torch.Generator,
        log_std_bounds: tuple[float, float] = (LOG_STD_MIN, LOG_STD_MAX),
        log_std_squash: str = "tanh",
    ):
        super().__init__()
        self.log_std_min, self.log_std_max = (float(b) for b in log_std_bounds)
        self.smooth = log_std_squash == "tanh"
        sizes = (obs_dim, *hidden, 2 * act_dim)
        self.weights = nn.ParameterList(nn.Parameter(torch.empty(i, o)) for i, o in zip(sizes[:-1], sizes[1:]))
        self.biases = nn.ParameterList(nn.Parameter(torch.empty(o)) for o in sizes[1:])
        self.reset_parameters(generator)

    def reset_parameters(self, generator: torch.Generator) -> None:
        for w, b in zip(self.weights, self.biases):
            _fill_uniform_(w, w.shape[0], generator)
            _fill_uniform_(b, w.shape[0], generator)

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        h = obs
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = torch.addmm(b, h, w)
            if i < last:
                h = h.relu_()
        mean, raw_log_std = h.chunk(2, dim=-1)
        if self.smooth:
            log_std = self.log_std_min + 0.5 * (self.log_std_max - self.log_std_min) * (torch.tanh(raw_log_std) + 1.0)
        else:
            log_std = raw_log_std.clamp(self.log_std_min, self.log_std_max)
        return mean, log_std

    def sample(self, obs: Tensor, noise: Tensor) -> tuple[Tensor, Tensor]:
        """Action in ``(-1, 1)^A`` and its log-probability, for standard-normal ``noise [B, A]``."""
        mean, log_std = self(obs)
        return tanh_gaussian(mean, log_std, noise)


class TwinCritic(nn.Module):
    """``n`` Q-networks ``(obs, action) -> Q`` with stacked weights ``[n, in, out]``.

    Fused (default): every layer of all critics is one ``baddbmm``.  Unfused:
    the same weights, one critic after the other (the plain reference path).
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int],
        generator: torch.Generator,
        n: int = 2,
        fused: bool = True,
    ):
        super().__init__()
        self.n = n
        self.fused = fused
        sizes = (obs_dim + act_dim, *hidden, 1)
        self.weights = nn.ParameterList(nn.Parameter(torch.empty(n, i, o)) for i, o in zip(sizes[:-1], sizes[1:]))
        self.biases = nn.ParameterList(nn.Parameter(torch.empty(n, 1, o)) for o in sizes[1:])
        self.reset_parameters(generator)

    def reset_parameters(self, generator: torch.Generator) -> None:
        for w, b in zip(self.weights, self.biases):
            _fill_uniform_(w, w.shape[1], generator)
            _fill_uniform_(b, w.shape[1], generator)

    def forward(self, obs: Tensor, action: Tensor) -> Tensor:
        """Q-values ``[n, B]``."""
        x = torch.cat([obs, action], dim=-1)
        last = len(self.weights) - 1
        if self.fused:
            h = x.unsqueeze(0).expand(self.n, *x.shape)
            for i, (w, b) in enumerate(zip(self.weights, self.biases)):
                h = torch.baddbmm(b, h, w)
                if i < last:
                    h = h.relu_()
            return h.squeeze(-1)
        qs = []
        for j in range(self.n):
            h = x
            for i, (w, b) in enumerate(zip(self.weights, self.biases)):
                h = torch.addmm(b[j], h, w[j])
                if i < last:
                    h = h.relu_()
            qs.append(h.squeeze(-1))
        return torch.stack(qs)


# ----------------------------------------------------------------------------- SAC


class SAC:
    """Soft Actor-Critic with fused twin critics, a skip guard on the critic loss and no host syncs in ``update``.

    ``cuda_graphs`` (default: on when the device is CUDA) captures the update
    once per batch size and replays it; ``config.compile`` wraps the update in
    ``torch.compile`` (errors propagate: it was asked for).  If CUDA graph
    capture fails, the eager path is used with a warning.  All paths give the
    same numbers up to floating-point rounding.

    Args:
        obs_dim: observation size ``D``.
        act_dim: action size ``A``.
        config: network widths, learning rates, discount, target clip, skip threshold, device, ...
        action_low: the environment's lower action bounds ``[A]``.
        action_high: the environment's upper action bounds ``[A]``.
        seed: seeds the network initialisation and the policy noise.
        fused_critics: every layer of both critics in one batched matmul; False runs the
            critics one after the other (the plain reference path).
        cuda_graphs: capture and replay the update on CUDA (None: on for a CUDA device).

    Raises:
        ValueError: a dimension below 1, or action bounds of the wrong shape, not finite,
            or with ``low >= high``.
        ConfigError: ``config.hidden`` is empty or holds a width below 1, or ``config.device``
            is unavailable.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        config: SACConfig,
        action_low: np.ndarray | Sequence[float],
        action_high: np.ndarray | Sequence[float],
        seed: int,
        *,
        fused_critics: bool = True,
        cuda_graphs: bool | None = None,
    ):
        if obs_dim < 1 or act_dim < 1:
            raise ValueError(f"SAC: obs_dim and act_dim must be >= 1, got {obs_dim} and {act_dim}")
        low = np.asarray(action_low, dtype=np.float32).reshape(-1)
        high = np.asarray(action_high, dtype=np.float32).reshape(-1)
        if low.shape != (act_dim,) or high.shape != (act_dim,):
            raise ValueError(f"SAC: action bounds must have shape ({act_dim},); got {low.shape} and {high.shape}")
        if not (np.isfinite(low).all() and np.isfinite(high).all() and (low < high).all()):
            raise ValueError(f"SAC: action bounds must be finite with low < high; got low={low}, high={high}")
        if not config.hidden or any(h < 1 for h in config.hidden):
            raise ConfigError("sac.hidden", config.hidden, "a non-empty list of positive layer widths")

        self.config = config
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.device = resolve_device(config.device, "sac.device")
        self.target_entropy = float(-act_dim if config.target_entropy is None else config.target_entropy)
        self._init_gen = torch.Generator().manual_seed(seed)  # network (re)initialisation, on the CPU
        self._gen = torch.Generator(device=self.device).manual_seed(seed + 1)  # policy noise
        self._act_center = torch.as_tensor((high + low) / 2, device=self.device)
        self._act_scale = torch.as_tensor((high - low) / 2, device=self.device)

        self.actor = Actor(
            obs_dim, act_dim, config.hidden, self._init_gen, config.log_std_bounds, config.log_std_squash
        ).to(self.device)
        self.critic = TwinCritic(obs_dim, act_dim, config.hidden, self._init_gen, fused=fused_critics).to(self.device)
        self.target_critic = TwinCritic(obs_dim, act_dim, config.hidden, self._init_gen, fused=fused_critics).to(self.device)
        self.target_critic.load_state_dict(self.critic.state_dict())
        self.target_critic.requires_grad_(False)
        self.log_alpha = torch.tensor(math.log(config.init_alpha), device=self.device, requires_grad=True)

        # Device-side state of the update loop.  Shape [1] where torch.compile (2.13) would drop
        # in-place updates of a 0-dim input; the optimisers' skip flag must be 0-dim.
        self._skip = torch.zeros((), device=self.device)  # 1.0: the optimisers skip this step
        self._ok = torch.zeros(1, dtype=torch.bool, device=self.device)  # was the last update applied?
        self._sums = torch.zeros(len(METRIC_NAMES), device=self.device)
        self._applied = torch.zeros(1, device=self.device)
        self.actor_opt = make_adam(self.actor.parameters(), config.actor_lr, self._skip)
        self.critic_opt = make_adam(self.critic.parameters(), config.critic_lr, self._skip)
        self.alpha_opt = make_adam([self.log_alpha], config.alpha_lr, self._skip)

        self.n_updates = 0
        self._calls_since_metrics = 0

        self._step_fn: Callable[..., None] = self._step
        if config.compile:
            self._step_fn = torch.compile(self._step)
        self.use_cuda_graphs = self.device.type == "cuda" if cuda_graphs is None else bool(cuda_graphs and self.device.type == "cuda")
        self._graphs: dict[int, CapturedUpdate] = {}

    # ------------------------------------------------------------------ acting

    @property
    def alpha(self) -> float:
        """The current temperature ``exp(log_alpha)`` (syncs)."""
        return float(self.log_alpha.detach().exp())

    @torch.inference_mode()
    def act(self, obs: np.ndarray, deterministic: bool = False) -> np.ndarray:
        """The policy's action for one observation or a batch.

        Args:
            obs: one observation ``[D]`` or a batch ``[N, D]``.
            deterministic: take the mean action ``tanh(mean)`` instead of a sample.

        Returns:
            The action ``[A]`` (or ``[N, A]``), in ``[action_low, action_high]``.
        """
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        single = x.ndim == 1
        x = x.unsqueeze(0) if single else x
        small = self.device.type == "cpu" and x.shape[0] <= SMALL_ACT_BATCH
        with one_cpu_thread(small), matmul_precision(self.config.matmul_precision):
            mean, log_std = self.actor(x)
            if deterministic:
                u = mean
            else:
                u = mean + log_std.exp() * torch.randn(mean.shape, generator=self._gen, device=self.device)
            action = (torch.tanh(u) * self._act_scale + self._act_center).cpu().numpy()
        return action[0] if single else action

    # ------------------------------------------------------------------ learning

    def _step(self, obs: Tensor, action: Tensor, reward: Tensor, next_obs: Tensor, not_done: Tensor, noise: Tensor) -> None:
        """One SAC update (critic, actor, temperature) from tensors; pure device work, no host sync."""
        cfg = self.config
        alpha = self.log_alpha.detach().exp()
        action = (action - self._act_center) / self._act_scale  # environment scale -> [-1, 1]

        # 1. Critics: regress both Q's onto the clipped soft Bellman target of the target critics.
        with torch.no_grad():
            next_action, next_logp = self.actor.sample(next_obs, noise[0])
            next_q = self.target_critic(next_obs, next_action).min(0).values
            target = soft_bellman_target(reward, not_done, next_q, next_logp, alpha, cfg.gamma, cfg.target_q_clip)
        q = self.critic(obs, action)
        critic_loss = td_loss(q, target, cfg.huber)
        # The skip guard, on the device: every optimiser below skips its step when the loss is too large.
        ok = (critic_loss <= cfg.max_critic_loss) & critic_loss.isfinite()
        self._skip.copy_(~ok)
        critic_params = self.critic_opt.param_groups[0]["params"]
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward(inputs=critic_params)
        critic_norm = clip_grad_norm_(critic_params, cfg.grad_clip)
        self.critic_opt.step()

        # 2. Actor: maximise min_j Q_j(s, a~) + alpha * entropy under the updated critics.
        #    backward(inputs=actor) computes no weight gradients for the critics.
        pi_action, logp = self.actor.sample(obs, noise[1])
        q_pi = self.critic(obs, pi_action).min(0).values
        actor_loss = (alpha * logp - q_pi).mean()
        actor_params = self.actor_opt.param_groups[0]["params"]
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward(inputs=actor_params)
        actor_norm = clip_grad_norm_(actor_params, cfg.grad_clip)
        self.actor_opt.step()

        # 3. Temperature: move the policy's entropy towards the target entropy.  L_alpha is
        #    linear in log_alpha, so its gradient is written down instead of back-propagated.
        logp = logp.detach()
        entropy_gap = logp + self.target_entropy
        alpha_loss = -(self.log_alpha.detach() * entropy_gap).mean()
        self.log_alpha.grad = -entropy_gap.mean()
        self.alpha_opt.step()

        # 4. Metrics stay on the device until metrics() is called.
        with torch.no_grad():
            values = torch.stack(
                [critic_loss, actor_loss, alpha_loss, q.mean(), target.mean(), -logp.mean(), critic_norm, actor_norm]
            ).detach()
            self._sums.add_(torch.where(ok, values, 0.0))
            self._applied.add_(ok.to(self._applied.dtype))
            self._ok.copy_(ok)

    @torch.no_grad()
    def _target_update(self) -> None:
        """Polyak-average the target critics towards the critics, unless the last update was skipped."""
        weight = self._ok.to(torch.float32) * self.config.tau
        for target, source in zip(self.target_critic.parameters(), self.critic.parameters()):
            target.lerp_(source, weight)

    def update(self, batch: Batch) -> None:
        """One gradient update: critics, actor, temperature, and the targets every ``target_update_every``.

        Nothing is read back to the host; call :meth:`metrics` to see the losses.  When the
        critic loss exceeds ``config.max_critic_loss`` (or is not finite) nothing changes,
        but the update is counted.

        Args:
            batch: a :class:`~rankrl.buffer.replay.Batch` with tensors on this device
                (``obs [B, D]``, ``action [B, A]`` in the environment's scale, ``reward [B]``,
                ``next_obs [B, D]``, ``not_done [B]``).

        Raises:
            ValueError: the batch's tensors do not have those shapes.
        """
        with matmul_precision(self.config.matmul_precision):
            self._update(batch)

    def _update(self, batch: Batch) -> None:
        b = batch.obs.shape[0]
        if batch.obs.shape != (b, self.obs_dim) or batch.action.shape != (b, self.act_dim):
            raise ValueError(
                f"SAC.update: batch obs [B, {self.obs_dim}] and action [B, {self.act_dim}] expected; "
                f"got {tuple(batch.obs.shape)} and {tuple(batch.action.shape)}"
            )
        if batch.reward.shape != (b,) or batch.not_done.shape != (b,):
            raise ValueError(
                f"SAC.update: reward and not_done must have shape ({b},); "
                f"got {tuple(batch.reward.shape)} and {tuple(batch.not_done.shape)}"
            )
        graph = self._graph_for(b) if self.use_cuda_graphs else None
        if graph is not None:
            for name in ("obs", "action", "reward", "next_obs", "not_done"):
                graph.inputs[name].copy_(getattr(batch, name), non_blocking=True)
            graph.inputs["noise"].normal_(generator=self._gen)
            graph.step.replay()
        else:
            noise = torch.randn((2, b, self.act_dim), generator=self._gen, device=self.device)
            self._step_fn(batch.obs, batch.action, batch.reward, batch.next_obs, batch.not_done, noise)
        self.n_updates += 1
        self._calls_since_metrics += 1
        if self.n_updates % self.config.target_update_every == 0:
            if graph is not None:
                graph.target.replay()
            else:
                self._target_update()

    # ------------------------------------------------------------------ logging

    @property
    def updates_since_metrics(self) -> int:
        """``update`` calls (applied or skipped) since :meth:`metrics` last ran."""
        return self._calls_since_metrics

    def metrics(self) -> dict[str, float]:
        """Means over the updates applied since the last call, plus counters; the one host sync.

        Returns:
            ``critic_loss``, ``actor_loss``, ``alpha_loss``, ``q``, ``target_q``, ``entropy``,
            ``critic_grad_norm``, ``actor_grad_norm`` (NaN when no update was applied),
            ``alpha``, ``skipped_updates`` (since the last call) and ``updates`` (in all).
        """
        values = torch.cat([self._sums, self._applied, self.log_alpha.detach().exp().view(1)]).cpu()
        applied = float(values[-2])
        out: dict[str, float] = {
            name: (float(v) / applied if applied > 0 else float("nan")) for name, v in zip(METRIC_NAMES, values)
        }
        out["alpha"] = float(values[-1])
        out["skipped_updates"] = float(self._calls_since_metrics - applied)
        out["updates"] = float(self.n_updates)
        self._sums.zero_()
        self._applied.zero_()
        self._calls_since_metrics = 0
        return out

    # ------------------------------------------------------------------ critic reset and checkpoints

    @torch.no_grad()
    def reset_critic(self) -> None:
        """Fresh critics, targets equal to them, and a fresh critic optimiser; actor and alpha are kept.

        Done in place (new values in the same tensors) so captured graphs and
        compiled code stay valid.
        """
        self.critic.reset_parameters(self._init_gen)
        for target, source in zip(self.target_critic.parameters(), self.critic.parameters()):
            target.copy_(source)
        for t in optimizer_tensors(self.critic_opt):
            t.zero_()

    def state_dict(self) -> dict[str, Any]:
        """An exact resume point: after :meth:`load_state_dict` the next update is the same.

        Returns:
            Networks, ``log_alpha``, optimiser moments, the update count and the RNG
            states, as CPU tensors.
        """
        return {
            "device_type": self.device.type,
            "actor": {k: v.cpu().clone() for k, v in self.actor.state_dict().items()},
            "critic": {k: v.cpu().clone() for k, v in self.critic.state_dict().items()},
            "target_critic": {k: v.cpu().clone() for k, v in self.target_critic.state_dict().items()},
            "log_alpha": self.log_alpha.detach().cpu().clone(),
            "actor_opt": to_cpu(self.actor_opt.state_dict()),
            "critic_opt": to_cpu(self.critic_opt.state_dict()),
            "alpha_opt": to_cpu(self.alpha_opt.state_dict()),
            "n_updates": self.n_updates,
            "init_rng": self._init_gen.get_state(),
            "rng": self._gen.get_state(),
        }

    @torch.no_grad()
    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Load a :meth:`state_dict` in place (captured graphs and compiled code stay valid).

        Args:
            state: what :meth:`state_dict` returned, on this SAC's sizes.  Its policy-noise RNG
                is restored only when it comes from the same device type (with a warning otherwise).
        """
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.target_critic.load_state_dict(state["target_critic"])
        self.log_alpha.copy_(state["log_alpha"])
        load_optimizer_in_place(self.actor_opt, state["actor_opt"])
        load_optimizer_in_place(self.critic_opt, state["critic_opt"])
        load_optimizer_in_place(self.alpha_opt, state["alpha_opt"])
        self.n_updates = int(state["n_updates"])
        self._init_gen.set_state(state["init_rng"])
        if state.get("device_type") == self.device.type:
            self._gen.set_state(state["rng"])
        else:
            warnings.warn(
                f"SAC.load_state_dict: the state comes from a {state.get('device_type')} run, this SAC is on "
                f"{self.device.type}; its policy-noise RNG is not restored, so the run will not repeat exactly",
                stacklevel=2,
            )
        self._sums.zero_()
        self._applied.zero_()
        self._ok.zero_()
        self._calls_since_metrics = 0

    # ------------------------------------------------------------------ CUDA graphs

    def _learned_tensors(self) -> list[Tensor]:
        """Networks, temperature and optimiser state: what an update learns."""
        return [
            *self.actor.parameters(),
            *self.critic.parameters(),
            *self.target_critic.parameters(),
            self.log_alpha,
            *optimizer_tensors(self.actor_opt),
            *optimizer_tensors(self.critic_opt),
            *optimizer_tensors(self.alpha_opt),
        ]

    def _mutable_tensors(self) -> list[Tensor]:
        """Every tensor an update writes to."""
        return [*self._learned_tensors(), self._skip, self._ok, self._sums, self._applied]

    def _graph_for(self, batch_size: int) -> CapturedUpdate | None:
        """The captured update (and target update) for this batch size; None if capture failed."""
        if batch_size not in self._graphs:
            dev = self.device
            inputs = {
                "obs": torch.zeros(batch_size, self.obs_dim, device=dev),
                "action": self._act_center.expand(batch_size, self.act_dim).clone(),
                "reward": torch.zeros(batch_size, device=dev),
                "next_obs": torch.zeros(batch_size, self.obs_dim, device=dev),
                "not_done": torch.ones(batch_size, device=dev),
                "noise": torch.zeros(2, batch_size, self.act_dim, device=dev),
            }
            captured = capture_update(self._step_fn, self._target_update, inputs, self._mutable_tensors())
            if captured is None:
                self.use_cuda_graphs = False
                return None
            self._graphs[batch_size] = captured
        return self._graphs[batch_size]
