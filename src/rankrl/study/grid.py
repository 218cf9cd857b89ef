"""The study's grid: tasks x reward inputs x methods x K x teachers x budgets x seeds, and its validation.

Budgets are a ladder of **frames shown** (what a VLM's price scales with).
A method with K frames per query is fitted at ``F / K`` queries for every
budget ``F``, so every ladder value must be a multiple of every K.  So that
BT-Pairwise can also be compared at an equal number of *queries*, it is
additionally fitted at every query count a listwise method reaches
(``F / K`` for K >= 3); those cells carry no ``budget_frames``.

A cell (one row of results.csv) is ``(task, input, method, k, teacher, seed,
queries)``.  A *series* is the cells of one ``(task, input, method, k,
teacher, seed)``: they share one stream of labelled queries, each budget
using its first ``queries`` queries (labels accumulate as they are paid for).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Optional

from rankrl.config import REWARD_INPUTS, TeacherConfig
from rankrl.errors import ConfigError
from rankrl.task_names import PAPER_TASKS, list_tasks, resolve_task, short_name

STUDY_METHODS = ("pl", "bt-kwise", "bt-pairwise")
PAIRWISE = "bt-pairwise"
TEACHER_FORMS = "rational, beta=<b >= 0>, mistake=<p in [0, 1]>, or equal=<threshold > 0>"
"""The teacher specifications :func:`parse_teacher` accepts."""


@dataclass(frozen=True)
class TeacherSpec:
    """One simulated teacher of the study: a canonical name and its noise model."""

    name: str
    beta: Optional[float] = None
    mistake_prob: float = 0.0
    equal_threshold: Optional[float] = None

    def teacher_config(self) -> TeacherConfig:
        """The :class:`TeacherConfig` of this teacher (simulated, no request cap)."""
        return TeacherConfig(kind="sim", beta=self.beta, mistake_prob=self.mistake_prob,
                             equal_threshold=self.equal_threshold)


def parse_teacher(text: str) -> TeacherSpec:
    """``rational``, ``beta=5``, ``mistake=0.1`` or ``equal=0.02`` -> a :class:`TeacherSpec`.

    Raises:
        ConfigError: anything else, or a value out of range.
    """
    raw = str(text).strip().lower()
    if raw == "rational":
        return TeacherSpec("rational")
    kind, sep, value_text = raw.partition("=")
    try:
        value = float(value_text) if sep else math.nan
    except ValueError:
        value = math.nan
    valid = {
        "beta": lambda v: v >= 0,
        "mistake": lambda v: 0 <= v <= 1,
        "equal": lambda v: v > 0,
    }
    if kind not in valid or not math.isfinite(value) or not valid[kind](value):
        raise ConfigError("--teachers", text, TEACHER_FORMS)
    name = f"{kind}={value:g}"
    if kind == "beta":
        return TeacherSpec(name, beta=value)
    if kind == "mistake":
        return TeacherSpec(name, mistake_prob=value)
    return TeacherSpec(name, equal_threshold=value)


@dataclass(frozen=True)
class Budget:
    """One fit of a series: its first ``queries`` queries; ``budget_frames`` is its ladder value (None: query-matched)."""

    queries: int
    budget_frames: Optional[int]


@dataclass(frozen=True)
class Series:
    """The cells of one (task, input, method, k, teacher, seed), with the budgets to fit."""

    task: str
    input: str
    method: str
    k: int
    teacher: str
    seed: int
    budgets: tuple[Budget, ...]

    @property
    def key(self) -> tuple:
        return (self.task, self.input, self.method, self.k, self.teacher, self.seed)

    def cell_keys(self) -> list[tuple]:
        """The results.csv key of every cell of the series."""
        return [(*self.key, b.queries) for b in self.budgets]


@dataclass(frozen=True)
class StudyGrid:
    """The axes of a study.  Build it with :meth:`create`, which validates every axis."""

    tasks: tuple[str, ...]
    inputs: tuple[str, ...]
    methods: tuple[str, ...]
    ks: tuple[int, ...]
    teachers: tuple[TeacherSpec, ...]
    budgets: tuple[int, ...]
    seeds: tuple[int, ...]

    @classmethod
    def create(
        cls,
        tasks: list[str] | tuple[str, ...],
        inputs: list[str] | tuple[str, ...],
        methods: list[str] | tuple[str, ...],
        ks: list[int] | tuple[int, ...],
        teachers: list[str] | tuple[str, ...],
        budgets: list[int] | tuple[int, ...],
        seeds: int,
    ) -> "StudyGrid":
        """Validate and normalise the axes.

        Args:
            tasks: Meta-World task names (short or ``-v3``).
            inputs: reward inputs, ``image`` and/or ``state``.
            methods: any of :data:`STUDY_METHODS`.
            ks: frames per ranking query (each >= 2); BT-Kwise uses the ones >= 3.
            teachers: teacher specifications (see :func:`parse_teacher`).
            budgets: the ladder of frames shown, each a multiple of every K in use.
            seeds: the number of seeds (0, 1, ..., seeds - 1).

        Raises:
            ConfigError: naming the first invalid value and the valid choices.
        """
        meta_world = [t for t in list_tasks() if t != "cartpole"]
        task_names = []
        for task in tasks:
            try:
                full = resolve_task(task)
            except ConfigError:
                full = "cartpole"
            if full == "cartpole":
                raise ConfigError("--tasks", task, f"one of the Meta-World tasks {meta_world}")
            task_names.append(short_name(full))
        for name in inputs:
            if name not in REWARD_INPUTS:
                raise ConfigError("--inputs", name, f"one of {list(REWARD_INPUTS)}")
        for method in methods:
            if method not in STUDY_METHODS:
                raise ConfigError("--methods", method, f"one of {list(STUDY_METHODS)}")
        for k in ks:
            if isinstance(k, bool) or not isinstance(k, int) or k < 2:
                raise ConfigError("--k", k, "integers >= 2 (frames per ranking query)")
        specs = tuple(parse_teacher(t) for t in teachers)
        if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
            raise ConfigError("--seeds", seeds, "an integer >= 1")
        grid = cls(
            tasks=_unique(task_names, "--tasks"),
            inputs=_unique(list(inputs), "--inputs"),
            methods=_unique(list(methods), "--methods"),
            ks=tuple(sorted(_unique(list(ks), "--k"))),
            teachers=_unique_specs(specs),
            budgets=tuple(sorted(_unique(list(budgets), "--budgets"))),
            seeds=tuple(range(seeds)),
        )
        sizes = sorted({k for _, k in grid.method_configs()})
        for budget in grid.budgets:
            if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
                raise ConfigError("--budgets", budget, "positive integers (frames shown)")
            bad = [k for k in sizes if budget % k]
            if bad:
                raise ConfigError("--budgets", budget, f"a multiple of every query size in use {sizes} "
                                  f"(not of {bad}), e.g. a multiple of {math.lcm(*sizes)}")
        if not grid.method_configs():
            raise ConfigError("--k", list(ks), "at least one K >= 3 when bt-kwise is the only method")
        return grid

    def method_configs(self) -> list[tuple[str, int]]:
        """(method, frames per query) of every configuration: PL at each K, BT-Kwise at each K >= 3, BT-Pairwise at 2."""
        out = []
        for method in STUDY_METHODS:
            if method not in self.methods:
                continue
            if method == PAIRWISE:
                out.append((method, 2))
            else:
                out += [(method, k) for k in self.ks if method == "pl" or k >= 3]
        return out

    def budgets_of(self, method: str, k: int) -> tuple[Budget, ...]:
        """The fits of one configuration, by increasing queries (see the module docstring)."""
        own = {f // k: f for f in self.budgets}
        if method == PAIRWISE:
            listwise = {kk for m, kk in self.method_configs() if m != PAIRWISE and kk >= 3}
            for f, kk in itertools.product(self.budgets, listwise):
                own.setdefault(f // kk, None)
        return tuple(Budget(q, own[q]) for q in sorted(own))

    def teacher(self, name: str) -> TeacherSpec:
        """The teacher spec called ``name``."""
        for spec in self.teachers:
            if spec.name == name:
                return spec
        raise ConfigError("teacher", name, f"one of {[t.name for t in self.teachers]}")

    def series(self) -> list[Series]:
        """Every series of the grid, task by task (so a worker keeps one pool warm)."""
        out = []
        for task, seed, teacher, input_kind in itertools.product(
            self.tasks, self.seeds, self.teachers, self.inputs
        ):
            for method, k in self.method_configs():
                out.append(Series(task, input_kind, method, k, teacher.name, seed, self.budgets_of(method, k)))
        return out

    def cell_keys(self) -> list[tuple]:
        """Every cell of the grid (results.csv keys)."""
        return [key for s in self.series() for key in s.cell_keys()]


def _unique(values: list, flag: str) -> tuple:
    if not values:
        raise ConfigError(flag, values, "at least one value")
    return tuple(dict.fromkeys(values))


def _unique_specs(specs: tuple[TeacherSpec, ...]) -> tuple[TeacherSpec, ...]:
    if not specs:
        raise ConfigError("--teachers", [], f"at least one of {TEACHER_FORMS}")
    return tuple({s.name: s for s in specs}.values())


DEFAULT_TEACHERS = ("rational", "beta=20", "beta=5", "beta=1", "mistake=0.1", "mistake=0.2", "mistake=0.3", "equal=0.02")


def default_grid(tasks: Optional[list[str]] = None) -> StudyGrid:
    """The full study: the paper's three tasks, both inputs, K in {2, 3, 4, 5, 6, 8}, eight teachers, 5 seeds."""
    return StudyGrid.create(
        tasks=tasks or list(PAPER_TASKS),
        inputs=["image", "state"],
        methods=list(STUDY_METHODS),
        ks=[2, 3, 4, 5, 6, 8],
        teachers=list(DEFAULT_TEACHERS),
        budgets=[120, 240, 480],
        seeds=5,
    )


def quick_grid(tasks: Optional[list[str]] = None) -> StudyGrid:
    """A few-minute study: one task, K in {2, 4, 8}, three teachers, three budgets, 3 seeds."""
    return StudyGrid.create(
        tasks=tasks or ["drawer-open"],
        inputs=["image", "state"],
        methods=list(STUDY_METHODS),
        ks=[2, 4, 8],
        teachers=["rational", "beta=5", "mistake=0.2"],
        budgets=[80, 160, 320],
        seeds=3,
    )
