"""Reward networks: the paper's image CNN and a state MLP, plus the input boundary.

Both networks map one input to one bounded score in (-1, 1) (tanh), so every
member of an ensemble, image or state, has the same output range.

Input boundary.  Frames enter as HWC ``uint8`` (what renderers and JPEG decoders
produce) and are checked once, in :func:`images_to_tensor`, which returns the CHW
float tensor the CNN expects, scaled to ``[-0.5, 0.5]`` (``x / 255 - 0.5``):
centred inputs suit a network without normalisation layers, and the scale is
fixed rather than fitted, so it never drifts between reward updates.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from itertools import islice

import numpy as np
import torch
from torch import nn

from rankrl.errors import ConfigError

# (out_channels, kernel, stride) of the paper's CNN; no padding.
CNN_LAYERS: tuple[tuple[int, int, int], ...] = ((16, 5, 3), (32, 3, 2), (64, 3, 2), (128, 3, 2))


def _conv_out(size: int, kernel: int, stride: int) -> int:
    return (size - kernel) // stride + 1


def cnn_feature_side(image_size: int) -> int:
    """Spatial side of the last convolution's output for a square input of ``image_size``."""
    side = image_size
    for _, kernel, stride in CNN_LAYERS:
        if side < kernel:
            return 0
        side = _conv_out(side, kernel, stride)
    return side


def min_cnn_image_size() -> int:
    """The smallest square input the paper CNN accepts (47 pixels)."""
    size = 1
    while cnn_feature_side(size) < 1:
        size += 1
    return size


def trunk_then_head(
    trunk: Callable[[torch.Tensor], torch.Tensor], head: nn.Module, x: torch.Tensor, trunk_dtype: torch.dtype | None
) -> torch.Tensor:
    """``head(trunk(x))``; with ``trunk_dtype`` the trunk runs under autocast to it (inference's mixed precision).

    The head (one output per input) always runs in float32, so the reward
    itself is not rounded to bfloat16's 8 mantissa bits.

    Args:
        trunk: the convolutions (or hidden layers).
        head: the output layer.
        x: the network's input.
        trunk_dtype: the trunk's autocast dtype, or None for float32 throughout.
    """
    if trunk_dtype is None:
        return head(trunk(x))
    with torch.autocast(x.device.type, dtype=trunk_dtype):
        features = trunk(x)
    return head(features.float())


class RewardCNN(nn.Module):
    """RGB -> Conv(16,5,s3) -> Conv(32,3,s2) -> Conv(64,3,s2) -> Conv(128,3,s2) -> Flatten -> Linear(1) -> tanh.

    LeakyReLU follows each convolution.  ``forward`` takes CHW float images
    [N, 3, S, S] (see :func:`images_to_tensor`) and returns scores [N].
    """

    def __init__(self, image_size: int):
        super().__init__()
        side = cnn_feature_side(image_size)
        if side < 1:
            raise ConfigError("reward.image_size", image_size, f"an integer >= {min_cnn_image_size()} for the paper CNN")
        self.image_size = image_size
        layers: list[nn.Module] = []
        in_channels = 3
        for out_channels, kernel, stride in CNN_LAYERS:
            layers += [nn.Conv2d(in_channels, out_channels, kernel, stride), nn.LeakyReLU()]
            in_channels = out_channels
        self.features = nn.Sequential(*layers, nn.Flatten())
        self.head = nn.Linear(in_channels * side * side, 1)

    def forward(self, x: torch.Tensor, trunk_dtype: torch.dtype | None = None) -> torch.Tensor:
        return torch.tanh(trunk_then_head(self.features, self.head, x, trunk_dtype)).squeeze(-1)


class RewardMLP(nn.Module):
    """State reward: Linear -> LeakyReLU per hidden layer, then Linear(1) -> tanh.  [N, D] -> [N]."""

    def __init__(self, obs_dim: int, hidden: Sequence[int]):
        super().__init__()
        if not isinstance(obs_dim, int) or obs_dim < 1:
            raise ConfigError("obs_dim", obs_dim, "a positive integer (the state vector's length)")
        if not hidden or any((not isinstance(h, int)) or h < 1 for h in hidden):
            raise ConfigError("reward.mlp_hidden", hidden, "a non-empty list of positive layer widths")
        self.obs_dim = obs_dim
        layers: list[nn.Module] = []
        width = obs_dim
        for h in hidden:
            layers += [nn.Linear(width, h), nn.LeakyReLU()]
            width = h
        layers.append(nn.Linear(width, 1))
        self.body = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor, trunk_dtype: torch.dtype | None = None) -> torch.Tensor:
        return torch.tanh(trunk_then_head(self._hidden, self.body[-1], x, trunk_dtype)).squeeze(-1)

    def _hidden(self, x: torch.Tensor) -> torch.Tensor:
        """Every layer but the output one (without building a new ``Sequential`` per call, as ``body[:-1]`` would)."""
        for layer in islice(self.body, len(self.body) - 1):
            x = layer(x)
        return x


def images_to_tensor(images: np.ndarray | torch.Tensor, image_size: int, device: torch.device) -> torch.Tensor:
    """Check HWC uint8 frames [N, S, S, 3] and return CHW float [N, 3, S, S] in [-0.5, 0.5] on ``device``.

    The uint8 data is moved to the device first (4x less traffic than float),
    then permuted and scaled there.

    Args:
        images: uint8 [N, S, S, 3] frames (numpy or torch).
        image_size: the expected side S.
        device: where the tensor goes.
    """
    shape = tuple(images.shape)
    dtype_ok = images.dtype == np.uint8 if isinstance(images, np.ndarray) else images.dtype == torch.uint8
    if not dtype_ok or len(shape) != 4 or shape[1:] != (image_size, image_size, 3):
        raise ValueError(
            f"reward images must be HWC uint8 of shape [N, {image_size}, {image_size}, 3], "
            f"got dtype {images.dtype} and shape {shape}"
        )
    x = torch.as_tensor(images).to(device, non_blocking=True)
    return x.permute(0, 3, 1, 2).float().div_(255.0).sub_(0.5)


def states_to_tensor(states: np.ndarray | torch.Tensor, obs_dim: int, device: torch.device) -> torch.Tensor:
    """Check state vectors [N, D] and return float32 [N, D] on ``device``.

    Args:
        states: [N, D] state vectors (numpy or torch).
        obs_dim: the expected D.
        device: where the tensor goes.
    """
    shape = tuple(states.shape)
    if len(shape) != 2 or shape[1] != obs_dim:
        raise ValueError(f"reward states must be [N, {obs_dim}], got shape {shape}")
    return torch.as_tensor(states).to(device, dtype=torch.float32, non_blocking=True)
