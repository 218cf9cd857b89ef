"""The reward model SAC sees: an ensemble of CNNs (or MLPs), normalised per member, averaged, clipped.

    r(x) = clip( mean_e (f_e(x) - shift_e) / scale_e , -reward_clip, reward_clip )

Learned scores are identified only up to a shift (both PL and BT depend on
score differences) and their scale is set by the tanh bound and the noise of
the labels, so members trained on different resamples land on different
offsets and spreads.  Each member is therefore normalised with its own
statistics before the average (``config.normalization``):

* ``zscore`` (default): shift = mean, scale = std of the member's scores on a
  sample of inputs (the loop passes buffer frames to :meth:`RewardModel.calibrate`);
  SAC then sees rewards of unit spread whatever the members' raw scales, so
  the entropy temperature and target-Q clip keep their meaning across updates.
* ``minmax``: maps the sample's range to [0, 1] (sensitive to outliers).
* ``none``: raw tanh outputs.

:meth:`RewardModel.fit` ends by calibrating on the labelled frames, so the
model is never left with statistics of an older fit; :meth:`calibrate` then
refits them on whatever sample the caller gives.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import torch
from torch import nn

from rankrl.config import RewardConfig
from rankrl.devices import resolve_device
from rankrl.errors import ConfigError
from rankrl.reward.dataset import PreferenceDataset
from rankrl.reward.losses import reward_loss
from rankrl.reward.nets import RewardCNN, RewardMLP, images_to_tensor, states_to_tensor
from rankrl.reward.trainer import (
    InputCache,
    fit_ensemble,
    kendall_tau,
    pairwise_accuracy,
)

EVALUATIONS = ("loop", "vmap")
_STD_FLOOR = 1e-6
_CPU_CHUNK_PIXELS = 1 << 20
_TRUNK_DTYPES = {"float32": None, "bfloat16": torch.bfloat16}
"""``reward.inference_precision`` -> the dtype the network's trunk runs in at inference."""
_FORMAT = "rankrl-reward"


class RewardModel:
    """Ensemble reward model: fit on a :class:`PreferenceDataset`, predict normalised rewards.

    Args:
        config: reward settings (input kind, image size, ensemble size, training, normalisation, device).
        obs_dim: length of the state vector (needed for ``config.input == "state"``).
        seed: seeds member initialisation, validation split, bootstraps and batch order.
        evaluation: how members are run at inference: ``loop`` (one forward per
            member, the default) or ``vmap`` (all members in one batched call,
            ``torch.func.stack_module_state`` + ``vmap``).  ``benchmarks/reward.py``
            times both; on CPU the loop was faster in most runs (vmap lowers the
            convolutions to grouped convolutions).

    ``config`` is trusted to be validated (:func:`rankrl.validation.validate`).

    Raises:
        ConfigError: an unknown ``evaluation``, a state reward without ``obs_dim``, or a
            device that is not available.

    Example:
        >>> model = RewardModel(RewardConfig(input="state", device="cpu"), obs_dim=4)  # doctest: +SKIP
        >>> metrics = model.fit(dataset, "pl")  # doctest: +SKIP
        >>> rewards = model.predict(states)  # doctest: +SKIP
    """

    def __init__(self, config: RewardConfig, obs_dim: int | None = None, seed: int = 0, *, evaluation: str = "loop"):
        if evaluation not in EVALUATIONS:
            raise ConfigError("evaluation", evaluation, f"one of {list(EVALUATIONS)}")
        if config.input == "state" and (not isinstance(obs_dim, int) or obs_dim < 1):
            raise ConfigError("obs_dim", obs_dim, "a positive integer for the state reward")
        self.config = config
        self.obs_dim = obs_dim
        self.seed = seed
        self.device = resolve_device(config.device, "reward.device")
        self.evaluation = evaluation
        self.members: list[nn.Module] = [self._new_member(i) for i in range(config.ensemble_size)]
        e = config.ensemble_size
        self._shift = torch.zeros(e, 1, device=self.device)
        self._scale = torch.ones(e, 1, device=self.device)
        self.fits = 0
        self.cache = InputCache(
            config.input, self.device,
            image_size=config.image_size if config.input == "image" else None, obs_dim=obs_dim,
        )
        self._stacked: tuple[dict, dict, Callable] | None = None

    @property
    def ensemble_size(self) -> int:
        return len(self.members)

    # ------------------------------------------------------------------ training

    def fit(
        self,
        dataset: PreferenceDataset,
        mode: str,
        *,
        heldout: tuple[np.ndarray, np.ndarray] | None = None,
        reinit: bool | None = None,
    ) -> dict[str, Any]:
        """Fit every member on all labels of ``dataset`` (see :mod:`rankrl.reward.trainer`).

        Args:
            dataset: the labels and their frames (or states).
            mode: the loss, a key of :data:`~rankrl.reward.losses.REWARD_LOSSES` (a method's
                ``method_spec(method).train_mode``).
            heldout: optional ``(inputs, progress)`` of frames kept out of training.
            reinit: start every member from fresh parameters instead of the current
                ones; None (the default) follows ``config.warm_start``.

        Afterwards the normalisation is calibrated on the labelled frames.
        ``heldout = (inputs, progress)`` adds ``kendall_tau`` between predicted
        reward and progress on frames the caller kept out of training.

        Returns metrics: ``train_loss``, ``val_loss`` (mean over members at their
        best epoch), ``val_accuracy`` (pairwise agreement of the ensemble with the
        validation labels), ``member_val_accuracy``, ``train_accuracy``,
        ``epochs`` (most epochs any member ran), ``member_epochs``, ``best_epochs``,
        ``num_train``, ``num_val``, ``num_frames``, ``fit_seconds``, and ``kendall_tau``
        when ``heldout`` is given.

        Raises:
            ConfigError: an unknown ``mode``.
            ValueError: the dataset's inputs are not the kind this reward reads (JPEG vs state).
        """
        reward_loss(mode)  # an unknown name fails here, before any work
        expected = "jpeg" if self.config.input == "image" else "state"
        if dataset.input_kind not in (None, expected):
            raise ValueError(f"a {self.config.input!r} reward needs {expected!r} inputs, the dataset holds {dataset.input_kind!r}")
        start = time.perf_counter()
        if reinit is None:
            reinit = not self.config.warm_start
        if reinit:
            self.members = [self._new_member(i, generation=self.fits + 1) for i in range(self.ensemble_size)]
        rng = np.random.default_rng([self.seed, self.fits])
        metrics, groups, val_ids = fit_ensemble(
            self.members, dataset, mode, self.config, self.cache, self._preprocess, rng, self.compute_chunk,
            split_seed=self.seed,
        )
        self._stacked = None
        self.fits += 1

        # Calibrate over the labelled frames in uid order: the cache's row order depends on
        # the order frames were added, which a resumed run (cache rebuilt from the saved
        # dataset) does not share; in uid order the statistics are bit-identical.
        by_uid = torch.as_tensor(self.cache.rows(np.sort(dataset.uids())), device=self.device)
        raw_by_uid = self._raw_rows(by_uid)
        raw = torch.empty_like(raw_by_uid)
        raw[:, by_uid] = raw_by_uid  # back to cache-row order, which the accuracies index
        self._set_normalization(raw_by_uid)
        ensemble = self._normalize(raw).mean(0)
        train_ids = np.setdiff1d(np.arange(metrics["num_train"] + metrics["num_val"]), val_ids)
        metrics["val_accuracy"] = pairwise_accuracy(groups, val_ids, ensemble)
        metrics["member_val_accuracy"] = [pairwise_accuracy(groups, val_ids, r) for r in raw]
        metrics["train_accuracy"] = pairwise_accuracy(groups, train_ids, ensemble)
        if heldout is not None:
            inputs, progress = heldout
            metrics["kendall_tau"] = kendall_tau(self.predict(inputs), progress)
        metrics["fit_seconds"] = time.perf_counter() - start
        return metrics

    def calibrate(self, inputs: np.ndarray | torch.Tensor) -> None:
        """Fit the per-member normalisation statistics on a sample of inputs (e.g. buffer frames)."""
        if len(inputs) < 1:
            raise ValueError("calibrate needs at least one input")
        self._set_normalization(self._scores(inputs))

    # ------------------------------------------------------------------ inference

    def predict(self, inputs: np.ndarray | torch.Tensor) -> np.ndarray:
        """The reward of each input: clip(mean over members of normalised scores, ±reward_clip).

        Args:
            inputs: HWC uint8 frames [N, S, S, 3] (image reward) or float states [N, D].

        Returns:
            float32 [N]. Before any :meth:`fit` or :meth:`calibrate` the normalisation is the identity.
        """
        return self._predict_tensor(inputs).cpu().numpy()

    def member_scores(self, inputs: np.ndarray | torch.Tensor, normalized: bool = True) -> np.ndarray:
        """float32 [E, N]: each member's score, normalised with its own statistics unless ``normalized=False``."""
        raw = self._scores(inputs)
        return (self._normalize(raw) if normalized else raw).cpu().numpy()

    def disagreement(self, inputs: np.ndarray | torch.Tensor) -> np.ndarray:
        """float32 [N]: standard deviation across members of the normalised scores (for active query selection)."""
        return self._normalize(self._scores(inputs)).std(dim=0, unbiased=False).cpu().numpy()

    def predict_batched(
        self, fetch: Callable[[np.ndarray], np.ndarray], slots: Sequence[int] | np.ndarray, batch_size: int | None = None
    ) -> np.ndarray:
        """Predict over many frames without holding them all: ``fetch(slots_chunk) -> inputs`` per chunk.

        The next chunk is fetched (decoded) on a worker thread while the
        current one runs through the ensemble, so decoding overlaps inference;
        at most two chunks are in memory.  Returns float32 [len(slots)].

        Args:
            fetch: slots -> the reward model's inputs for them (decoded frames or states).
            slots: the buffer slots to score.
            batch_size: slots per chunk (default ``config.inference_batch_size``).
        """
        slots = np.asarray(slots)
        size = batch_size or self.config.inference_batch_size
        out = torch.empty(len(slots), device=self.device)
        bounds = list(range(0, len(slots), size))
        if not bounds:
            return out.cpu().numpy()
        with ThreadPoolExecutor(max_workers=1) as pool:
            pending = pool.submit(fetch, slots[: size])
            for i, start in enumerate(bounds):
                inputs = pending.result()
                if i + 1 < len(bounds):
                    pending = pool.submit(fetch, slots[bounds[i + 1] : bounds[i + 1] + size])
                if len(inputs) != min(size, len(slots) - start):
                    raise ValueError(f"fetch returned {len(inputs)} inputs for {min(size, len(slots) - start)} slots")
                out[start : start + len(inputs)] = self._predict_tensor(inputs)
        return out.cpu().numpy()

    # ------------------------------------------------------------------ persistence

    def state_dict(self) -> dict[str, Any]:
        """Tensors, numbers and strings only (safe for ``torch.load(weights_only=True)``)."""
        return {
            "format": _FORMAT,
            "input": self.config.input,
            "image_size": self.config.image_size,
            "obs_dim": self.obs_dim,
            "ensemble_size": self.ensemble_size,
            "members": [{k: v.detach().cpu().clone() for k, v in m.state_dict().items()} for m in self.members],
            "shift": self._shift.detach().cpu().clone(),
            "scale": self._scale.detach().cpu().clone(),
            "fits": self.fits,
            "seed": self.seed,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state.get("format") != _FORMAT:
            raise ValueError(f"not a reward model state (format={state.get('format')!r})")
        mine = {"input": self.config.input, "ensemble_size": self.ensemble_size}
        mine["image_size" if self.config.input == "image" else "obs_dim"] = (
            self.config.image_size if self.config.input == "image" else self.obs_dim
        )
        for key, value in mine.items():
            if state[key] != value:
                raise ValueError(f"reward model state has {key}={state[key]!r}, this model has {value!r}")
        for member, sd in zip(self.members, state["members"]):
            member.load_state_dict(sd)
        self._shift = state["shift"].to(self.device).clone()
        self._scale = state["scale"].to(self.device).clone()
        self.fits = int(state["fits"])
        self.seed = int(state["seed"])
        self._stacked = None

    # ------------------------------------------------------------------ internals

    def _new_member(self, index: int, generation: int = 0) -> nn.Module:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(np.random.SeedSequence([self.seed, index, generation]).generate_state(1)[0]))
            if self.config.input == "image":
                net: nn.Module = RewardCNN(self.config.image_size)
            else:
                assert self.obs_dim is not None
                net = RewardMLP(self.obs_dim, tuple(self.config.mlp_hidden))
        return net.to(self.device).eval()

    def _preprocess(self, inputs: np.ndarray | torch.Tensor) -> torch.Tensor:
        if self.config.input == "image":
            return images_to_tensor(inputs, self.config.image_size, self.device)
        assert self.obs_dim is not None
        return states_to_tensor(inputs, self.obs_dim, self.device)

    def _forward_all(self, x: torch.Tensor) -> torch.Tensor:
        """Raw scores [E, n] of preprocessed inputs ``x``, at the configured inference precision."""
        dtype = _TRUNK_DTYPES[self.config.inference_precision]
        if self.evaluation == "loop":
            return torch.stack([m(x, dtype) for m in self.members])
        if self._stacked is None:
            params, buffers = torch.func.stack_module_state(self.members)
            params = {k: v.detach() for k, v in params.items()}
            base = copy.deepcopy(self.members[0]).to("meta")
            call = lambda p, b, inp, dtype: torch.func.functional_call(base, (p, b), (inp, dtype))
            self._stacked = (params, buffers, torch.func.vmap(call, in_dims=(0, 0, None, None)))
        params, buffers, batched = self._stacked
        return batched(params, buffers, x, dtype)

    @property
    def compute_chunk(self) -> int:
        """Frames per forward pass: ``inference_batch_size``, but on CPU at most ~1M pixels.

        On CPU, smaller chunks keep the first convolution's activations in
        cache: measured 1.4x (64x64, 256 vs 1,024 frames) and 1.5x (300x300,
        16 vs 512 frames) more frames/s.  GPUs want the large batches.
        """
        size = self.config.inference_batch_size
        if self.device.type == "cpu" and self.config.input == "image":
            size = min(size, max(1, _CPU_CHUNK_PIXELS // self.config.image_size**2))
        return size

    def _scores(self, inputs: np.ndarray | torch.Tensor) -> torch.Tensor:
        """Raw member scores [E, N], in chunks of :attr:`compute_chunk` frames."""
        size = self.compute_chunk
        with torch.inference_mode():
            parts = [self._forward_all(self._preprocess(inputs[i : i + size])) for i in range(0, len(inputs), size)]
        if not parts:
            return torch.zeros(self.ensemble_size, 0, device=self.device)
        return torch.cat(parts, dim=1)

    def _raw_rows(self, rows: torch.Tensor) -> torch.Tensor:
        """Raw member scores [E, n] of input-cache rows."""
        return self._scores(self.cache.data[rows]) if len(rows) else torch.zeros(self.ensemble_size, 0, device=self.device)

    def _predict_tensor(self, inputs: np.ndarray | torch.Tensor) -> torch.Tensor:
        clip = self.config.reward_clip
        return self._normalize(self._scores(inputs)).mean(0).clamp_(-clip, clip)

    def _normalize(self, raw: torch.Tensor) -> torch.Tensor:
        return (raw - self._shift) / self._scale

    def _set_normalization(self, raw: torch.Tensor) -> None:
        """Per-member statistics from raw scores [E, N]."""
        if raw.shape[1] == 0:
            return
        e = raw.shape[0]
        if self.config.normalization == "zscore":
            shift = raw.mean(dim=1, keepdim=True)
            scale = raw.std(dim=1, unbiased=False, keepdim=True).clamp_min(_STD_FLOOR)
        elif self.config.normalization == "minmax":
            shift = raw.min(dim=1, keepdim=True).values
            scale = (raw.max(dim=1, keepdim=True).values - shift).clamp_min(_STD_FLOOR)
        else:
            shift = torch.zeros(e, 1, device=self.device)
            scale = torch.ones(e, 1, device=self.device)
        self._shift, self._scale = shift.clone(), scale.clone()
