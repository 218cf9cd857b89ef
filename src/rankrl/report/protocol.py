"""Where a run's episodes start, and what that makes of its numbers.

Three settings decide it: ``env.init_states`` (the object's start in training),
``env.hand_init`` (the hand's) and ``eval.starts`` (where the evaluation episodes
start).  A run table carries them as the columns :data:`PROTOCOL_COLUMNS`; a
missing value means unknown (a CSV that does not say).

* A run is a **single-start result** when it was evaluated from its one training
  start (``eval.starts = training`` with ``env.init_states = fixed``): a
  deterministic policy then repeats one trajectory, and every evaluation is one
  outcome, 0 or 100 %.
* A run is **comparable with the paper** when its protocol is the ``paper``
  preset's (read from :func:`rankrl.config.paper_preset` at each call, so it
  follows the preset), and not a single-start result.  A field a run does not
  state is not held against it: an input that says nothing about its starts
  (the paper's own file) is compared as given.
"""

from __future__ import annotations

import pandas as pd

from rankrl.config import TrainConfig, paper_preset

PROTOCOL_COLUMNS = ("init_states", "hand_init", "eval_starts")
"""The run-table columns of ``env.init_states``, ``env.hand_init`` and ``eval.starts``."""
SETTING_NAMES = {"init_states": "env.init_states", "hand_init": "env.hand_init", "eval_starts": "eval.starts"}


def protocol_of(cfg: TrainConfig) -> dict[str, str]:
    """A config's start protocol, keyed by :data:`PROTOCOL_COLUMNS`."""
    return {"init_states": cfg.env.init_states, "hand_init": cfg.env.hand_init, "eval_starts": cfg.eval.starts}


def paper_protocol() -> dict[str, str]:
    """The ``paper`` preset's start protocol."""
    return protocol_of(paper_preset())


def _value(protocol: dict[str, object], column: str) -> str:
    return "unknown" if pd.isna(protocol.get(column)) else str(protocol[column])


def describe(protocol: dict[str, object]) -> str:
    """``env.init_states=fixed, env.hand_init=rl-vlm-f, eval.starts=training`` (unknown fields say so)."""
    return ", ".join(f"{SETTING_NAMES[c]}={_value(protocol, c)}" for c in PROTOCOL_COLUMNS)


def protocol_slug(protocol: dict[str, object]) -> str:
    """A file-name part for a protocol: ``fixed_rl-vlm-f_training`` (``unknown`` for an unknown field)."""
    return "_".join(_value(protocol, c) for c in PROTOCOL_COLUMNS)


def _is(values: pd.Series, value: str) -> pd.Series:
    """Elementwise ``values == value``, False where unknown."""
    return pd.Series([v == value if not pd.isna(v) else False for v in values], index=values.index, dtype=bool)


def single_start(runs: pd.DataFrame) -> pd.Series:
    """True for the runs evaluated from their one training start (``eval.starts = training``, ``init_states = fixed``)."""
    return _is(runs["eval_starts"], "training") & _is(runs["init_states"], "fixed")


def differs_from_paper(runs: pd.DataFrame) -> pd.Series:
    """True for the runs with a known protocol field other than the ``paper`` preset's."""
    paper = paper_protocol()
    differs = pd.Series(False, index=runs.index)
    for column in PROTOCOL_COLUMNS:
        differs |= runs[column].notna() & ~_is(runs[column], paper[column])
    return differs


def comparable_with_paper(runs: pd.DataFrame) -> pd.Series:
    """True for the runs whose numbers may be set against the paper's (see the module docstring)."""
    return ~differs_from_paper(runs) & ~single_start(runs)


def protocol_groups(runs: pd.DataFrame) -> list[tuple[dict[str, object], pd.DataFrame]]:
    """The runs split by start protocol (an unknown field is None and a value of its own), largest group first."""
    members: dict[tuple, list] = {}
    for index, row in zip(runs.index, runs[list(PROTOCOL_COLUMNS)].itertuples(index=False)):
        members.setdefault(tuple(None if pd.isna(v) else v for v in row), []).append(index)
    groups = [(dict(zip(PROTOCOL_COLUMNS, key)), runs.loc[index]) for key, index in members.items()]
    return sorted(groups, key=lambda group: -len(group[1]))
