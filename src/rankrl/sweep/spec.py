"""Sweep files: a YAML grid of runs -> a validated list of :class:`RunSpec`.

A sweep file names a base preset, dotted overrides applied to every run, and
one or more grid blocks (tasks x methods x K x M x sampling x seeds).  Each
method entry may carry its own K, M and sampling lists; methods without K
(BT-Pairwise, RL-VLM-F, Oracle) ignore the K axis, and Oracle ignores M and
sampling too, so the grid never holds two runs that would train the same thing.

Every run gets a stable id, ``<task>/<config key>/seed<seed>``, e.g.
``drawer-open/pl-k4-m4/seed0``; its directory is that id under the sweep's
output directory.  The format is documented in ``docs/sweeps.md``.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import re
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any, Optional

import yaml

from rankrl.config import PRESETS, TrainConfig, apply_overrides, get_preset
from rankrl.errors import ConfigError, parse_error_line
from rankrl.feedback.sampling import SAMPLINGS
from rankrl.methods import METHOD_SPECS, METHODS, method_spec
from rankrl.run_names import config_key, listwise_methods
from rankrl.rundir import config_differences
from rankrl.task_names import resolve_task, short_name
from rankrl.validation import validate


class _SweepLoader(yaml.SafeLoader):
    """PyYAML's safe loader, reading ``3e-4`` and ``1e9`` as numbers.

    PyYAML follows YAML 1.1, where a float needs a dot, so ``alpha_lr: 3e-4``
    would arrive as the string "3e-4" and fail validation.  YAML 1.2, and every
    reader of Python or JSON, take it as a float.
    """


_SweepLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$"), list("-+0123456789")
)


def load_yaml(text: str) -> Any:
    """Parse sweep YAML (a file or a ``--set`` value) with exponent-only floats as numbers."""
    return yaml.load(text, Loader=_SweepLoader)


TOP_KEYS = ("name", "description", "preset", "out", "overrides", "grid", "resources", "max_retries")
GRID_KEYS = ("tasks", "methods", "k", "m", "sampling", "seeds", "overrides")
METHOD_KEYS = ("method", "k", "m", "sampling")
RESOURCE_KEYS = ("num_cpus", "num_gpus")
AXIS_FIELDS = ("env.task", "loop.method", "loop.k", "loop.m", "loop.sampling", "loop.seed", "log.out")
"""Fields the grid owns; overrides may not set them."""


@dataclass(frozen=True)
class Resources:
    """What one run asks of a Ray cluster (fractional GPUs let several runs share a card)."""

    num_cpus: float = 1.0
    num_gpus: float = 0.0


@dataclass
class RunSpec:
    """One run of a sweep: its grid coordinates and its full configuration."""

    run_id: str
    task: str
    method: str
    k: Optional[int]
    m: Optional[int]
    sampling: str
    seed: int
    config: TrainConfig

    @property
    def key(self) -> str:
        return config_key(self.method, self.k, self.m, self.sampling)

    def run_dir(self, root: Path) -> Path:
        return Path(root) / self.run_id

    def config_for(self, root: Path) -> TrainConfig:
        """The configuration with ``log.out`` pointing at this run's directory under ``root``."""
        cfg = copy.deepcopy(self.config)
        cfg.log.out = str(self.run_dir(root).resolve())
        return cfg


@dataclass
class SweepSpec:
    """A parsed, validated sweep file."""

    name: str
    preset: str
    overrides: dict[str, Any]
    runs: list[RunSpec]
    out: Optional[str] = None
    description: str = ""
    resources: Resources = field(default_factory=Resources)
    max_retries: int = 1
    source: Optional[Path] = None

    def default_out(self) -> Path:
        """Output directory: the file's ``out`` (relative to the working directory) or ``runs/<name>``."""
        return Path(self.out) if self.out else Path("runs") / self.name


# --------------------------------------------------------------------------- parsing


def _as_list(value: Any, where: str) -> list[Any]:
    if isinstance(value, list):
        if not value:
            raise ConfigError(where, value, "a non-empty list")
        return value
    return [value]


def _check_keys(mapping: Any, allowed: tuple[str, ...], where: str) -> dict[str, Any]:
    if not isinstance(mapping, dict):
        raise ConfigError(where, mapping, f"a mapping with keys from {list(allowed)}")
    for key in mapping:
        if key not in allowed:
            raise ConfigError(f"{where}.{key}" if where else str(key), mapping[key], f"a key from {list(allowed)}")
    return mapping


def _ints(value: Any, where: str, lower: int) -> list[int]:
    items = _as_list(value, where)
    for i, item in enumerate(items):
        if isinstance(item, bool) or not isinstance(item, int) or item < lower:
            raise ConfigError(f"{where}[{i}]", item, f"an integer >= {lower}")
    return items


def _choices(value: Any, where: str, valid: tuple[str, ...]) -> list[str]:
    items = _as_list(value, where)
    for i, item in enumerate(items):
        if item not in valid:
            raise ConfigError(f"{where}[{i}]", item, f"one of {list(valid)}")
    return items


def _tasks(value: Any, where: str) -> list[str]:
    """The short names of the listed tasks (run ids use them)."""
    items = _as_list(value, where)
    names = []
    for i, item in enumerate(items):
        if not isinstance(item, str):
            raise ConfigError(f"{where}[{i}]", item, "a task name such as 'drawer-open'")
        try:
            names.append(short_name(resolve_task(item)))
        except ConfigError as err:
            raise ConfigError(f"{where}[{i}]", item, err.expected) from None
    return names


def _method_entries(value: Any, where: str, block: dict[str, Any]) -> list[tuple[str, list, list, list]]:
    """Each entry -> (method, K list, M list, sampling list), with the block's axes as defaults."""
    entries = []
    for i, raw in enumerate(_as_list(value, where)):
        here = f"{where}[{i}]"
        entry = {"method": raw} if isinstance(raw, str) else _check_keys(raw, METHOD_KEYS, here)
        if "method" not in entry:
            raise ConfigError(f"{here}.method", None, f"one of {list(METHODS)}")
        method = entry["method"]
        if method not in METHODS:
            raise ConfigError(f"{here}.method", method, f"one of {list(METHODS)}")
        ks = _ints(entry.get("k", block["k"]), f"{here}.k", 2)
        ms = _ints(entry.get("m", block["m"]), f"{here}.m", 1)
        samplings = _choices(entry.get("sampling", block["sampling"]), f"{here}.sampling", SAMPLINGS)
        if not METHOD_SPECS[method].listwise:
            if "k" in entry:
                raise ConfigError(f"{here}.k", entry["k"], f"no K: only {listwise_methods()} rank K frames")
            ks = [None]
        if not METHOD_SPECS[method].uses_teacher:
            ms, samplings = [None], ["uniform"]
        entries.append((method, ks, ms, samplings))
    return entries


def _overrides(value: Any, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(where, value, "a mapping of dotted fields to values, e.g. {'loop.total_steps': 1000}")
    for key in value:
        if key in AXIS_FIELDS:
            raise ConfigError(f"{where}.{key}", value[key], f"not an override: the grid sets {list(AXIS_FIELDS)}")
    return dict(value)


def _resources(value: Any) -> Resources:
    if value is None:
        return Resources()
    _check_keys(value, RESOURCE_KEYS, "resources")
    cpus = value.get("num_cpus", 1.0)
    gpus = value.get("num_gpus", 0.0)
    if isinstance(cpus, bool) or not isinstance(cpus, (int, float)) or cpus <= 0:
        raise ConfigError("resources.num_cpus", cpus, "a number > 0")
    if isinstance(gpus, bool) or not isinstance(gpus, (int, float)) or gpus < 0:
        raise ConfigError("resources.num_gpus", gpus, "a number >= 0 (fractions share a GPU)")
    return Resources(float(cpus), float(gpus))


def build_config(base: TrainConfig, task: str, method: str, k: Optional[int], m: Optional[int],
                 sampling: str, seed: int) -> TrainConfig:
    """The base configuration with one grid point applied and validated.

    Args:
        base: the sweep's configuration, its overrides applied.
        task: the grid point's task.
        method: its method.
        k: its K (None for methods without one).
        m: its M (None for methods without a teacher).
        sampling: its query sampling.
        seed: its seed.
    """
    axes: dict[str, Any] = {"env.task": task, "loop.method": method, "loop.seed": seed}
    if k is not None:
        axes["loop.k"] = k
    if m is not None:
        axes["loop.m"] = m
    if method_spec(method).uses_teacher:
        axes["loop.sampling"] = sampling
    return validate(apply_overrides(base, axes))


def parse_sweep(data: Any, *, name: str = "sweep", extra_overrides: Optional[dict[str, Any]] = None,
                source: Optional[Path] = None, only: Optional[list[str]] = None) -> SweepSpec:
    """Validate a sweep mapping (as loaded from YAML) and expand its grid into runs.

    ``extra_overrides`` (e.g. from ``--set`` and ``--steps``) apply after the file's own overrides.
    ``only`` (``--only``) keeps the runs whose id matches one of its globs; the others are
    never built, so an override that only the kept runs accept (an Oracle-only setting in a
    sweep that also lists PL) is no error.
    Raises :class:`ConfigError` naming the offending key or value and the valid choices.

    Args:
        data: the sweep mapping.
        name: the sweep's name when the mapping gives none.
        extra_overrides: dotted overrides applied after the file's (``--set``, ``--steps``).
        source: the file it came from, for messages.
        only: globs of run ids to keep (``--only``).
    """
    data = _check_keys(data, TOP_KEYS, "")
    preset = data.get("preset", "paper")
    if preset not in PRESETS:
        raise ConfigError("preset", preset, f"one of {sorted(PRESETS)}")
    overrides = _overrides(data.get("overrides"), "overrides")
    command_line = _overrides(extra_overrides, "--set")
    overrides.update(command_line)
    # log.progress_bar stays on: a run's output goes to its sweep.log, never a terminal, so it
    # prints progress lines there (rankrl.progress.TrainProgress) rather than a live bar
    base = apply_overrides(get_preset(preset), overrides)
    max_retries = data.get("max_retries", 1)
    if isinstance(max_retries, bool) or not isinstance(max_retries, int) or max_retries < 0:
        raise ConfigError("max_retries", max_retries, "an integer >= 0")
    out = data.get("out")
    if out is not None and not isinstance(out, str):
        raise ConfigError("out", out, "a directory path")

    if "grid" not in data:
        raise ConfigError("grid", None, f"a mapping (or list of mappings) with keys {list(GRID_KEYS)}")
    blocks = data["grid"] if isinstance(data["grid"], list) else [data["grid"]]
    runs: dict[str, RunSpec] = {}
    left_out: list[str] = []
    for b, raw_block in enumerate(blocks):
        where = "grid" if len(blocks) == 1 and not isinstance(data["grid"], list) else f"grid[{b}]"
        block = dict(_check_keys(raw_block, GRID_KEYS, where))
        for required in ("tasks", "methods", "seeds"):
            if required not in block:
                raise ConfigError(f"{where}.{required}", None, "a non-empty list")
        block.setdefault("k", base.loop.k)
        block.setdefault("m", base.loop.m)
        block.setdefault("sampling", base.loop.sampling)
        tasks = _tasks(block["tasks"], f"{where}.tasks")
        seeds = _ints(block["seeds"], f"{where}.seeds", 0)
        methods = _method_entries(block["methods"], f"{where}.methods", block)
        block_overrides = _overrides(block.get("overrides"), f"{where}.overrides")
        # The block's overrides come after the file's; --set still has the last word.
        block_base = apply_overrides(base, {**block_overrides, **command_line}) if block_overrides else base
        for task, (method, ks, ms, samplings) in itertools.product(tasks, methods):
            for k, m, sampling, seed in itertools.product(ks, ms, samplings, seeds):
                run_id = f"{task}/{config_key(method, k, m, sampling)}/seed{seed}"
                if only is not None and not _matches(run_id, only):
                    left_out.append(run_id)
                    continue
                cfg = build_config(block_base, task, method, k, m, sampling, seed)
                if run_id not in runs:
                    runs[run_id] = RunSpec(run_id, task, method, k, m, sampling, seed, cfg)
                elif runs[run_id].config != cfg:  # the same run twice (e.g. an Oracle per M) must be the same run
                    raise ConfigError(
                        f"{where}.overrides", block_overrides,
                        f"the same settings for {run_id} as the earlier block that lists it "
                        f"(differences: {'; '.join(config_differences(runs[run_id].config, cfg))})",
                    )
    if only is not None and not runs:
        raise _no_match(only, left_out)
    return SweepSpec(
        name=str(data.get("name", name)),
        preset=preset,
        overrides=overrides,
        runs=list(runs.values()),
        out=out,
        description=str(data.get("description", "")),
        resources=_resources(data.get("resources")),
        max_retries=max_retries,
        source=source,
    )


def _matches(run_id: str, patterns: list[str]) -> bool:
    return any(fnmatchcase(run_id, p) for p in patterns)


def _no_match(patterns: list[str], run_ids: list[str]) -> ConfigError:
    return ConfigError("--only", patterns, f"globs matching some run ids, e.g. {', '.join(run_ids[:3])}")


def load_sweep(path: str | Path, extra_overrides: Optional[dict[str, Any]] = None,
               only: Optional[list[str]] = None) -> SweepSpec:
    """Read and validate a sweep file (only the runs ``only`` selects; see :func:`parse_sweep`).

    Errors name the file and the bad key or value.

    Args:
        path: the YAML file.
        extra_overrides: as for :func:`parse_sweep`.
        only: as for :func:`parse_sweep`.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError("sweep file", str(path), "an existing YAML file")
    try:
        data = load_yaml(path.read_text())
    except yaml.YAMLError as err:
        raise ConfigError("sweep file", str(path), f"valid YAML ({parse_error_line(err)})") from None
    try:
        return parse_sweep(data, name=path.stem, extra_overrides=extra_overrides, source=path, only=only)
    except ConfigError as err:
        raise ConfigError(f"{path.name}: {err.field_name}", err.value, err.expected) from None
