"""A whole sweep: prepare run directories, skip finished runs, hand the rest to a backend, summarise.

Idempotent: finished runs are skipped, unfinished ones resume from their
checkpoints, and a run directory created with another configuration stops
the sweep before anything runs.  A failed run never stops the others.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path
from typing import Literal, Optional

from rich.console import Console
from rich.table import Table

from rankrl.errors import ConfigError
from rankrl.sweep import execute
from rankrl.sweep.display import SweepProgress, print_summary
from rankrl.sweep.estimate import RunEstimate, estimate_run
from rankrl.sweep.execute import CommandFactory, Runner, RunOutcome
from rankrl.config import TrainConfig
from rankrl.rundir import compare_with_stored, lock_holder, prepare_run_dir, run_state
from rankrl.runlog import read_eval
from rankrl.sweep.spec import Resources, SweepSpec

Backend = Literal["local", "ray"]
BACKENDS = ("local", "ray")
STATUS_FILE = "sweep_status.csv"


def _write_manifest(spec: SweepSpec, out: Path) -> None:
    manifest = {
        "name": spec.name,
        "source": str(spec.source) if spec.source else None,
        "preset": spec.preset,
        "overrides": spec.overrides,
        "resources": dataclasses.asdict(spec.resources),
        "max_retries": spec.max_retries,
        "runs": [run.run_id for run in spec.runs],
    }
    (out / "sweep.json").write_text(json.dumps(manifest, indent=2, default=str) + "\n")


def _write_status(outcomes: list[RunOutcome], out: Path) -> None:
    with (out / STATUS_FILE).open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["run_id", "status", "attempts", "seconds", "resumed", "error"])
        for o in outcomes:
            writer.writerow([o.run_id, o.status, o.attempts, f"{o.seconds:.1f}", o.resumed, o.error or ""])


def run_sweep(
    spec: SweepSpec,
    out: Path,
    *,
    backend: Backend = "local",
    workers: Optional[int] = None,
    address: Optional[str] = None,
    resources: Optional[Resources] = None,
    max_retries: Optional[int] = None,
    runner: Optional[Runner] = None,
    command: Optional[CommandFactory] = None,
    console: Optional[Console] = None,
    extend: bool = False,
) -> list[RunOutcome]:
    """Run every unfinished run of ``spec`` under ``out``; returns one outcome per run, in grid order.

    With ``extend``, a stored run that differs from the sweep's only by a shorter
    ``loop.total_steps`` is continued to the sweep's length (:func:`rankrl.rundir.prepare_run_dir`).

    ``runner`` (Ray; default :func:`rankrl.loop.train`) and ``command`` (local; default
    :func:`rankrl.sweep.execute.train_command`) replace how one run is performed, for tests.

    Args:
        spec: the parsed sweep.
        out: the sweep directory (one run directory per run id under it).
        backend: ``local`` (subprocesses) or ``ray``.
        workers: runs at a time (local), or at most in flight (Ray).
        address: a Ray cluster to join (default: start a local instance).
        resources: CPUs and GPUs per run (default: the sweep file's).
        max_retries: further attempts of a failed run (default: the sweep file's).
        runner: how Ray performs one run (tests pass a fake).
        command: how the local backend starts one run (tests pass a fake).
        console: where progress and the summary go.
        extend: continue stored runs that are shorter than the sweep's ``loop.total_steps``.
    """
    if backend not in BACKENDS:
        raise ConfigError("--backend", backend, f"one of {list(BACKENDS)}")
    if workers is not None and workers < 1:
        raise ConfigError("--workers", workers, "an integer >= 1")
    console = console or Console(stderr=True)
    resources = resources or spec.resources
    retries = spec.max_retries if max_retries is None else max_retries
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _write_manifest(spec, out)

    outcomes: dict[str, RunOutcome] = {}
    todo: list[tuple[str, Path]] = []
    elsewhere: list[str] = []
    for run in spec.runs:
        run_dir = run.run_dir(out).resolve()  # absolute: Ray workers need not share our working directory
        owner = lock_holder(run_dir)
        if owner is not None:  # e.g. another sweep over the same --out, with another --only
            outcomes[run.run_id] = RunOutcome(run.run_id, "running")
            elsewhere.append(f"{run.run_id} (pid {owner})")
        elif prepare_run_dir(run_dir, run.config_for(out), extend=extend) == "finished":
            outcomes[run.run_id] = RunOutcome(run.run_id, "skipped")
        else:
            todo.append((run.run_id, run_dir))
    skipped = sum(o.status == "skipped" for o in outcomes.values())
    if skipped:
        console.print(f"{skipped} of {len(spec.runs)} runs already finished: skipped")
    if elsewhere:
        console.print(f"{len(elsewhere)} runs are training in another process, left to it: {', '.join(elsewhere)}")

    if todo:
        with SweepProgress(len(todo), f"{spec.name} ({backend})", console) as progress:
            if backend == "local":
                from rankrl.sweep.local import run_local

                done = run_local(todo, workers=workers or 1, max_retries=retries, command=command or execute.train_command,
                                 threads=max(1, round(resources.num_cpus)), progress=progress)
            else:
                from rankrl.sweep.ray_backend import run_ray

                done = run_ray(todo, resources=resources, max_retries=retries, address=address,
                               workers=workers, runner=runner, progress=progress)
        outcomes.update((o.run_id, o) for o in done)

    ordered = [outcomes[run.run_id] for run in spec.runs]
    _write_status(ordered, out)
    print_summary(ordered, console)
    return ordered


# --------------------------------------------------------------------------- dry run


def _fmt_int(n: int) -> str:
    return f"{n:,}"


def _fmt_cost(c: Optional[float]) -> str:
    return "unknown" if c is None else f"${c:,.2f}"


CONFLICT = "other settings"
"""The dry run's state for a run directory started with another configuration (the sweep would stop on it)."""
SHORTER = "shorter (--extend)"
"""The dry run's state for a run directory that only asks for fewer steps (``--extend`` continues it)."""
EXTEND = "to extend"
"""The dry run's state, with ``--extend``, for a run that the sweep would continue to its new length."""
RUNNING = "running"
"""The dry run's state for a run another process is training now (the sweep leaves it alone)."""


def _dry_state(run_dir: Path, cfg: TrainConfig, extend: bool = False) -> str:
    """What :func:`run_sweep` would find: new, resumable, finished, :data:`RUNNING`, :data:`EXTEND`,
    :data:`SHORTER` or :data:`CONFLICT`."""
    if not run_dir.exists():
        return "new"
    if lock_holder(run_dir) is not None:
        return RUNNING
    diffs, longer = compare_with_stored(run_dir, cfg)
    if not diffs:
        return run_state(run_dir)
    if not longer:
        return CONFLICT
    return EXTEND if extend else SHORTER


def estimate_sweep(spec: SweepSpec, out: Path, extend: bool = False) -> list[tuple[str, str, RunEstimate]]:
    """``(run_id, state, estimate)`` per run; nothing is created or spent.

    ``state`` is what the sweep would find: ``new``, ``resumable``, ``finished``, or
    :data:`CONFLICT` for a directory whose ``config.json`` differs from the sweep's
    (the real sweep refuses to start while one exists).

    Args:
        spec: the parsed sweep.
        out: the sweep directory.
        extend: count shorter stored runs as extended rather than conflicting.
    """
    from rankrl.teachers import pricing

    prices_cache: dict[Optional[str], dict] = {}
    rows = []
    for run in spec.runs:
        file = run.config.teacher.prices_file
        if run.config.teacher.kind == "openai" and file not in prices_cache:
            prices_cache[file] = pricing.load_prices(file)
        est = estimate_run(run.config, prices_cache.get(file))
        rows.append((run.run_id, _dry_state(run.run_dir(out), run.config_for(out), extend), est))
    return rows


def _by_configuration(spec: SweepSpec, rows: list[tuple[str, str, RunEstimate]]) -> Table:
    """Per configuration key (e.g. ``pl-k4-m4``): runs, usage of one run, and the total cost."""
    keys = {run.run_id: run.key for run in spec.runs}
    groups: dict[str, list[RunEstimate]] = {}
    for run_id, _, est in rows:
        groups.setdefault(keys[run_id], []).append(est)
    table = Table(title="by configuration")
    for name in ("configuration", "runs", "requests / run", "input tok / run", "cost / run", "cost"):
        table.add_column(name, justify="left" if name == "configuration" else "right")
    for key, ests in groups.items():
        costs = [e.cost for e in ests]
        total = None if any(c is None for c in costs) else sum(c or 0.0 for c in costs)
        first = ests[0]
        table.add_row(key, str(len(ests)), _fmt_int(first.requests), _fmt_int(first.input_tokens),
                      _fmt_cost(first.cost), _fmt_cost(total))
    return table


def _last_eval_text(run_dir: Path) -> str:
    """E.g. ``30,000: 45%`` (the run's newest evaluation: its step and success at any step), or ``-``."""
    try:
        rows = read_eval(run_dir)
    except (OSError, ValueError):
        return "-"
    return f"{int(rows[-1]['env_step']):,}: {rows[-1]['success_rate']:.0%}" if rows else "-"


def dry_run(
    spec: SweepSpec, out: Path, console: Optional[Console] = None, extend: bool = False
) -> list[tuple[str, str, RunEstimate]]:
    """Print the runs and the estimated teacher requests, tokens and cost of the sweep.

    Args:
        spec: the parsed sweep.
        out: the sweep directory.
        console: where the table goes.
        extend: as for :func:`estimate_sweep`.
    """
    console = console or Console(width=max(Console().width, 132))
    rows = estimate_sweep(spec, out, extend)
    by_id = {run.run_id: run for run in spec.runs}
    table = Table(title=f"sweep {spec.name}: {len(rows)} runs -> {out}")
    for name, justify in [("run", "left"), ("state", "left"), ("last eval", "right"), ("teacher", "left"), ("steps", "right"),
                          ("requests", "right"), ("input tok", "right"), ("output tok", "right"), ("cost", "right")]:
        table.add_column(name, justify=justify)  # type: ignore[arg-type]
    for run_id, state, est in rows:
        cfg = by_id[run_id].config
        teacher = "-" if est.queries == 0 else (cfg.teacher.model if cfg.teacher.kind == "openai" else "sim")
        table.add_row(run_id, state, _last_eval_text(by_id[run_id].run_dir(out)), teacher,
                      _fmt_int(cfg.loop.total_steps), _fmt_int(est.requests),
                      _fmt_int(est.input_tokens), _fmt_int(est.output_tokens), _fmt_cost(est.cost))

    def total(selected: list[RunEstimate]) -> tuple[str, str, str, str]:
        costs = [e.cost for e in selected]
        cost = None if any(c is None for c in costs) else sum(c or 0.0 for c in costs)
        return (_fmt_int(sum(e.requests for e in selected)), _fmt_int(sum(e.input_tokens for e in selected)),
                _fmt_int(sum(e.output_tokens for e in selected)), _fmt_cost(cost))

    table.add_section()
    table.add_row("[bold]total", "", "", "", "", *total([e for _, _, e in rows]))
    remaining = [e for _, state, e in rows if state != "finished"]
    if len(remaining) != len(rows):
        table.add_row("[bold]still to run", f"{len(remaining)} runs", "", "", "", *total(remaining))
    console.print(table)
    console.print(_by_configuration(spec, rows))
    conflicts = [run_id for run_id, state, _ in rows if state == CONFLICT]
    if conflicts:
        console.print(f"[red]{len(conflicts)} run directories were started with other settings, and the sweep "
                      f"would stop on them: {', '.join(conflicts)}.  Use another --out, or delete them.[/red]")
    sim = sum(1 for _, _, e in rows if e.queries and not e.paid)
    if sim:
        console.print(f"{sim} runs use the simulated teacher: no API requests, nothing spent.")
    unknown = sorted({by_id[r].config.teacher.model for r, _, e in rows if e.cost is None})
    if unknown:
        console.print(f"[yellow]no price for {unknown}: add it with teacher.prices_file[/yellow]")
    placeholder = sorted({by_id[r].config.teacher.model for r, _, e in rows if e.placeholder_price})
    if placeholder:
        console.print(f"[yellow]the price of {placeholder} is a placeholder in the price table: set the real one "
                      f"with teacher.prices_file before trusting the cost[/yellow]")
    console.print("Estimate: requests = feedback iterations x M x calls per query; tokens from "
                  "rankrl.teachers.pricing.estimate_request_tokens (see docs/sweeps.md).")
    return rows
