"""Sweeps: a YAML grid of runs, run on this machine (processes) or on a Ray cluster.

See ``docs/sweeps.md`` for the file format, the backends and the dry-run estimate.
"""

from rankrl.lazy import lazy_exports

_MODULES = {
    "rankrl.sweep.spec": ("Resources", "RunSpec", "SweepSpec", "load_sweep", "parse_sweep"),
    "rankrl.sweep.estimate": ("RunEstimate", "estimate_run"),
    "rankrl.sweep.execute": ("RunOutcome", "execute_run", "train_command"),
    "rankrl.sweep.orchestrate": ("dry_run", "estimate_sweep", "run_sweep"),
    "rankrl.rundir": ("has_checkpoint", "prepare_run_dir", "run_state"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _MODULES)
