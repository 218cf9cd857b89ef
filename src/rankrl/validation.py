"""A configuration is checked once, at the edge, into a value the parts then trust.

The edges are the CLI (``rankrl train``), a sweep's grid points and the Python API
(:func:`rankrl.loop.train`, :class:`rankrl.loop.Trainer`).  :func:`validate` returns a
normalised copy and leaves its argument alone; :func:`validated` passes on a configuration
that :func:`validate` made and that nobody has changed since, so that a run's configuration
is checked once, whichever edge it came through.

Most fields are judged by :func:`rankrl.config.check_fields`.  The fields whose choices are
registries are checked here, because the registries sit in higher layers than ``config``:
``teacher.kind`` (:data:`rankrl.teachers.TEACHERS`) and ``loop.sampling``
(:data:`rankrl.feedback.sampling.SAMPLINGS`); and the prompt and price files the teacher
section names are read here, once.
"""

from __future__ import annotations

import copy
import json

from rankrl.config import TrainConfig, check_fields
from rankrl.feedback.sampling import sampling
from rankrl.teachers import check_teacher_kind
from rankrl.teachers.pricing import load_prices
from rankrl.teachers.prompts import load_prompts

_FINGERPRINT = "_validated_as"
"""Attribute of a copy :func:`validate` returned: its content at that moment."""


def _fingerprint(cfg: TrainConfig) -> str:
    data = cfg.to_dict()
    # Where a run is written is filled in by the edge that starts it (``train``'s ``out``, a
    # sweep's root) after the check, and no check depends on it.
    data["log"].pop("out")
    return json.dumps(data, sort_keys=True, default=str)


def validate(cfg: TrainConfig) -> TrainConfig:
    """A checked, normalised copy of ``cfg`` (the task's full name, tuples of floats).

    Raises:
        ConfigError: naming the first field that is wrong and what it may be.
    """
    new = copy.deepcopy(cfg)
    check_fields(new)
    t = new.teacher
    check_teacher_kind(t.kind)
    # The files a configuration names are read now, whatever the teacher, so that a bad one is
    # reported at once rather than after the libraries and environments have loaded.
    if t.prompts_file is not None:
        load_prompts(t.prompts_file, new.env.task, t.task_description)
    if t.prices_file is not None:
        load_prices(t.prices_file)
    sampling(new.loop.sampling)
    setattr(new, _FINGERPRINT, _fingerprint(new))
    return new


def is_validated(cfg: TrainConfig) -> bool:
    """Whether :func:`validate` returned ``cfg`` (or a copy of it) and nothing has changed since."""
    return getattr(cfg, _FINGERPRINT, None) == _fingerprint(cfg)


def validated(cfg: TrainConfig) -> TrainConfig:
    """``cfg`` itself when :func:`is_validated`, else :func:`validate` of it."""
    return cfg if is_validated(cfg) else validate(cfg)
