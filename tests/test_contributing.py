"""docs/contributing.md's four examples, applied as written to a copy of the package, then its check run.

Each example block names where it goes on its first line: ``# new file PATH``,
``# before TABLE in PATH`` (code placed above the table's definition) or
``# add to TABLE in PATH`` (an entry placed at the table's end).  The test counts the files
the guide touches, so that "one entry plus its code" stays true.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "contributing.md"
HEADER = re.compile(r"^# (?:new file (?P<new>\S+)|before (?P<before>\w+) in (?P<bpath>\S+)|add to (?P<table>\w+) in (?P<tpath>\S+)|(?P<check>check))$")


def guide_blocks() -> list[tuple[re.Match, str]]:
    blocks = re.findall(r"```python\n(.*?)```", GUIDE.read_text(), flags=re.S)
    out = []
    for block in blocks:
        first, _, body = block.partition("\n")
        match = HEADER.match(first)
        assert match, f"docs/contributing.md: a python block must start with where it goes, not {first!r}"
        out.append((match, body))
    return out


def table_start(text: str, table: str) -> int:
    match = re.search(rf"^{table}\b.*= \{{\n", text, flags=re.M)
    assert match, f"no table {table}"
    return match.start()


def apply(blocks, package_root: Path) -> str:
    """Apply the guide's blocks under ``package_root`` (which holds src/); returns the check's code."""
    check = None
    for match, body in blocks:
        if match["check"]:
            check = body
            continue
        path = match["new"] or match["bpath"] or match["tpath"]
        target = package_root / path
        if match["new"]:
            assert not target.exists(), f"{path} exists already"
            target.write_text(body)
            continue
        text = target.read_text()
        if match["before"]:
            at = table_start(text, match["before"])
            text = text[:at] + body + "\n\n" + text[at:]
        else:
            start = table_start(text, match["table"])
            end = text.index("\n}\n", start) + 1
            text = text[:end] + body + text[end:]
        target.write_text(text)
    assert check is not None, "docs/contributing.md has no check block"
    return check


def test_the_guides_examples_work_as_written(tmp_path):
    blocks = guide_blocks()
    copy = tmp_path / "checkout"
    shutil.copytree(ROOT / "src", copy / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    check = apply(blocks, copy)
    result = subprocess.run(
        [sys.executable, "-c", check], cwd=tmp_path, capture_output=True, text=True, timeout=600,
        env={**os.environ, "PYTHONPATH": str(copy / "src"), "MUJOCO_GL": "egl"},
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]


def test_each_extension_touches_at_most_two_files():
    files: dict[str, set[str]] = {}
    section = None
    for line in GUIDE.read_text().splitlines():
        if line.startswith("## "):
            section = line[3:]
        match = HEADER.match(line)
        if match and not match["check"]:
            files.setdefault(section, set()).add(match["new"] or match["bpath"] or match["tpath"])
    assert files == {
        "A teacher": {"src/rankrl/teachers/shown_order.py", "src/rankrl/teachers/__init__.py"},
        "A reward loss": {"src/rankrl/reward/losses.py", "src/rankrl/methods.py"},
        "A sampling strategy": {"src/rankrl/feedback/sampling.py"},
        "A task": {"src/rankrl/envs/tasks.py", "src/rankrl/teachers/prompts.py"},
    }
