"""Importing rankrl shortens OpenMP's spin-wait unless the user chose a wait policy (docs/sac.md, "Threads")."""

from __future__ import annotations

import os
import subprocess
import sys


def _spincount_after_import(env: dict[str, str]) -> str:
    code = "import os, rankrl; print(os.environ.get('GOMP_SPINCOUNT', '-'))"
    clean = {k: v for k, v in os.environ.items() if k not in ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY")}
    out = subprocess.run([sys.executable, "-c", code], env={**clean, **env}, capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_import_sets_a_short_spin_and_a_users_setting_wins():
    assert _spincount_after_import({}) == "1000"
    assert _spincount_after_import({"GOMP_SPINCOUNT": "300000"}) == "300000"
    assert _spincount_after_import({"OMP_WAIT_POLICY": "ACTIVE"}) == "-"
