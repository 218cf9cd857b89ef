"""The console script: subcommands, configuration from flags, and clear errors."""

from __future__ import annotations

import subprocess
import sys

import pytest

from rankrl.cli import build_train_config, main, make_parser


def _train_args(*argv):
    args, extra = make_parser().parse_known_args(["train", *argv])
    return args, extra


def test_every_subcommand_is_registered(capsys):
    with pytest.raises(SystemExit) as err:
        main(["--help"])
    assert err.value.code == 0
    out = capsys.readouterr().out
    for command in ("preview", "label", "train", "sweep", "report", "bench", "study"):
        assert command in out


def test_shortcuts_then_dotted_overrides_on_a_preset():
    args, extra = _train_args("--preset", "quickstart", "--task", "button-press", "--method", "bt-kwise",
                              "--k", "5", "--m", "2", "--seed", "3", "--steps", "5000",
                              "--loop.sampling", "state-diverse", "--teacher.beta", "4.0")
    cfg = build_train_config(args, extra)
    assert cfg.preset == "quickstart"
    assert (cfg.env.task, cfg.loop.method, cfg.loop.k, cfg.loop.m, cfg.loop.seed) == ("button-press-v3", "bt-kwise", 5, 2, 3)
    assert cfg.loop.total_steps == 5000 and cfg.loop.sampling == "state-diverse" and cfg.teacher.beta == 4.0
    assert cfg.reward.image_size == 64  # the rest of the preset is kept


def test_config_file_is_a_starting_point(tmp_path):
    args, extra = _train_args("--preset", "quickstart", "--k", "3")
    path = tmp_path / "config.json"
    build_train_config(args, extra).save(path)
    args, extra = _train_args("--config", str(path), "--m", "7")
    cfg = build_train_config(args, extra)
    assert (cfg.loop.k, cfg.loop.m) == (3, 7)


@pytest.mark.parametrize(
    "argv,field",
    [
        (["--k", "1"], "loop.k"),
        (["--m", "0"], "loop.m"),
        (["--steps", "-10"], "loop.total_steps"),
        (["--task", "drawer-opn"], "env.task"),
    ],
)
def test_bad_values_exit_2_naming_the_field(argv, field, capsys, tmp_path):
    assert main(["train", "--preset", "quickstart", "--out", str(tmp_path / "x"), *argv]) == 2
    err = capsys.readouterr().err
    assert field in err and "expected" in err
    assert not (tmp_path / "x").exists()  # nothing was started or written


@pytest.mark.parametrize("steps", ["0", "300"])
def test_a_run_shorter_than_one_iteration_is_refused(steps, capsys, tmp_path):
    assert main(["train", "--preset", "quickstart", "--out", str(tmp_path / "x"), "--steps", steps]) == 2
    assert capsys.readouterr().err.strip() == (
        f"rankrl train: error: invalid value for loop.total_steps: {steps} "
        "(expected at least loop.steps_per_iteration (500): a run is whole iterations)"
    )
    assert not (tmp_path / "x").exists()


def test_unknown_preset_and_method_list_the_choices(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--preset", "papr"])
    assert "quickstart" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train", "--method", "ppo"])
    assert "bt-kwise" in capsys.readouterr().err


def test_resume_needs_a_run_directory_and_its_own_config(tmp_path, capsys):
    assert main(["train", "--resume", str(tmp_path), "--k", "3"]) == 2
    assert "not a run directory: it has no config.json" in capsys.readouterr().err
    assert main(["train", "--resume", str(tmp_path / "missing")]) == 2
    assert "no such run directory" in capsys.readouterr().err
    assert main(["train", "--resume", str(tmp_path), "--preset", "quickstart"]) == 2
    assert "drop --preset" in capsys.readouterr().err


HEAVY_MODULES = ("torch", "matplotlib", "metaworld", "mujoco", "openai", "ray", "scipy")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--help"], None),
        (["train", "--config", "missing.json"], "--config: 'missing.json'"),
        (["train", "--preset", "quickstart", "--loop.k", "1", "--out", "r"], "loop.k"),
        (["sweep", "missing.yaml", "--dry-run"], "sweep file: 'missing.yaml'"),
        (["report", "--from-csv", "missing.csv", "--out", "rep"], "--from-csv: 'missing.csv'"),
        (["label", "--task", "nope", "--out", "labels"], "env.task: 'nope'"),
        (["preview", "--task", "nope", "--out", "p.png"], "'nope'"),
    ],
)
def test_help_and_bad_options_answer_before_the_heavy_libraries_load(argv, message, tmp_path):
    # A fresh interpreter: what one command imports, not what this test session already has.
    probe = (
        "import sys\n"
        "from rankrl.cli import main\n"
        "try:\n"
        "    code = main(sys.argv[1:])\n"
        "except SystemExit as exit:\n"
        "    code = exit.code\n"
        f"print('loaded:', [m for m in {HEAVY_MODULES!r} if m in sys.modules])\n"
        "sys.exit(code)\n"
    )
    result = subprocess.run([sys.executable, "-c", probe, *argv], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert result.returncode == (0 if message is None else 2), result.stderr
    if message is not None:
        assert message in result.stderr
    assert "loaded: []" in result.stdout
    assert list(tmp_path.iterdir()) == []  # a refused command writes nothing


def _config_fields():
    """Every field of TrainConfig, its sections included: (dotted name, owning dataclass, field name)."""
    import dataclasses

    from rankrl.config import TrainConfig

    out = []
    for f in dataclasses.fields(TrainConfig):
        out.append((f.name, TrainConfig, f.name))
        if dataclasses.is_dataclass(f.default_factory if f.default_factory is not dataclasses.MISSING else None):
            for sub in dataclasses.fields(f.default_factory):
                out.append((f"{f.name}.{sub.name}", f.default_factory, sub.name))
    return out


def test_every_config_field_has_a_one_line_help_that_help_fields_shows(capsys):
    from tyro._docstrings import get_field_docstring

    fields = _config_fields()
    assert len(fields) > 100
    missing = [name for name, cls, field in fields if not get_field_docstring(cls, field, ())]
    assert missing == []
    with pytest.raises(SystemExit) as done:  # tyro prints the help and exits 0
        main(["train", "--help-fields"])
    assert done.value.code == 0
    shown = " ".join(capsys.readouterr().out.split())
    for flag, words in [("--loop.method", "Feedback method"), ("--loop.warmup-iterations", "(paper: 18)"),
                        ("--sac.actor-lr", "(paper: 3e-4)"), ("--loop.sampling", "state-diverse")]:
        assert flag in shown and words in shown, flag
