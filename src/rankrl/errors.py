"""The error type every layer raises for a bad setting, and its one-line parse messages.

This module imports nothing from rankrl, so any module may import it.
"""

from __future__ import annotations

import errno
import json
from collections.abc import Mapping
from typing import Any, TypeVar

T = TypeVar("T")

STORAGE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO})
"""OS errors that mean the disk cannot take what is written: a fault outside rankrl, not a bug."""


class ConfigError(ValueError):
    """A configuration value is invalid.  The message names the field, the value and the valid choices."""

    def __init__(self, field_name: str, value: Any, expected: str):
        self.field_name = field_name
        self.value = value
        self.expected = expected
        super().__init__(f"invalid value for {field_name}: {value!r} (expected {expected})")


class RunFault(RuntimeError):
    """A fault outside rankrl stopped a command: a full disk, a teacher that cannot be reached.

    The message is one line: what happened, what was kept, and what to do.  The command line
    prints it without a traceback and exits with status 1 (a bad setting, :class:`ConfigError`,
    exits with 2).
    """

    def with_hint(self, hint: str) -> "RunFault":
        """The same fault, its message followed by ``hint`` (e.g. how to resume)."""
        return type(self)(f"{self}; {hint}")


def lookup(table: Mapping[str, T], name: str, field_name: str) -> T:
    """``table[name]``; an unknown name raises :class:`ConfigError` on ``field_name`` listing the table's names.

    Every registry (methods, query kinds, teachers, reward losses, samplings) is asked through this,
    so its error always lists exactly what the table holds.
    """
    if name not in table:
        raise ConfigError(field_name, name, f"one of {list(table)}")
    return table[name]


def parse_error_line(err: Exception) -> str:
    """A JSON or YAML parse error in one line: what went wrong and where."""
    mark = getattr(err, "problem_mark", None)  # PyYAML's message spans several lines
    if mark is not None:
        return f"{getattr(err, 'problem', None) or 'invalid YAML'} at line {mark.line + 1}, column {mark.column + 1}"
    if isinstance(err, json.JSONDecodeError):
        return f"{err.msg} at line {err.lineno}, column {err.colno}"
    return str(err).splitlines()[0] if str(err) else type(err).__name__
