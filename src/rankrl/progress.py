"""Live progress bars and the end-of-run summary.

Training shows step, iteration, latest success rate, teacher calls and cost and, while a
teacher keeps the loop waiting, a status line under the bar (where to give the labels).
When the output is not a terminal (``nohup``, a sweep's ``sweep.log``) a live bar would
print nothing until the run ends, so training prints plain progress lines instead."""

from __future__ import annotations

import datetime
import time
from typing import Any, Callable, Iterable, Optional

from rich.console import Console, RenderableType
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.text import Text


def draws_live(console: Console) -> bool:
    """Whether ``console`` can show a live display (a terminal or Jupyter); elsewhere rich draws nothing until the end."""
    return console.is_terminal or console.is_jupyter


class _ProgressWithStatus(Progress):
    """A rich Progress that shows one status line under its bars (none while ``status`` is None)."""

    status: Optional[str] = None

    def get_renderables(self) -> Iterable[RenderableType]:
        yield from super().get_renderables()
        if self.status:
            yield Text(self.status, style="bold yellow")


def progress_bar(label: str, console: Console) -> _ProgressWithStatus:
    """A rich bar with rankrl's columns: ``label``, the bar, done/total, a free ``info`` field, elapsed and remaining time.

    Add tasks with an ``info`` field: ``bar.add_task(label, total=n, info="")``.  Setting
    ``bar.status`` shows a line under the bars.
    """
    return _ProgressWithStatus(
        TextColumn(f"[bold]{label}[/]"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    )


class TrainProgress:
    """Context manager around a rich progress bar; a no-op when disabled (tests, ``--no-progress``).

    On a terminal it is a live bar.  Otherwise it prints one line when training starts,
    one per new evaluation, one at the end, and one every ``heartbeat_s`` seconds without
    an evaluation, so that ``tail -f`` on a log shows how far a long run has got.
    """

    def __init__(
        self,
        iterations: int,
        total_steps: int,
        enabled: bool = True,
        console: Optional[Console] = None,
        *,
        heartbeat_s: float = 600.0,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.enabled = enabled
        self.iterations = iterations
        self.total_steps = total_steps
        self.console = console or Console(stderr=True)
        self.live = enabled and draws_live(self.console)
        self.heartbeat_s = heartbeat_s
        self._clock = clock
        self._progress: Optional[_ProgressWithStatus] = None
        self._task = None
        self._status: Optional[str] = None
        self._started: Optional[tuple[float, int]] = None  # (time, iteration) of the first update
        self._last_line_at = 0.0
        self._last_eval: Any = None

    def __enter__(self) -> "TrainProgress":
        if self.live:
            self._progress = progress_bar("train", self.console)
            self._progress.__enter__()
            self._task = self._progress.add_task("train", total=self.iterations, info="")
        return self

    def update(self, iteration: int, env_step: int, last_eval: Any, teacher: dict[str, float]) -> None:
        if not self.enabled:
            return
        parts = [f"step {env_step:,}/{self.total_steps:,}"]
        if last_eval is not None:
            parts.append(f"success {last_eval.success_rate:.0%}")
        if teacher:
            parts.append(f"teacher {int(teacher.get('requests', 0))} calls ${teacher.get('cost', 0.0):.2f}")
        if self._progress is not None:
            self._progress.update(self._task, completed=iteration, info=" | ".join(parts))
            return
        now = self._clock()
        first = self._started is None
        if first:
            self._started = (now, iteration)
        new_eval = last_eval is not None and last_eval is not self._last_eval
        self._last_eval = last_eval
        done = iteration >= self.iterations
        if not (first or new_eval or done or now - self._last_line_at >= self.heartbeat_s):
            return
        self._last_line_at = now
        if new_eval:
            parts[1] += f" ({last_eval.success_rate_final:.0%} at the end)"
        self.console.print(f"train: iteration {iteration}/{self.iterations}, " + " | ".join(parts) + self._times(now, iteration),
                           soft_wrap=True, highlight=False, markup=False)

    def _times(self, now: float, iteration: int) -> str:
        assert self._started is not None
        start, from_iteration = self._started
        elapsed = now - start
        text = f" | {_clock_text(elapsed)} elapsed"
        done_here = iteration - from_iteration
        if done_here > 0 and iteration < self.iterations:
            text += f", about {_clock_text(elapsed / done_here * (self.iterations - iteration))} left"
        return text

    def note(self, message: str) -> None:
        self.console.print(f"[yellow]{message}[/]")

    def status(self, message: Optional[str]) -> None:
        """Show ``message`` under the bar until the next call (None clears it).

        Teachers call this from their threads while the loop waits on them (see
        :meth:`rankrl.teachers.base.Teacher.on_status`).  Without a live bar the first
        message of each wait is printed once, so that the wait is never silent.

        Args:
            message: one line, e.g. "waiting for labels at http://127.0.0.1:8123/?token=...", or None.
        """
        starts = self._status is None and message is not None
        self._status = message
        if self._progress is not None:
            self._progress.status = message
            self._progress.refresh()
        elif starts:
            self.console.print(Text(message, style="yellow"), soft_wrap=True)

    def __exit__(self, *exc: Any) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)
            self._progress = None


def _clock_text(seconds: float) -> str:
    """E.g. 0:12:05 (hours:minutes:seconds, as rich's bar shows times)."""
    return str(datetime.timedelta(seconds=round(seconds)))


_BLOCKS = "▁▂▃▄▅▆▇█"


def sparkline(values: list[float], lo: float = 0.0, hi: float = 1.0) -> str:
    """Unicode bars for values in [lo, hi].

    Args:
        values: the values to draw.
        lo: the value of the lowest bar.
        hi: the value of the highest bar.
    """
    span = (hi - lo) or 1.0
    top = len(_BLOCKS) - 1
    return "".join(_BLOCKS[min(top, max(0, round((v - lo) / span * top)))] for v in values)


def training_success_text(summary: dict[str, Any]) -> str:
    """E.g. "72 of 182 succeeded, the first at 26,500 steps, every one from 76,000".

    When the streak that ends training is the last trajectory alone (it starts at the
    summary's ``env_steps``), that is said as "and the last one".
    """
    n, succeeded = summary["training_trajectories"], summary.get("training_successes", 0)
    text = f"{succeeded} of {n} succeeded"
    first = summary.get("first_training_success_step")
    if first is not None:
        text += f", the first at {int(first):,} steps"
    streak = summary.get("training_success_streak_from_step")
    last = summary.get("env_steps")
    if streak is not None and last is not None and streak >= last:
        text += ", and the last one" if succeeded > 1 else ""
    elif streak is not None:
        text += f", every one from {int(streak):,}"
    return text


def print_run_summary(run_dir: Any, summary: dict[str, Any], console: Optional[Console] = None) -> None:
    """The end-of-run report: the success curve, the learned reward's Kendall tau, teacher use and timings.

    Args:
        run_dir: the run directory (its eval.csv is read).
        summary: the run's summary.
        console: where to print (default: a new console).
    """
    from rich.table import Table

    from rankrl.runlog import read_eval

    console = console or Console()
    rows = read_eval(run_dir)
    table = Table(title=f"evaluation ({summary.get('task')}, {summary.get('method')})")
    for col in ("env step", "success", "success at end", "return", "final progress"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(
            f"{int(r['env_step']):,}",
            f"{r['success_rate']:.0%}",
            f"{r['success_rate_final']:.0%}",
            f"{r['mean_return']:.1f}",
            f"{r['mean_final_progress']:.2f}",
        )
    console.print(table)
    if rows:
        console.print(f"success curve  {sparkline([r['success_rate'] for r in rows])}  (0-100%, one bar per evaluation)")
    trajectories = summary.get("training_trajectories")
    if trajectories:
        console.print(f"training trajectories after warm-up: {training_success_text(summary)}")
    tau = summary.get("reward_kendall_tau")
    if tau is not None and tau == tau:  # NaN: every held-out frame has the same progress
        console.print(f"learned reward vs ground-truth progress: Kendall tau = {tau:.3f} (held-out buffer frames)")
    elif summary.get("labels"):
        console.print("learned reward vs ground-truth progress: Kendall tau undefined (held-out frames all show the same progress)")
    if summary.get("teacher_requests"):
        audit = summary.get("label_kendall_tau")
        audit_txt = f", label agreement tau = {audit:.3f}" if audit is not None else ""
        console.print(
            f"teacher: {summary['teacher_requests']} requests, {summary['input_tokens']:,} input tokens, "
            f"${summary['estimated_cost']:.2f}, {summary['discarded_queries']} discarded{audit_txt}"
        )
    if summary.get("iterations_without_labels"):
        console.print(
            f"[yellow]{summary['iterations_without_labels']} of {summary['feedback_iterations']} feedback iterations "
            "stored no label[/]"
        )
    walls = summary.get("wall_seconds", {})
    if walls:
        console.print("wall time per phase: " + ", ".join(f"{k} {v:.1f}s" for k, v in walls.items() if v))
    console.print(f"run directory: {run_dir}")
