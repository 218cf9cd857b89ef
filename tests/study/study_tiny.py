"""A tiny frame pool and fast fit settings for the study tests (a few dozen frames of drawer-open)."""

from rankrl.study.pool import PoolConfig
from rankrl.study.settings import FitSettings, StudySettings

TINY_POOL = PoolConfig(render_size=48, scripted_episodes=2, noisy_episodes=4, random_episodes=2, max_steps=120,
                       stride=3, heldout_every=2, train_per_bin=12, heldout_per_bin=8)


def tiny_settings(epochs: int = 4, patience: int = 2, eval_sets: int = 100) -> StudySettings:
    """The tiny pool, short fits and fewer top-1 sets."""
    return StudySettings(pool=TINY_POOL, fit=FitSettings(epochs=epochs, patience=patience), eval_sets=eval_sets)
