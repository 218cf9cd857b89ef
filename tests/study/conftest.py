"""The study tests share one frame-pool cache: the first test renders the tiny pool, the others load it."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("study-cache")
