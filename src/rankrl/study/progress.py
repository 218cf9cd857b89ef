"""The study's progress bar: cells done out of the grid's, with the last finished series."""

from __future__ import annotations

from typing import Any, Optional

from rich.console import Console
from rich.progress import Progress

from rankrl.progress import progress_bar


class StudyProgress:
    """Context manager around a rich progress bar over cells; a no-op when disabled.

    Args:
        total: cells in the grid.
        done: cells already in results.csv (the bar starts there).
        enabled: False for tests and logs.
        console: where to draw (default: stderr).
    """

    def __init__(self, total: int, done: int, enabled: bool = True, console: Optional[Console] = None):
        self.total = total
        self.done = done
        self.enabled = enabled
        self.console = console or Console(stderr=True)
        self._progress: Optional[Progress] = None
        self._task: Any = None

    def __enter__(self) -> "StudyProgress":
        if self.enabled:
            self._progress = progress_bar("study", self.console)
            self._progress.__enter__()
            self._task = self._progress.add_task("study", total=self.total, completed=self.done, info="")
        return self

    def advance(self, rows: list[dict[str, Any]]) -> None:
        """Count the finished rows of one series and show which series it was."""
        self.done += len(rows)
        if self._progress is None or not rows:
            return
        r = rows[-1]
        info = f"{r['task']} {r['input']} {r['method']} K={r['k']} {r['teacher']} seed {r['seed']}"
        self._progress.update(self._task, completed=self.done, info=info)

    def __exit__(self, *exc: Any) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)
            self._progress = None
