"""Reward models learned from rankings and pairs: losses, networks, dataset, trainer, ensemble.

See ``docs/reward.md`` for the losses, the training protocol and the normalisation.
"""

from rankrl.reward.dataset import PairTable, PreferenceDataset, RankingTable
from rankrl.reward.ensemble import RewardModel
from rankrl.reward.losses import (
    REWARD_LOSSES,
    bradley_terry_nll,
    plackett_luce_log_prob,
    plackett_luce_nll,
    rank_break,
    reward_loss,
)
from rankrl.reward.nets import RewardCNN, RewardMLP, images_to_tensor
from rankrl.reward.trainer import kendall_tau

__all__ = [
    "REWARD_LOSSES",
    "PairTable",
    "PreferenceDataset",
    "RankingTable",
    "RewardCNN",
    "RewardMLP",
    "RewardModel",
    "bradley_terry_nll",
    "images_to_tensor",
    "kendall_tau",
    "plackett_luce_log_prob",
    "plackett_luce_nll",
    "rank_break",
    "reward_loss",
]
