"""The study grid: its cells, BT-Pairwise's query-matched budgets, and clear errors for bad axes."""

from __future__ import annotations

import pytest

from rankrl.cli import main
from rankrl.errors import ConfigError
from rankrl.study.grid import StudyGrid, default_grid, parse_teacher, quick_grid


def _grid(**overrides):
    axes = dict(tasks=["drawer-open"], inputs=["state"], methods=["pl", "bt-kwise", "bt-pairwise"], ks=[2, 4],
                teachers=["rational"], budgets=[8, 16], seeds=2)
    axes.update(overrides)
    return StudyGrid.create(**axes)


def test_methods_k_and_budgets_make_the_cells():
    grid = _grid()
    assert grid.method_configs() == [("pl", 2), ("pl", 4), ("bt-kwise", 4), ("bt-pairwise", 2)]
    assert [(b.queries, b.budget_frames) for b in grid.budgets_of("pl", 4)] == [(2, 8), (4, 16)]
    # BT-Pairwise: its own ladder (8 and 16 frames = 4 and 8 pairs) plus PL K=4's query counts (2 and 4)
    assert [(b.queries, b.budget_frames) for b in grid.budgets_of("bt-pairwise", 2)] == [(2, None), (4, 8), (8, 16)]
    keys = grid.cell_keys()
    assert len(keys) == len(set(keys)) == 2 * (2 + 2 + 2 + 3)
    assert ("drawer-open", "state", "bt-pairwise", 2, "rational", 1, 2) in keys


def test_default_and_quick_grids():
    full = default_grid()
    assert full.tasks == ("drawer-open", "door-close", "button-press") and len(full.seeds) == 5
    assert {k for m, k in full.method_configs() if m == "bt-kwise"} == {3, 4, 5, 6, 8}
    assert len(full.teachers) == 8 and full.inputs == ("image", "state")
    assert len(quick_grid().cell_keys()) < len(full.cell_keys()) / 10


@pytest.mark.parametrize("text,name", [("rational", "rational"), ("beta=5", "beta=5"), ("BETA=0.50", "beta=0.5"),
                                       ("mistake=0.1", "mistake=0.1"), ("equal=0.02", "equal=0.02")])
def test_teacher_specs(text, name):
    spec = parse_teacher(text)
    assert spec.name == name
    config = spec.teacher_config()
    assert config.kind == "sim"


@pytest.mark.parametrize("overrides,flag,value", [
    ({"tasks": ["drawer-opn"]}, "--tasks", "drawer-opn"),
    ({"tasks": ["cartpole"]}, "--tasks", "cartpole"),
    ({"methods": ["rl-vlm-f"]}, "--methods", "rl-vlm-f"),
    ({"inputs": ["pixels"]}, "--inputs", "pixels"),
    ({"ks": [1, 4]}, "--k", "1"),
    ({"teachers": ["grumpy"]}, "--teachers", "grumpy"),
    ({"teachers": ["mistake=2"]}, "--teachers", "mistake=2"),
    ({"budgets": [10]}, "--budgets", "10"),
    ({"seeds": 0}, "--seeds", "0"),
])
def test_bad_axes_name_the_value_and_the_choices(overrides, flag, value):
    with pytest.raises(ConfigError) as err:
        _grid(**overrides)
    message = str(err.value)
    assert flag in message and value in message and "expected" in message


@pytest.mark.parametrize("argv,named,choice", [
    (["--tasks", "drawer-opn"], "drawer-opn", "door-close"),
    (["--methods", "ppo"], "ppo", "bt-kwise"),
    (["--teachers", "grumpy"], "grumpy", "mistake="),
    (["--k", "1"], "1", ">= 2"),
])
def test_cli_errors_are_one_line_with_exit_status_2(argv, named, choice, capsys, tmp_path):
    out = tmp_path / "study"
    assert main(["study", "label-efficiency", "--quick", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and named in err and choice in err
    assert not out.exists()
