"""The run directory: config.json, metrics.jsonl, eval.csv, summary.json, TensorBoard, W&B.

On resume the logs are cut back to the checkpoint's iteration, so a resumed
run's files hold each iteration exactly once.  The cut is written to a
temporary file that replaces the log (``os.replace``), so a kill during it
leaves the old log or the new one, never a short one.  A last line cut short
(a full disk, a power loss) is dropped with a note; so is any other line that
cannot be read.
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import math
import os
from pathlib import Path
from typing import Any, Optional

from rankrl.config import LogConfig

EVAL_COLUMNS = [
    "env_step",
    "iteration",
    "success_rate",
    "success_rate_final",
    "mean_return",
    "mean_final_progress",
    "episodes",
]


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy / torch scalars
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def flatten(metrics: dict[str, Any], prefix: str = "") -> dict[str, float]:
    """Numeric leaves of a nested dict as ``{"a/b": value}`` (for TensorBoard and W&B)."""
    out: dict[str, float] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, f"{name}/"))
        elif isinstance(value, (int, float)) and not isinstance(value, bool) and value is not None:
            out[name] = float(value)
    return out


def write_json_atomic(path: Path, data: Any) -> None:
    write_text_atomic(path, json.dumps(_jsonable(data), indent=2) + "\n")


def write_text_atomic(path: Path, text: str) -> None:
    """Replace ``path`` by ``text``: written beside it, synced, then renamed over it."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    try:
        with open(tmp, "w", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _metrics_lines(text: str) -> tuple[list[tuple[str, dict[str, Any]]], list[int]]:
    """``metrics.jsonl``'s lines with their JSON objects, and the numbers (from 1) of the lines that hold none."""
    lines, bad = [], []
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            value = json.loads(line)
        except ValueError:
            value = None
        if isinstance(value, dict) and isinstance(value.get("iteration"), int):
            lines.append((line, value))
        else:
            bad.append(number)
    return lines, bad


def _eval_rows(path: Path) -> tuple[list[dict[str, str]], list[int]]:
    """The complete rows of ``eval.csv`` (a number in every column), and the numbers of the lines that are not."""
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        rows, bad = [], []
        for row in reader:
            if _is_number_row(row):
                rows.append(row)
            else:
                bad.append(reader.line_num)
    return rows, bad


def _is_number_row(row: dict[Any, Any]) -> bool:
    if None in row or any(row.get(name) is None for name in EVAL_COLUMNS):  # too many or too few fields
        return False
    try:
        return float(row["iteration"]).is_integer() and all(math.isfinite(float(v)) for v in row.values())
    except ValueError:
        return False


def _dropped(name: str, bad: list[int], total: int) -> str:
    where = f"its last line ({bad[0]})" if bad == [total] else "lines " + ", ".join(map(str, bad))
    return f"{name}: dropped {where}, which could not be read (a write cut short)"


class RunLog:
    """Writes everything a run records; safe to reopen on resume."""

    def __init__(self, run_dir: Path, config: LogConfig, full_config: dict[str, Any], resume_iteration: Optional[int] = None):
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.config = config
        self.metrics_path = self.run_dir / "metrics.jsonl"
        self.eval_path = self.run_dir / "eval.csv"
        self.notes: list[str] = []
        """What the resume's cut found wrong with the logs, one line each (the trainer prints them)."""
        write_json_atomic(self.run_dir / "config.json", full_config)
        if resume_iteration is None:
            for path in (self.metrics_path, self.eval_path, self.run_dir / "summary.json"):
                path.unlink(missing_ok=True)
        else:
            self._truncate(resume_iteration)
        if not self.eval_path.exists():
            with self.eval_path.open("w", newline="") as f:
                csv.writer(f).writerow(EVAL_COLUMNS)
        self._tb = None
        if config.tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(str(self.run_dir / "tb"), purge_step=None)
        self._wandb = None
        if config.wandb:
            try:
                import wandb
            except ImportError as err:
                from rankrl.errors import ConfigError

                raise ConfigError("log.wandb", True, "the wandb package: pip install 'rankrl[wandb]'") from err

            self._wandb = wandb.init(project=config.wandb_project, dir=str(self.run_dir), config=full_config, resume="allow")

    def _truncate(self, iteration: int) -> None:
        """Drop log lines written after the checkpoint at ``iteration`` (they will be written again)."""
        if self.metrics_path.exists():
            content = self.metrics_path.read_text(errors="replace")
            lines, bad = _metrics_lines(content)
            if bad:
                self.notes.append(_dropped("metrics.jsonl", bad, len(content.splitlines())))
            kept = [(raw, line) for raw, line in lines if line["iteration"] < iteration]
            missing = sorted(set(range(iteration)) - {line["iteration"] for _, line in kept})
            if missing:
                self.notes.append(
                    f"metrics.jsonl lacks the lines of {len(missing)} of the {iteration} iterations before the "
                    f"checkpoint (first missing: {missing[0]}); the summary's training counts will miss them"
                )
            write_text_atomic(self.metrics_path, "".join(raw + "\n" for raw, _ in kept))
        if self.eval_path.exists():
            rows, bad = _eval_rows(self.eval_path)
            if bad:
                with self.eval_path.open(newline="") as f:
                    total = sum(1 for _ in csv.reader(f))
                self.notes.append(_dropped("eval.csv", bad, total))
            out = io.StringIO()
            writer = csv.DictWriter(out, fieldnames=EVAL_COLUMNS, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(r for r in rows if int(float(r["iteration"])) < iteration)
            write_text_atomic(self.eval_path, out.getvalue())
        (self.run_dir / "summary.json").unlink(missing_ok=True)

    def log_iteration(self, metrics: dict[str, Any]) -> None:
        with self.metrics_path.open("a") as f:
            f.write(json.dumps(_jsonable(metrics)) + "\n")
        step = int(metrics.get("env_step", 0))
        scalars = flatten(metrics)
        if self._tb is not None:
            for name, value in scalars.items():
                self._tb.add_scalar(name, value, step)
        if self._wandb is not None:
            self._wandb.log(scalars, step=step)

    def log_eval(self, row: dict[str, Any]) -> None:
        with self.eval_path.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=EVAL_COLUMNS, extrasaction="ignore").writerow(_jsonable(row))
        if self._tb is not None:
            for name in ("success_rate", "success_rate_final", "mean_return", "mean_final_progress"):
                self._tb.add_scalar(f"eval/{name}", float(row[name]), int(row["env_step"]))

    def write_summary(self, summary: dict[str, Any]) -> None:
        write_json_atomic(self.run_dir / "summary.json", summary)
        if self._wandb is not None:
            self._wandb.summary.update(flatten(summary))

    def flush(self) -> None:
        if self._tb is not None:
            self._tb.flush()

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()
            self._tb = None
        if self._wandb is not None:
            self._wandb.finish()
            self._wandb = None


PUBLISHED_METRICS = "metrics.jsonl.gz"
"""A published run's ``metrics.jsonl``, gzip-compressed (scripts/publish_results.py writes it)."""


def read_metrics(run_dir: Path) -> list[dict[str, Any]]:
    """The run's ``metrics.jsonl`` (or a published run's ``metrics.jsonl.gz``), one dict per
    iteration ([] when there is none yet).

    A line that cannot be read (the last one of a run killed while writing it) is left out.
    """
    path = Path(run_dir) / "metrics.jsonl"
    if path.exists():
        text = path.read_text(errors="replace")
    elif (path.parent / PUBLISHED_METRICS).exists():
        text = gzip.decompress((path.parent / PUBLISHED_METRICS).read_bytes()).decode()
    else:
        return []
    return [line for _, line in _metrics_lines(text)[0]]


def training_successes(lines: list[dict[str, Any]]) -> dict[str, Optional[float]]:
    """How the policy's own trajectories went after warm-up, from ``metrics.jsonl`` lines.

    A trajectory is one iteration's collection (an episode on Meta-World; on
    CartPole it succeeds when any episode in it does).  Steps are the env step at
    the trajectory's end.  ``training_success_streak_from_step`` is where the
    unbroken run of successes that ends the training began (None when the last
    trajectory failed): "every trajectory succeeded from then on".
    """
    trained = [line for line in lines if line.get("phase") != "warmup" and "episode_success" in line]
    succeeded = [line for line in trained if line["episode_success"] > 0]
    streak_from = None
    for line in reversed(trained):
        if line["episode_success"] <= 0:
            break
        streak_from = line["env_step"]
    return {
        "training_trajectories": len(trained),
        "training_successes": len(succeeded),
        "first_training_success_step": succeeded[0]["env_step"] if succeeded else None,
        "training_success_streak_from_step": streak_from,
    }


def feedback_without_labels(lines: list[dict[str, Any]]) -> dict[str, int]:
    """How many feedback iterations asked the teacher, and how many of them stored no label, from
    ``metrics.jsonl`` lines (iterations after the spend cap, which ask nothing, count in neither)."""
    asked = [line["feedback"] for line in lines if line.get("feedback", {}).get("queries", 0) > 0]
    return {
        "feedback_iterations": len(asked),
        "iterations_without_labels": sum(fb.get("labels_stored", 0) == 0 for fb in asked),
    }


def read_eval(run_dir: Path) -> list[dict[str, float]]:
    """The rows of the run's ``eval.csv`` as numbers; a row cut short is left out."""
    rows, _ = _eval_rows(Path(run_dir) / "eval.csv")
    return [{k: float(v) for k, v in row.items()} for row in rows]
