"""results.csv: one row per cell, appended as cells finish, so an interrupted study continues where it stopped.

Rows are appended and flushed as each series finishes; a row cut off by a
kill (no final newline) is dropped when the file is next opened.  A cell is
done when its key is in the file; a rerun computes only the other cells.
When a study completes, the file is rewritten in the grid's order, so a
study that was interrupted and rerun leaves the same file as one that ran
through.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Any, Iterable, Sequence

import pandas as pd

KEY_COLUMNS = ("task", "input", "method", "k", "teacher", "seed", "queries")
VALUE_COLUMNS = (
    "budget_frames", "frames_shown", "cost_usd", "labels", "ties", "label_accuracy", "epochs",
    "kendall_tau", "pairwise_accuracy", "top1_accuracy",
)
COLUMNS = KEY_COLUMNS + VALUE_COLUMNS
"""results.csv's columns: the cell's key, its budget on each axis, its labels and fit, and the three metrics."""
_INT_KEYS = ("k", "seed", "queries")


def row_key(row: dict[str, Any]) -> tuple:
    """The cell key of a row (ints for k, seed and queries, whether read from the file or freshly computed)."""
    return tuple(int(row[c]) if c in _INT_KEYS else str(row[c]) for c in KEY_COLUMNS)


def _format(value: Any) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


class ResultsFile:
    """The rows of one study directory's results.csv."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._repair()

    def _repair(self) -> None:
        """Drop a trailing partial row (a kill in mid-write) and check the header."""
        if not self.path.exists():
            return
        text = self.path.read_text()
        if text and not text.endswith("\n"):
            text = text[: text.rfind("\n") + 1]
            self.path.write_text(text)
        header = text.split("\n", 1)[0]
        if text and header != ",".join(COLUMNS):
            raise ValueError(f"{self.path} is not a results.csv of this study version (header {header[:80]!r})")

    def rows(self) -> list[dict[str, str]]:
        """Every stored row, as strings, in file order."""
        if not self.path.exists():
            return []
        with self.path.open(newline="") as f:
            return list(csv.DictReader(f))

    def finished_keys(self) -> set[tuple]:
        """Keys of the cells already in the file."""
        return {row_key(r) for r in self.rows()}

    def append(self, rows: Iterable[dict[str, Any]]) -> None:
        """Append rows (writing the header first when the file is new) and flush them to disk."""
        new = not self.path.exists() or self.path.stat().st_size == 0
        with self.path.open("a", newline="") as f:
            writer = csv.writer(f, lineterminator="\n")
            if new:
                writer.writerow(COLUMNS)
            for row in rows:
                writer.writerow([_format(row[c]) for c in COLUMNS])
            f.flush()
            os.fsync(f.fileno())

    def sort(self, order: Sequence[tuple]) -> None:
        """Rewrite the file atomically with its rows in the order of the keys ``order`` (others after, in file order)."""
        rows = self.rows()
        rank = {key: i for i, key in enumerate(order)}
        rows.sort(key=lambda r: rank.get(row_key(r), len(rank)))
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(buffer.getvalue())
        os.replace(tmp, self.path)


def read_results(path: str | Path) -> pd.DataFrame:
    """results.csv as a DataFrame (numbers as numbers; ``budget_frames`` NaN for query-matched cells)."""
    return pd.read_csv(path)
