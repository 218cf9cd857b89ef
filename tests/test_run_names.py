"""One naming of a configuration and a run: default run directories, sweeps and reports agree."""

from __future__ import annotations

import pytest

from rankrl.config import apply_overrides, quickstart_preset
from rankrl.run_names import config_key, parse_config_key, run_name
from rankrl.validation import validate


@pytest.mark.parametrize(
    "overrides, name",
    [
        ({"loop.method": "pl"}, "drawer-open-pl-k4-m8-s0"),
        ({"loop.method": "bt-pairwise", "loop.seed": 2}, "drawer-open-bt-pairwise-m8-s2"),
        ({"loop.method": "pl", "loop.sampling": "state-diverse", "loop.k": 3}, "drawer-open-pl-k3-m8-state-diverse-s0"),
        ({"loop.method": "oracle", "loop.sampling": "entropy"}, "drawer-open-oracle-s0"),  # no K, M or sampling
    ],
)
def test_a_run_is_named_by_its_task_configuration_key_and_seed(overrides, name):
    cfg = validate(apply_overrides(quickstart_preset(), overrides))
    assert run_name(cfg) == name
    lp = cfg.loop
    key = config_key(lp.method, lp.k, lp.m, lp.sampling)
    assert name == f"drawer-open-{key}-s{lp.seed}"
    method, k, m, sampling = parse_config_key(key)
    assert config_key(method, k, m, sampling) == key
