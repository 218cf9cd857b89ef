"""Which paired tests the report runs, and running them.

Default families: PL against BT-Kwise at every K on every task (the paper's), and PL and
BT-Kwise against BT-Pairwise at the same M, for each M and sampling the results hold, one
Holm family per kind, M and sampling.
Custom comparisons are written with configuration keys, ``"pl-k3-m1 vs
bt-pairwise-m4"`` (a key without M means the report's base M), are run on every
task that has both sides, and form their own Holm family (``custom`` unless named:
``"pl-k3-m1 vs rl-vlm-f-m4 @ablation"``).

Each test carries the smallest difference it could have detected: the difference in means that a
two-sided paired t-test of its n seeds detects with power 0.8 at Holm's level for its family,
alpha / m over the m defined tests of the family (a test with p below alpha / m is rejected by
Holm whatever the other tests give), given the SD of its paired differences.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import pandas as pd

from rankrl.errors import ConfigError
from rankrl.methods import method_spec
from rankrl.report.naming import config_label, method_rows, ordered_tasks
from rankrl.report.stats import detectable_difference, holm, paired_ttest
from rankrl.run_names import config_key, parse_config_key

STATS_COLUMNS = ["task", "k", "comparison", "t", "df", "p", "p_holm"]
"""The stats.csv format; :data:`MORE_STATS_COLUMNS` follow."""
MORE_STATS_COLUMNS = ["family", "n", "mean_a", "mean_b", "mean_diff", "sd_diff", "alpha_level", "mde", "key_a", "key_b"]
"""``sd_diff``: SD of the paired differences; ``alpha_level``: Holm's level of the family's first step,
alpha / m; ``mde``: the smallest detectable difference (see the module docstring); ``key_a``, ``key_b``:
the two configuration keys."""
PAPER_STATS_COLUMNS = ["paper_n", "paper_mean_diff", "paper_t", "paper_p", "paper_p_holm", "paper_mde"]
"""The same test on the paper's per-seed data (:func:`beside_paper`)."""
DEFAULT_FAMILY = "PL vs BT-Kwise"
PAIRWISE_FAMILY = "vs BT-Pairwise"
ALPHA = 0.05
POWER = 0.8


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


def _family(name: str, m: int, sampling: str, base_m: Optional[int]) -> str:
    """``name``, with the M and sampling where they are not the report's base M and uniform."""
    suffix = [f"M={m}"] if m != base_m else []
    suffix += [sampling] if sampling != "uniform" else []
    return name + (f" ({', '.join(suffix)})" if suffix else "")


def default_comparisons(runs: pd.DataFrame, base_m: Optional[int]) -> list[Comparison]:
    """PL vs BT-Kwise at each (K, M, sampling) present for both methods; then PL and BT-Kwise vs
    BT-Pairwise at the same M and sampling, where the runs hold both sides."""
    listwise = runs[method_rows(runs, lambda spec: spec.listwise)]
    configs = sorted({(int(k), int(m), s) for k, m, s in zip(listwise["k"], listwise["m"], listwise["sampling"])},
                     key=lambda c: (c[1] != base_m, c[1], c[2], c[0]))
    keys = set(runs["key"])
    out = [Comparison(config_key("pl", k, m, sampling), config_key("bt-kwise", k, m, sampling),
                      _family(DEFAULT_FAMILY, m, sampling, base_m), k=k)
           for k, m, sampling in configs
           if {config_key("pl", k, m, sampling), config_key("bt-kwise", k, m, sampling)} <= keys]
    for method in ("pl", "bt-kwise"):
        for k, m, sampling in configs:
            a, b = config_key(method, k, m, sampling), config_key("bt-pairwise", None, m, sampling)
            if a in keys and b in keys:
                out.append(Comparison(a, b, _family(PAIRWISE_FAMILY, m, sampling, base_m), k=k))
    return out


def _label(key: str, base_m: Optional[int]) -> str:
    method, k, m, sampling = parse_config_key(key)
    return config_label(method, k, m, sampling, base_m)


def run_comparisons(runs: pd.DataFrame, comparisons: Sequence[Comparison], base_m: Optional[int]) -> pd.DataFrame:
    """One row per comparison and task with at least two matched seeds; Holm and the detectable difference
    within each family."""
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
                "sd_diff": test.sd_diff,
                "alpha_level": np.nan,
                "mde": np.nan,
                "key_a": comp.a,
                "key_b": comp.b,
            })
    table = pd.DataFrame(rows, columns=STATS_COLUMNS + MORE_STATS_COLUMNS)
    table["k"] = table["k"].astype("Int64")
    for index in table.groupby("family", sort=False).groups.values():
        p = table.loc[index, "p"].to_numpy(dtype=float)
        table.loc[index, "p_holm"] = holm(p)
        defined = index[np.isfinite(p)]
        if len(defined):
            level = ALPHA / len(defined)
            table.loc[defined, "alpha_level"] = level
            table.loc[defined, "mde"] = [detectable_difference(sd, int(n), level, POWER)
                                         for sd, n in zip(table.loc[defined, "sd_diff"], table.loc[defined, "n"])]
    return table


def beside_paper(stats: pd.DataFrame, paper_stats: pd.DataFrame, not_comparable: set[tuple[str, str]]) -> pd.DataFrame:
    """``stats`` with :data:`PAPER_STATS_COLUMNS`: the same comparisons run on the paper's per-seed data.

    ``paper_stats`` is :func:`run_comparisons` of the paper's runs with the same comparisons (so its Holm
    families hold the same tests, as far as the paper has both sides).  A row whose cells hold runs that
    may not be set against the paper (``not_comparable``: (task, key) pairs) gets no paper numbers.
    """
    theirs = paper_stats.rename(columns={"n": "paper_n", "mean_diff": "paper_mean_diff", "t": "paper_t",
                                         "p": "paper_p", "p_holm": "paper_p_holm", "mde": "paper_mde"})
    merged = stats.merge(theirs[["task", "key_a", "key_b", "family", *PAPER_STATS_COLUMNS]],
                         on=["task", "key_a", "key_b", "family"], how="left")
    blocked = [(t, a) in not_comparable or (t, b) in not_comparable
               for t, a, b in zip(merged["task"], merged["key_a"], merged["key_b"])]
    merged.loc[blocked, PAPER_STATS_COLUMNS] = np.nan
    merged["paper_n"] = merged["paper_n"].astype("Int64")
    return merged
