"""Sweeps: a YAML grid of runs, run on this machine (processes) or on a Ray cluster.

See ``docs/sweeps.md`` for the file format, the backends and the dry-run estimate.
"""

from rankrl.sweep.estimate import RunEstimate, estimate_run
from rankrl.sweep.execute import RunOutcome, execute_run, train_command
from rankrl.sweep.orchestrate import dry_run, estimate_sweep, run_sweep
from rankrl.rundir import has_checkpoint, prepare_run_dir, run_state
from rankrl.sweep.spec import Resources, RunSpec, SweepSpec, config_key, load_sweep, parse_config_key, parse_sweep

__all__ = [
    "Resources",
    "RunEstimate",
    "RunOutcome",
    "RunSpec",
    "SweepSpec",
    "config_key",
    "dry_run",
    "estimate_run",
    "estimate_sweep",
    "execute_run",
    "has_checkpoint",
    "load_sweep",
    "parse_config_key",
    "parse_sweep",
    "prepare_run_dir",
    "run_state",
    "run_sweep",
    "train_command",
]
