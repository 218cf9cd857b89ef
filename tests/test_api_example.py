"""docs/api.md's example runs as written: its python code blocks, executed in order."""

from __future__ import annotations

import re
from pathlib import Path


API_DOC = Path(__file__).resolve().parents[1] / "docs" / "api.md"


def python_blocks(markdown: str) -> list[str]:
    """The bodies of the ```python fenced blocks of ``markdown``, in order."""
    return re.findall(r"^```python\n(.*?)^```$", markdown, flags=re.S | re.M)


def test_python_blocks_are_found():
    text = "intro\n```python\nx = 1\n```\n\n```bash\nls\n```\n```python\ny = x + 1\n```\n"
    assert python_blocks(text) == ["x = 1\n", "y = x + 1\n"]


def test_the_api_example_runs(tmp_path, monkeypatch, capsys):
    blocks = python_blocks(API_DOC.read_text())
    assert blocks, "docs/api.md has no python block"
    monkeypatch.chdir(tmp_path)  # anything the example writes outside its temporary run directory lands here
    namespace: dict = {"__name__": "__api_example__"}
    exec(compile("\n".join(blocks), str(API_DOC), "exec"), namespace)
    out = capsys.readouterr().out
    assert re.search(r"^\d+ rankings of \d+ frames$", out, flags=re.M)
    assert re.search(r"^val accuracy [\d.]+, Kendall tau -?[\d.]+$", out, flags=re.M)
    assert "after 300 steps" in out
    # the example did what it says: labels, a fitted reward, a finished run
    assert len(namespace["dataset"]) == 30 and namespace["model"].fits == 1
    assert namespace["summary"]["env_steps"] == 300 and namespace["summary"]["teacher_requests"] > 0
    assert namespace["kendall_tau"](namespace["rewards"], namespace["progress"]) > 0.3
