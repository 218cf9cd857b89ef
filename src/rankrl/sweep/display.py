"""Progress display and end-of-sweep summary (rich)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from rankrl.progress import draws_live
from rankrl.sweep.execute import RunOutcome


class SweepProgress:
    """A progress bar over the runs of a sweep, with one line per run that ends.

    Without a terminal (a sweep under ``nohup``) the bar never draws, so each run that
    starts gets a line too, naming the log its progress lines go to.
    """

    def __init__(self, total: int, label: str, console: Optional[Console] = None):
        self.console = console or Console(stderr=True)
        self.progress = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("running {task.fields[running]}  failed {task.fields[failed]}"),
            TimeElapsedColumn(),
            console=self.console,
        )
        self.task = self.progress.add_task(label, total=total, running=0, failed=0)
        self.failed = 0

    def __enter__(self) -> "SweepProgress":
        self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()

    def running(self, count: int) -> None:
        self.progress.update(self.task, running=count)

    def note(self, text: str) -> None:
        self.progress.console.print(text)

    def started(self, run_id: str, log: Optional[Path] = None, attempt: int = 1, verb: str = "started") -> None:
        """Say that a run started (only without a terminal, where the bar shows nothing).

        ``log``: where the run's own progress lines go (the local backend's ``sweep.log``).

        Args:
            run_id: the run.
            log: where the run's own progress lines go (the local backend's ``sweep.log``).
            attempt: which attempt this is (1 for the first).
            verb: what happened (``started``, ``submitted``).
        """
        if draws_live(self.console):
            return
        again = f" (attempt {attempt})" if attempt > 1 else ""
        where = f"; its progress: {log}" if log is not None else ""
        self.progress.console.print(f"{verb}  {run_id}{again}{where}", soft_wrap=True)  # one line, for grep

    def done(self, outcome: RunOutcome) -> None:
        if outcome.status == "failed":
            self.failed += 1
            self.note(f"[red]failed[/red]   {outcome.run_id} (attempt {outcome.attempts}): {outcome.error}")
        elif outcome.status == "finished":
            how = " (resumed)" if outcome.resumed else ""
            self.note(f"[green]finished[/green] {outcome.run_id} in {outcome.seconds:.1f} s{how}")
        self.progress.update(self.task, advance=1, failed=self.failed)


def print_summary(outcomes: list[RunOutcome], console: Optional[Console] = None) -> None:
    """Counts per status, then every failed run with its error."""
    console = console or Console(stderr=True)
    counts = {s: sum(o.status == s for o in outcomes) for s in ("finished", "skipped", "running", "failed")}
    elsewhere = f"{counts['running']} left to another process training them, " if counts["running"] else ""
    console.print(
        f"sweep: {counts['finished']} finished, {counts['skipped']} skipped (already finished), "
        f"{elsewhere}{counts['failed']} failed"
    )
    failed = [o for o in outcomes if o.status == "failed"]
    if failed:
        table = Table(title="failed runs", show_lines=False)
        table.add_column("run")
        table.add_column("attempts", justify="right")
        table.add_column("error")
        for o in failed:
            table.add_row(o.run_id, str(o.attempts), o.error or "")
        console.print(table)
