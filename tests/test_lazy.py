"""Packages whose names import on first use (rankrl.lazy)."""

from __future__ import annotations

import importlib

import pytest


@pytest.mark.parametrize("package", ["rankrl.report", "rankrl.sweep"])
def test_every_public_name_resolves_and_is_listed(package):
    module = importlib.import_module(package)
    for name in module.__all__:
        value = getattr(module, name)
        assert getattr(value, "__name__", name) == name  # the mapping names the module that defines it
        assert name in vars(module)  # cached after the first access
        assert name in dir(module)


def test_an_unknown_name_is_an_attribute_error_naming_it():
    import rankrl.sweep

    with pytest.raises(AttributeError, match=r"module 'rankrl.sweep' has no attribute 'run_sweeps'"):
        rankrl.sweep.run_sweeps  # noqa: B018
    assert not hasattr(rankrl.sweep, "run_sweeps")


def test_submodules_still_import_through_the_package():
    from rankrl.report import plots
    from rankrl.sweep import execute

    assert plots.__name__ == "rankrl.report.plots" and execute.__name__ == "rankrl.sweep.execute"
