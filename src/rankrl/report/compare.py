"""Which paired tests the report runs, and running them.

Default family (the paper's): PL against BT-Kwise at every K on every task, for
each M and sampling the results hold, one Holm family per (M, sampling).
Custom comparisons are written with configuration keys, ``"pl-k3-m1 vs
bt-pairwise-m4"`` (a key without M means the report's base M), are run on every
task that has both sides, and form their own Holm family (``custom`` unless named:
``"pl-k3-m1 vs rl-vlm-f-m4 @ablation"``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import pandas as pd

from rankrl.errors import ConfigError
from rankrl.methods import method_spec
from rankrl.report.naming import config_label, method_rows, ordered_tasks
from rankrl.report.stats import holm, paired_ttest
from rankrl.run_names import config_key, parse_config_key

STATS_COLUMNS = ["task", "k", "comparison", "t", "df", "p", "p_holm"]
"""The stats.csv format; ``family``, ``n``, ``mean_a``, ``mean_b`` and ``mean_diff`` follow."""
DEFAULT_FAMILY = "PL vs BT-Kwise"


@dataclass(frozen=True)
class Comparison:
    """Side ``a`` against side ``b`` (configuration keys), on each task that has both."""

    a: str
    b: str
    family: str
    k: Optional[int] = None
    tasks: Optional[tuple[str, ...]] = None


def _complete_key(key: str, base_m: Optional[int]) -> str:
    method, k, m, sampling = parse_config_key(key)
    spec = method_spec(method)
    if spec.listwise and k is None:
        raise ConfigError("--compare", key, f"a K for {method}, e.g. '{method}-k4'")
    if spec.uses_teacher and m is None:
        m = base_m
    return config_key(method, k, m, sampling)


def parse_comparison(text: str, base_m: Optional[int]) -> Comparison:
    """``"pl-k3-m1 vs bt-pairwise-m4 [@family]"`` -> :class:`Comparison`."""
    body, _, family = text.partition("@")
    sides = [s.strip() for s in body.split(" vs ")]
    if len(sides) != 2 or not all(sides):
        raise ConfigError("--compare", text, "'KEY vs KEY [@family]', e.g. 'pl-k3-m1 vs bt-pairwise-m4'")
    a, b = (_complete_key(s, base_m) for s in sides)
    ka, kb = parse_config_key(a)[1], parse_config_key(b)[1]
    return Comparison(a, b, family.strip() or "custom", k=ka if ka is not None else kb)


def default_comparisons(runs: pd.DataFrame, base_m: Optional[int]) -> list[Comparison]:
    """PL vs BT-Kwise at each (K, M, sampling) present for both methods."""
    listwise = runs[method_rows(runs, lambda spec: spec.listwise)]
    configs = sorted({(int(k), int(m), s) for k, m, s in zip(listwise["k"], listwise["m"], listwise["sampling"])},
                     key=lambda c: (c[1] != base_m, c[1], c[2], c[0]))
    out = []
    keys = set(runs["key"])
    for k, m, sampling in configs:
        a, b = config_key("pl", k, m, sampling), config_key("bt-kwise", k, m, sampling)
        if a in keys and b in keys:
            suffix = [f"M={m}"] if m != base_m else []
            suffix += [sampling] if sampling != "uniform" else []
            family = DEFAULT_FAMILY + (f" ({', '.join(suffix)})" if suffix else "")
            out.append(Comparison(a, b, family, k=k))
    return out


def _label(key: str, base_m: Optional[int]) -> str:
    method, k, m, sampling = parse_config_key(key)
    return config_label(method, k, m, sampling, base_m)


def run_comparisons(runs: pd.DataFrame, comparisons: Sequence[Comparison], base_m: Optional[int]) -> pd.DataFrame:
    """One row per comparison and task with at least two matched seeds; Holm within each family."""
    rows = []
    for comp in comparisons:
        for task in ordered_tasks(runs):
            if comp.tasks is not None and task not in comp.tasks:
                continue
            here = runs[runs["task"] == task]
            a = here[here["key"] == comp.a].set_index("seed")["final_success"]
            b = here[here["key"] == comp.b].set_index("seed")["final_success"]
            seeds = sorted(set(a.index) & set(b.index))
            if len(seeds) < 2:
                continue
            test = paired_ttest(a.loc[seeds].to_numpy(), b.loc[seeds].to_numpy())
            rows.append({
                "task": task,
                "k": comp.k,
                "comparison": f"{_label(comp.a, base_m)} vs {_label(comp.b, base_m)}",
                "t": test.t,
                "df": test.df,
                "p": test.p,
                "p_holm": np.nan,
                "family": comp.family,
                "n": test.n,
                "mean_a": test.mean_a,
                "mean_b": test.mean_b,
                "mean_diff": test.mean_diff,
            })
    table = pd.DataFrame(rows, columns=STATS_COLUMNS + ["family", "n", "mean_a", "mean_b", "mean_diff"])
    table["k"] = table["k"].astype("Int64")
    for index in table.groupby("family", sort=False).groups.values():
        table.loc[index, "p_holm"] = holm(table.loc[index, "p"].to_numpy())
    return table
