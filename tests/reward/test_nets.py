"""Reward networks: the paper's CNN layout, the input boundary, the state MLP."""

import numpy as np
import pytest
import torch
from torch import nn

from rankrl.errors import ConfigError
from rankrl.reward.nets import (
    RewardCNN,
    RewardMLP,
    images_to_tensor,
    min_cnn_image_size,
    states_to_tensor,
)


def test_cnn_is_the_paper_configuration():
    net = RewardCNN(300)
    convs = [m for m in net.features if isinstance(m, nn.Conv2d)]
    spec = [(c.in_channels, c.out_channels, c.kernel_size, c.stride, c.padding) for c in convs]
    assert spec == [
        (3, 16, (5, 5), (3, 3), (0, 0)),
        (16, 32, (3, 3), (2, 2), (0, 0)),
        (32, 64, (3, 3), (2, 2), (0, 0)),
        (64, 128, (3, 3), (2, 2), (0, 0)),
    ]
    kinds = [type(m) for m in net.features]
    assert kinds == [nn.Conv2d, nn.LeakyReLU] * 4 + [nn.Flatten]
    # 300 -> 99 -> 49 -> 24 -> 11
    assert net.head.in_features == 128 * 11 * 11 and net.head.out_features == 1


@pytest.mark.parametrize("size,side", [(47, 1), (64, 1), (84, 2), (96, 3), (128, 4), (300, 11)])
def test_cnn_flatten_size_follows_the_resolution(size, side):
    net = RewardCNN(size)
    assert net.head.in_features == 128 * side * side
    x = torch.rand(3, 3, size, size) - 0.5
    out = net(x)
    assert out.shape == (3,) and (out.abs() < 1).all()


def test_cnn_rejects_images_too_small_for_its_strides():
    assert min_cnn_image_size() == 47
    with pytest.raises(ConfigError, match="reward.image_size"):
        RewardCNN(46)


def test_image_boundary_converts_hwc_uint8_to_centred_chw_float():
    images = np.zeros((2, 48, 48, 3), dtype=np.uint8)
    images[0, 5, 7] = (255, 0, 51)
    x = images_to_tensor(images, 48, torch.device("cpu"))
    assert x.shape == (2, 3, 48, 48) and x.dtype == torch.float32
    torch.testing.assert_close(x[0, :, 5, 7], torch.tensor([0.5, -0.5, 0.2 - 0.5]))
    assert x.min() == -0.5
    # torch uint8 input gives the same result
    torch.testing.assert_close(images_to_tensor(torch.from_numpy(images), 48, torch.device("cpu")), x)


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((2, 48, 48, 3), np.float32),  # not uint8
        np.zeros((2, 3, 48, 48), np.uint8),  # CHW, not HWC
        np.zeros((48, 48, 3), np.uint8),  # no batch axis
        np.zeros((2, 64, 64, 3), np.uint8),  # wrong resolution
        np.zeros((2, 48, 40, 3), np.uint8),  # not square
    ],
)
def test_image_boundary_rejects_other_layouts(bad):
    with pytest.raises(ValueError, match=r"HWC uint8 of shape \[N, 48, 48, 3\]"):
        images_to_tensor(bad, 48, torch.device("cpu"))


def test_state_mlp_shapes_and_validation():
    net = RewardMLP(39, (32, 16))
    widths = [m.out_features for m in net.body if isinstance(m, nn.Linear)]
    assert widths == [32, 16, 1]
    out = net(states_to_tensor(np.random.randn(5, 39), 39, torch.device("cpu")))
    assert out.shape == (5,) and (out.abs() < 1).all()
    with pytest.raises(ValueError, match=r"\[N, 39\]"):
        states_to_tensor(np.zeros((5, 4)), 39, torch.device("cpu"))
    with pytest.raises(ConfigError, match="reward.mlp_hidden"):
        RewardMLP(39, ())
    with pytest.raises(ConfigError, match="obs_dim"):
        RewardMLP(0, (8,))
