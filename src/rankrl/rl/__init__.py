"""Reinforcement learning: Soft Actor-Critic and PEBBLE's state-entropy warm-up reward."""

from rankrl.rl.entropy import (
    RunningMeanStd,
    StateEntropyReward,
    intrinsic_batch,
    knn_distance,
)
from rankrl.rl.sac import SAC

__all__ = ["SAC", "RunningMeanStd", "StateEntropyReward", "intrinsic_batch", "knn_distance"]
