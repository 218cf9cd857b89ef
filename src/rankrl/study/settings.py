"""Everything besides the grid that decides a row's values: the pool, the fit, the evaluation and the prices.

A study directory stores these settings (``study.json``); a rerun into it
must use the same ones, so resumed rows and new rows are comparable.  The
grid's axes may change between runs (cells are keyed one by one).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from rankrl.config import RewardConfig
from rankrl.errors import ConfigError
from rankrl.study.pool import PoolConfig
from rankrl.teachers.pricing import estimate_request_tokens, load_prices, lookup

PRICE_MODEL = "gpt-5-mini"
PRICE_IMAGE_SIZE = 300
PRICE_DETAIL = "original"


@dataclass(frozen=True)
class Prices:
    """Estimated teacher cost: ``queries * per_query + frames_shown * per_image`` (USD)."""

    per_image: float
    per_query: float

    def cost(self, queries: int, frames_shown: int) -> float:
        """USD for ``queries`` queries showing ``frames_shown`` frames in all."""
        return queries * self.per_query + frames_shown * self.per_image


def default_prices(model: str = PRICE_MODEL, image_size: int = PRICE_IMAGE_SIZE, detail: str = PRICE_DETAIL) -> Prices:
    """Per-image and per-query prices from rankrl's token estimate (:mod:`rankrl.teachers.pricing`) and ``model``'s list price.

    A ranking query's estimated tokens grow linearly with its frames; the
    slope is the price of one image (its tokens and its share of the answer),
    the intercept the price of the prompt text and the answer's fixed part.

    Args:
        model: the model whose list price is used.
        image_size: the frames' side in pixels.
        detail: the image detail sent.
    """
    entry = lookup(model, load_prices())
    if entry is None:
        raise ConfigError("price model", model, "a model of rankrl's price table")
    usd = lambda tokens: (tokens[0] * entry["input"] + tokens[1] * entry["output"]) / 1e6
    two, three = (usd(estimate_request_tokens("rank", k, image_size, detail)) for k in (2, 3))
    return Prices(per_image=three - two, per_query=two - 2 * (three - two))


@dataclass(frozen=True)
class FitSettings:
    """How each reward is fitted: the project's trainer with fewer epochs and a small CNN input."""

    image_size: int = 48
    """CNN input side (the paper uses 300; 48 keeps the study on a CPU, the CNN accepts >= 47)."""
    ensemble_size: int = 1
    epochs: int = 25
    patience: int = 5
    batch_size: int = 40
    lr: float = 1e-3
    """Cold fits on a few dozen queries need larger steps than the loop's warm-started refits (paper: 3e-4)."""
    mlp_hidden: tuple[int, ...] = (256, 256, 256)

    def reward_config(self, input_kind: str) -> RewardConfig:
        """The :class:`RewardConfig` of a fit with reward input ``input_kind`` (CPU, float32)."""
        return RewardConfig(
            input=input_kind, image_size=self.image_size, ensemble_size=self.ensemble_size, lr=self.lr,
            batch_size=self.batch_size, epochs=self.epochs, patience=self.patience,
            mlp_hidden=self.mlp_hidden, device="cpu",
        )


@dataclass(frozen=True)
class StudySettings:
    """The settings a study directory is bound to."""

    pool: PoolConfig = field(default_factory=PoolConfig)
    fit: FitSettings = field(default_factory=FitSettings)
    eval_k: int = 4
    """Size of the random held-out sets of the top-1 accuracy."""
    eval_sets: int = 500
    prices: Prices = field(default_factory=default_prices)

    def __post_init__(self) -> None:
        if self.eval_k < 2:
            raise ConfigError("eval_k", self.eval_k, "an integer >= 2")
        for name in ("per_image", "per_query"):
            value = getattr(self.prices, name)
            if not value >= 0:
                raise ConfigError(f"--price-{name.replace('_', '-')}", value, "a price >= 0 (USD)")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (tuples become lists)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "StudySettings":
        """Inverse of :meth:`to_dict`."""
        pool = dict(data["pool"])
        pool["noise_levels"] = tuple(pool["noise_levels"])
        fit = dict(data["fit"])
        fit["mlp_hidden"] = tuple(fit["mlp_hidden"])
        return cls(pool=PoolConfig(**pool), fit=FitSettings(**fit), eval_k=int(data["eval_k"]),
                   eval_sets=int(data["eval_sets"]), prices=Prices(**data["prices"]))
