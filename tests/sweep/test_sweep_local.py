"""Local backend mechanics with a fake ``rankrl train``: parallelism, retry + resume, failures, idempotence."""

from __future__ import annotations

import csv
import io
import os

import pytest
from rich.console import Console
from sweep_fakes import FAKE_TRAIN, attempts, fake_command, summary, tiny_sweep

from rankrl.cli import main
from rankrl.sweep import execute, run_sweep


@pytest.fixture
def script(tmp_path):
    path = tmp_path / "fake_train.py"
    path.write_text(FAKE_TRAIN)
    return path


def quiet() -> Console:
    return Console(file=io.StringIO(), width=200)


def test_retry_resumes_failures_are_listed_and_a_rerun_skips_finished_runs(tmp_path, script):
    spec = tiny_sweep(seeds=(0, 1))  # seed 1: always fails; BT-Pairwise seed 0: crashes once
    out = tmp_path / "sweep"
    console = quiet()
    outcomes = {o.run_id: o for o in run_sweep(spec, out, backend="local", workers=2,
                                               command=fake_command(script), console=console)}
    pl, pair = outcomes["cartpole/pl-k3-m2/seed0"], outcomes["cartpole/bt-pairwise-m2/seed0"]
    assert (pl.status, pl.attempts, pl.resumed) == ("finished", 1, False)
    assert (pair.status, pair.attempts, pair.resumed) == ("finished", 2, True)
    assert attempts(out / pair.run_id) == [False, True]  # the retry resumed from the checkpoint
    assert summary(out / pair.run_id)["resumed"] is True
    for run_id in ("cartpole/pl-k3-m2/seed1", "cartpole/bt-pairwise-m2/seed1"):
        failed = outcomes[run_id]
        assert failed.status == "failed" and failed.attempts == 2  # max_retries = 1
        assert "exit code 3" in failed.error and "boom" in failed.error
    text = console.file.getvalue()
    assert "2 finished, 0 skipped (already finished), 2 failed" in text
    assert "cartpole/pl-k3-m2/seed1" in text.split("failed runs")[1]
    # no terminal here, so each start is a line too, pointing at the run's log
    assert f"started  cartpole/pl-k3-m2/seed0; its progress: {out / pl.run_id / 'sweep.log'}" in text
    assert "started  cartpole/bt-pairwise-m2/seed0 (attempt 2)" in text
    with (out / "sweep_status.csv").open() as f:
        status = {row["run_id"]: row["status"] for row in csv.DictReader(f)}
    assert status == {o: outcomes[o].status for o in outcomes}
    assert "attempt 2" in (out / pair.run_id / "sweep.log").read_text()

    again = {o.run_id: o for o in run_sweep(spec, out, backend="local", workers=2,
                                            command=fake_command(script), console=quiet())}
    assert again["cartpole/pl-k3-m2/seed0"].status == "skipped"
    assert attempts(out / "cartpole/pl-k3-m2/seed0") == [False]  # not run again
    assert again["cartpole/pl-k3-m2/seed1"].status == "failed"  # unfinished runs are tried again
    assert len(attempts(out / "cartpole/pl-k3-m2/seed1")) == 4


def test_workers_run_at_the_same_time(tmp_path, script):
    spec = tiny_sweep(seeds=(0,), methods=[{"method": "pl", "k": [3, 4]}])
    out = tmp_path / "sweep"
    outcomes = run_sweep(spec, out, backend="local", workers=2, command=fake_command(script, sleep=1.5),
                         console=quiet())
    assert [o.status for o in outcomes] == ["finished", "finished"]
    starts = [float((out / o.run_id / "attempts.txt").read_text().split()[1]) for o in outcomes]
    ends = [summary(out / o.run_id)["end"] for o in outcomes]
    assert max(starts) < min(ends)  # the second started before the first ended


def test_on_a_terminal_the_bar_stands_for_the_start_lines(tmp_path, script):
    spec = tiny_sweep(seeds=(0,), methods=[{"method": "pl", "k": [3]}])
    console = Console(file=io.StringIO(), width=200, force_terminal=True, color_system=None)
    run_sweep(spec, tmp_path / "sweep", backend="local", workers=1, command=fake_command(script), console=console)
    text = console.file.getvalue()
    assert "finished cartpole/pl-k3-m2/seed0" in text and "started" not in text


def test_cli_exit_code_is_non_zero_when_a_run_fails(tmp_path, script, monkeypatch, capsys):
    sweep_file = tmp_path / "s.yaml"
    sweep_file.write_text(
        "preset: quickstart\noverrides: {teacher.kind: sim}\nmax_retries: 0\n"
        "grid: {tasks: [cartpole], seeds: [0, 1], m: 2, methods: [{method: pl, k: 3}]}\n")
    monkeypatch.setattr(execute, "train_command", fake_command(script))
    out = tmp_path / "out"
    assert main(["sweep", str(sweep_file), "--backend", "local", "--workers", "2", "--out", str(out)]) == 1
    assert "failed runs" in capsys.readouterr().err
    (out / "cartpole/pl-k3-m2/seed1/summary.json").write_text('{"status": "finished"}')  # "fix" the failing run
    assert main(["sweep", str(sweep_file), "--out", str(out)]) == 0
    assert main(["sweep", str(sweep_file), "--out", str(out), "--workers", "0"]) == 2
    assert main(["sweep", str(sweep_file), "--out", str(out), "--steps", "2000"]) == 2  # changed config: refused
    assert "loop.total_steps" in capsys.readouterr().err


def test_a_run_another_process_trains_is_left_to_it(tmp_path, script):
    from rankrl.rundir import RunLock

    spec = tiny_sweep(seeds=(0,), methods=[{"method": "pl", "k": [3, 4]}])
    out = tmp_path / "sweep"
    busy = spec.runs[0]
    busy.run_dir(out).mkdir(parents=True)
    console = quiet()
    with RunLock(busy.run_dir(out)):  # as another sweep over the same --out would hold it
        outcomes = {o.run_id: o for o in run_sweep(spec, out, backend="local", workers=2,
                                                   command=fake_command(script), console=console)}
    assert outcomes[busy.run_id].status == "running"
    assert not (busy.run_dir(out) / "attempts.txt").exists()  # never started here
    assert outcomes[spec.runs[1].run_id].status == "finished"
    text = console.file.getvalue()
    assert f"1 runs are training in another process, left to it: {busy.run_id} (pid {os.getpid()})" in text
    assert "1 finished, 0 skipped (already finished), 1 left to another process training them, 0 failed" in text
