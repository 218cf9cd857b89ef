"""Every run published under results/<sweep>/ is the run that sweeps/<sweep>.yaml makes today.

So ``rankrl sweep sweeps/<sweep>.yaml`` reruns the published numbers, and an edit to a sweep
file that would silently change a published setting fails here.  Fields a run does not
record (added to the config after it ran, with defaults that keep the old behaviour) are
not compared.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterator

import pytest

from rankrl.config import TrainConfig
from rankrl.rundir import IGNORED_FIELDS
from rankrl.sweep.spec import load_sweep

ROOT = Path(__file__).resolve().parents[1]
# results/ folders made by a sweep file of the same name without --set overrides
SWEEPS_WITH_RESULTS = ("reproduce", "mt1", "cartpole", "fixed-nowarmup", "varied")
NOT_COMPARED = {".".join(field) for field in IGNORED_FIELDS}  # where it was written, how it showed progress


def recorded_differences(made: Any, published: Any, path: str = "") -> Iterator[tuple[str, Any, Any]]:
    """``(field, made, published)`` for every field the published config records with another value."""
    if isinstance(published, dict):
        for key, value in published.items():
            field = f"{path}.{key}" if path else key
            if not isinstance(made, dict) or key not in made:
                yield field, None, value
            else:
                yield from recorded_differences(made[key], value, field)
    elif path not in NOT_COMPARED and made != published:
        yield path, made, published


def as_saved(config: TrainConfig) -> dict[str, Any]:
    """The config as ``TrainConfig.save`` writes it (tuples become lists)."""
    return json.loads(json.dumps(config.to_dict()))


@pytest.mark.parametrize("name", SWEEPS_WITH_RESULTS)
def test_published_configs_are_what_their_sweep_file_makes(name):
    made = {run.run_id: as_saved(run.config) for run in load_sweep(ROOT / "sweeps" / f"{name}.yaml").runs}
    published = sorted((ROOT / "results" / name).rglob("config.json"))
    assert published, f"results/{name} holds no runs"
    for config in published:
        run_id = config.parent.relative_to(ROOT / "results" / name).as_posix()
        assert run_id in made, f"results/{name}/{run_id} is not a run of sweeps/{name}.yaml"
        summary = json.loads((config.parent / "summary.json").read_text())
        assert summary["status"] == "finished", f"results/{name}/{run_id} is not finished"
        differences = list(recorded_differences(made[run_id], json.loads(config.read_text())))
        assert not differences, f"results/{name}/{run_id}: (field, sweep file, published) {differences}"


def test_a_changed_or_unknown_field_is_a_difference():
    made = {"sac": {"hidden": [256, 256], "tau": 0.005}, "log": {"out": "/a"}}
    assert list(recorded_differences(made, {"sac": {"hidden": [256, 256]}, "log": {"out": "/b"}})) == []
    assert list(recorded_differences(made, {"sac": {"hidden": [256, 256, 256]}})) == [
        ("sac.hidden", [256, 256], [256, 256, 256])
    ]
    assert list(recorded_differences(made, {"sac": {"tau": 0.01, "gone": 1}})) == [
        ("sac.tau", 0.005, 0.01),
        ("sac.gone", None, 1),
    ]


def test_the_saved_form_is_what_config_json_holds(tmp_path):
    config = load_sweep(ROOT / "sweeps" / "fixed-nowarmup.yaml").runs[0].config
    config.save(tmp_path / "config.json")
    assert as_saved(config) == json.loads((tmp_path / "config.json").read_text())
