"""Sweeps: a YAML grid of runs, run on this machine (processes) or on a Ray cluster.

See ``docs/sweeps.md`` for the file format, the backends and the dry-run estimate.
"""

from rankrl.lazy import lazy_exports

_EXPORTS = {
    "Resources": "rankrl.sweep.spec",
    "RunEstimate": "rankrl.sweep.estimate",
    "RunOutcome": "rankrl.sweep.execute",
    "RunSpec": "rankrl.sweep.spec",
    "SweepSpec": "rankrl.sweep.spec",
    "config_key": "rankrl.sweep.spec",
    "dry_run": "rankrl.sweep.orchestrate",
    "estimate_run": "rankrl.sweep.estimate",
    "estimate_sweep": "rankrl.sweep.orchestrate",
    "execute_run": "rankrl.sweep.execute",
    "has_checkpoint": "rankrl.rundir",
    "load_sweep": "rankrl.sweep.spec",
    "parse_config_key": "rankrl.sweep.spec",
    "parse_sweep": "rankrl.sweep.spec",
    "prepare_run_dir": "rankrl.rundir",
    "run_state": "rankrl.rundir",
    "run_sweep": "rankrl.sweep.orchestrate",
    "train_command": "rankrl.sweep.execute",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
