"""Hand formulas the report tests compare against (independent of the code under test)."""

from __future__ import annotations

import math

from scipy.stats import t as t_dist


def mean(x: list[float]) -> float:
    return sum(x) / len(x)


def sem(x: list[float]) -> float:
    n, mu = len(x), mean(x)
    return math.sqrt(sum((v - mu) ** 2 for v in x) / (n - 1)) / math.sqrt(n)


def paired_t(a: list[float], b: list[float]) -> tuple[float, int, float]:
    """t = mean(d) / (sd(d) / sqrt(n)), df = n - 1, two-sided p from the t distribution."""
    d = [x - y for x, y in zip(a, b)]
    n = len(d)
    t = mean(d) / (math.sqrt(sum((v - mean(d)) ** 2 for v in d) / (n - 1)) / math.sqrt(n))
    return t, n - 1, 2 * t_dist.sf(abs(t), n - 1)


def holm(p: list[float]) -> list[float]:
    """Holm's step-down definition: the i-th smallest p (0-based) times (m - i), running maximum, capped at 1."""
    m = len(p)
    order = sorted(range(m), key=lambda i: p[i])
    adjusted = [0.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adjusted[i] = running
    return adjusted
