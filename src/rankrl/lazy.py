"""Package namespaces that import their modules on first use (PEP 562).

``rankrl report`` and ``rankrl sweep`` pull in pandas, torch, rliable and Ray.
A package ``__init__`` that imported them eagerly made every ``rankrl`` command,
even ``--help`` or a one-line error, pay several seconds of imports.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any, Callable


def lazy_exports(
    package: str, modules: dict[str, tuple[str, ...]]
) -> tuple[Callable[[str], Any], Callable[[], list[str]], list[str]]:
    """A module ``__getattr__``, ``__dir__`` and ``__all__`` for ``package``.

    Args:
        package: the package's ``__name__``.
        modules: each module and the public names it defines, as an ``import`` line would list them.

    Returns:
        ``(__getattr__, __dir__, __all__)``: assign all three in the package's ``__init__``.  The first
        access to a name imports its module and caches the value in the package.
    """
    exports = {name: module for module, names in modules.items() for name in names}

    def __getattr__(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__, sorted(exports)
