"""scripts/diagnose.sh: every factor is a valid sweep, factors joined by + apply together, bad names are refused."""

from __future__ import annotations

import shlex
import subprocess
from pathlib import Path

import pytest

from rankrl.sweep.cli import _parse_set
from rankrl.sweep.spec import load_sweep

ROOT = Path(__file__).resolve().parents[1]
FACTORS = ("base scale-none random-starts mt1-starts no-clip mse target-every-step alpha-sb3 no-critic-reset "
           "no-warmup step-updates no-grad-clip sb3-actor sb3-options sb3-all").split()


def printed(*factors: str) -> list[list[str]]:
    out = subprocess.run(["bash", "scripts/diagnose.sh", "--print", *factors], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    return [shlex.split(line) for line in out.splitlines()]


def config_of(command: list[str]):
    """The one run's config of a printed ``rankrl sweep FILE --out DIR --set ...`` command."""
    sets = [command[i + 1] for i, word in enumerate(command) if word == "--set"]
    (run,) = load_sweep(ROOT / command[4], _parse_set(sets)).runs
    return command[command.index("--out") + 1], run.config


def test_every_factor_is_a_sweep_that_loads_and_changes_what_it_names():
    commands = printed(*FACTORS)
    assert len(commands) == len(FACTORS)
    configs = dict(config_of(c) for c in commands)
    assert list(configs) == [f"runs/diagnose/{f}" for f in FACTORS]
    base = configs["runs/diagnose/base"]
    assert base.env.init_states == "fixed" and base.loop.reward_scale == "bound" and base.loop.total_steps == 40_000
    alpha = configs["runs/diagnose/alpha-sb3"].sac
    assert (alpha.init_alpha, alpha.alpha_lr) == (1.0, 3e-4)  # "3e-4" once arrived as a string and was refused
    sb3 = configs["runs/diagnose/sb3-options"]
    assert (sb3.sac.target_q_clip, sb3.loop.reward_scale, sb3.sac.huber, sb3.sac.target_update_every) == (
        1e9, "none", False, 1)
    assert (sb3.loop.critic_reset, sb3.loop.warmup_iterations, sb3.sac.alpha_lr) == (False, 0, 3e-4)
    assert (sb3.loop.update_schedule, sb3.sac.grad_clip) == ("iteration", 10.0)  # published runs: keep its meaning
    everything = configs["runs/diagnose/sb3-all"]
    assert (everything.loop.update_schedule, everything.sac.grad_clip, everything.sac.huber) == ("step", 1e9, False)
    assert (everything.sac.log_std_squash, everything.sac.log_std_bounds) == ("clamp", (-20, 2))
    assert configs["runs/diagnose/step-updates"].loop.update_schedule == "step"


def test_factors_joined_by_plus_apply_together_in_their_own_directory():
    (command,) = printed("mt1-starts+alpha-sb3")
    out, cfg = config_of(command)
    assert out == "runs/diagnose/mt1-starts+alpha-sb3"
    assert (cfg.env.init_states, cfg.sac.init_alpha, cfg.sac.alpha_lr) == ("mt1", 1.0, 3e-4)


@pytest.mark.parametrize("factors", [["huber"], ["mt1-starts+huber"]])
def test_an_unknown_factor_is_refused_with_the_choices(factors):
    done = subprocess.run(["bash", "scripts/diagnose.sh", "--print", *factors], cwd=ROOT, capture_output=True,
                          text=True)
    assert done.returncode == 2 and done.stdout == ""
    assert "unknown factor huber" in done.stderr and "alpha-sb3" in done.stderr and "mt1-starts" in done.stderr
