"""Device selection shared by SAC, the replay buffer and the reward model."""

from __future__ import annotations

import torch

from rankrl.config import DEVICES
from rankrl.errors import ConfigError


def resolve_device(name: str | torch.device, field: str = "device") -> torch.device:
    """``auto`` -> CUDA when available, else CPU; ``cuda`` without CUDA is a :class:`ConfigError` on ``field``."""
    if isinstance(name, torch.device):
        return name
    if name not in DEVICES:
        raise ConfigError(field, name, f"one of {list(DEVICES)}")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError(field, name, "'cpu' or 'auto' (CUDA is not available here)")
    return torch.device(name)


def to_device_async(host: torch.Tensor, device: torch.device) -> torch.Tensor:
    """Host -> device without waiting for the device: through pinned memory on CUDA (a no-op on the CPU).

    A copy from pageable memory would first wait for all queued device work
    (the SAC update); torch's caching pinned allocator keeps the staging
    memory alive until the asynchronous copy is done.
    """
    if device.type != "cuda":
        return host
    return host.pin_memory().to(device, non_blocking=True)
