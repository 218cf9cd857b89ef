"""Dry-run estimate of what a sweep will spend on its teacher, before anything is spent.

Per run:

* feedback iterations = ``total_steps // steps_per_iteration - warmup_iterations`` (at least 0);
* requests = feedback iterations x M x calls per query (2 for RL-VLM-F, 1 for the
  other teacher methods, 0 for Oracle), capped by ``teacher.max_requests``;
* tokens = queries x :func:`rankrl.teachers.pricing.estimate_request_tokens` (input and
  output tokens of one query, all its calls together) for the query kind, the frames
  per query, the frame size and the image detail;
* cost from :func:`rankrl.teachers.pricing.cost` with the price table of
  ``teacher.prices_file`` (or the built-in one), capped by ``teacher.max_cost``.
  A model missing from the table has an unknown cost (None), not 0.

Runs with the simulated teacher make no API requests; their tokens and cost are 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

from rankrl.config import TrainConfig
from rankrl.methods import method_spec


@dataclass
class RunEstimate:
    """Expected teacher usage of one run."""

    queries: int
    requests: int
    input_tokens: int
    output_tokens: int
    cost: Optional[float]
    """USD; None when the model is missing from the price table."""
    paid: bool
    """Whether the requests go to a paid API (``teacher.kind == "openai"``)."""
    placeholder_price: bool = False
    """Whether the price table marks the model's price as a placeholder."""


def feedback_iterations(cfg: TrainConfig) -> int:
    return max(cfg.iterations - cfg.loop.warmup_iterations, 0)


def estimate_run(cfg: TrainConfig, prices: Optional[dict[str, Any]] = None) -> RunEstimate:
    """Teacher requests, tokens and cost of one run (see the module docstring for the formulas)."""
    spec = method_spec(cfg.loop.method)
    calls = spec.calls_per_label
    queries = feedback_iterations(cfg) * cfg.loop.m if calls else 0
    if cfg.teacher.max_requests is not None:
        queries = min(queries, cfg.teacher.max_requests // calls)
    requests = queries * calls
    if cfg.teacher.kind != "openai" or requests == 0:
        return RunEstimate(queries, requests, 0, 0, 0.0, False)

    from rankrl.teachers import pricing

    if prices is None:
        prices = pricing.load_prices(cfg.teacher.prices_file)
    per_in, per_out = pricing.estimate_request_tokens(
        spec.query_kind, spec.frames(cfg.loop.k), cfg.env.image_size, cfg.teacher.image_detail
    )
    model = cfg.teacher.model
    if pricing.lookup(model, prices) is None:
        return RunEstimate(queries, requests, queries * per_in, queries * per_out, None, True)
    placeholder = pricing.is_placeholder(model, prices)
    per_query = pricing.cost(model, per_in, per_out, prices)
    if cfg.teacher.max_cost is not None and per_query > 0:
        # The spend cap stops querying once the estimated cost reaches it.
        queries = min(queries, int(cfg.teacher.max_cost // per_query))
        requests = queries * calls
    total = pricing.cost(model, queries * per_in, queries * per_out, prices)
    return RunEstimate(queries, requests, queries * per_in, queries * per_out, float(total), True, placeholder)
