"""Hand formulas the report tests compare against (independent of the code under test)."""

from __future__ import annotations

import math

from scipy.optimize import brentq
from scipy.stats import nct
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


def welch_t(a: list[float], b: list[float]) -> tuple[float, float, float]:
    """t = (mean a - mean b) / sqrt(var a / n_a + var b / n_b); Welch-Satterthwaite df; two-sided p."""
    va, vb = sem(a) ** 2, sem(b) ** 2  # var / n, each with ddof = 1
    t = (mean(a) - mean(b)) / math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    return t, df, 2 * t_dist.sf(abs(t), df)


def trapezoid_area(steps: list[float], values: list[float]) -> float:
    """The area under straight lines between (step, value) points, divided by the step range."""
    area = sum((steps[i + 1] - steps[i]) * (values[i] + values[i + 1]) / 2 for i in range(len(steps) - 1))
    return area / (steps[-1] - steps[0])


def iqm(x: list[float]) -> float:
    """The mean of what is left after dropping int(n / 4) values at each end of the sorted list."""
    cut = len(x) // 4
    kept = sorted(x)[cut:len(x) - cut]
    return mean(kept)


def detectable_effect(n: int, alpha: float, power: float) -> float:
    """The standardised effect d at which a two-sided one-sample t-test of n values at level alpha has the
    given power: P(|T| > t_crit) = power, T noncentral t with df n - 1 and noncentrality d sqrt(n)."""
    crit = t_dist.ppf(1 - alpha / 2, n - 1)

    def power_at(d: float) -> float:
        nc = d * math.sqrt(n)
        lower = nct.cdf(-crit, n - 1, nc)  # below 1e-9 for the effects here; scipy's nct gives NaN for some
        return nct.sf(crit, n - 1, nc) + (0.0 if math.isnan(lower) else lower)

    return brentq(lambda d: power_at(d) - power, 1e-3, 3.5)


def sd(x: list[float]) -> float:
    """Sample standard deviation (ddof = 1)."""
    return sem(x) * math.sqrt(len(x))
