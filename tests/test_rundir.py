"""Run directories are never lost: the real CLI in a subprocess, its exit status, its message, and
every earlier file byte for byte."""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from disk_faults import fault_state_writes
from loop_configs import SMALL_RUN, tiny_config
from rankrl.checkpoint import STATE_FILE, checkpoints, resume_point
from rankrl.cli import main
from rankrl.loop import Trainer
from rankrl.rundir import RunDirError, RunLock, describe_run, prepare_fresh
from rankrl.validation import validate


def rankrl(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run(
        [sys.executable, "-m", "rankrl", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )


def snapshot(directory: Path) -> dict[str, str]:
    """SHA-256 of every file under ``directory`` (the lock file aside)."""
    return {
        str(p.relative_to(directory)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(directory.rglob("*"))
        if p.is_file() and p.name != ".lock"
    }


@pytest.fixture
def run_copy(finished_tiny_run, tmp_path) -> tuple[Path, Path]:
    run, config_file = finished_tiny_run
    shutil.copytree(run, tmp_path / "run")
    return tmp_path / "run", config_file


def test_train_never_overwrites_a_finished_run(run_copy, tmp_path):
    run, config_file = run_copy
    before = snapshot(run)
    result = rankrl("train", "--config", str(config_file), "--out", "run", "--steps", "200", cwd=tmp_path)
    assert result.returncode == 2
    message = result.stderr.strip()
    assert len(message.splitlines()) == 1 and "Traceback" not in result.stderr
    assert "run: holds a finished run (reach-v3, pl K=3 M=2, seed 0, 400 steps: finished at 400 steps" in message
    assert "--overwrite" in message and "another --out" in message
    assert snapshot(run) == before


def test_overwrite_moves_the_old_run_aside_intact(run_copy, tmp_path):
    run, config_file = run_copy
    before = snapshot(run)
    result = rankrl("train", "--config", str(config_file), "--out", "run", "--steps", "200", "--overwrite", "--no-progress", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    (aside,) = tmp_path.glob("run.old-*")
    assert snapshot(aside) == before
    assert '"env_steps": 200' in (run / "summary.json").read_text()


def test_resuming_a_finished_run_changes_nothing(run_copy, tmp_path):
    run, _ = run_copy
    before = snapshot(run)
    result = rankrl("train", "--resume", "run", cwd=tmp_path)
    assert result.returncode == 0
    assert "already finished" in result.stdout and "nothing to do" in result.stdout
    assert snapshot(run) == before


@pytest.fixture
def stopped(tmp_path) -> Path:
    """An unfinished run with checkpoints after iterations 1, 2 and 3 (the two newest kept)."""
    cfg = tiny_config(**SMALL_RUN)
    trainer = Trainer(cfg, tmp_path / "run")
    try:
        for _ in range(3):
            trainer.step_iteration()
    finally:
        trainer.close()
    return tmp_path / "run"


def test_resume_with_contradicting_settings_is_refused_naming_the_fields(stopped, tmp_path):
    before = snapshot(stopped)
    result = rankrl("train", "--resume", "run", "--steps", "800", "--k", "4", cwd=tmp_path)
    assert result.returncode == 2
    assert "contradict its config.json" in result.stderr
    assert "loop.k: 3 -> 4" in result.stderr and "loop.total_steps: 400 -> 800" in result.stderr
    assert snapshot(stopped) == before


def test_resume_with_agreeing_options_continues(stopped, tmp_path):
    result = rankrl("train", "--resume", "run", "--steps", "400", "--no-progress", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert '"status": "finished"' in (stopped / "summary.json").read_text()


def test_a_fresh_train_on_a_stopped_run_points_at_resume(stopped, tmp_path):
    before = snapshot(stopped)
    cfg_file = tmp_path / "tiny.json"
    tiny_config(**SMALL_RUN).save(cfg_file)
    result = rankrl("train", "--config", str(cfg_file), "--out", "run", cwd=tmp_path)
    assert result.returncode == 2
    assert "holds an unfinished run" in result.stderr and "rankrl train --resume run" in result.stderr
    # the refused process itself holds the lock while it checks: it is not the one "training now"
    assert "400 steps: stopped, resumable from its checkpoint after iteration 3)" in result.stderr
    assert "being trained now" not in result.stderr
    assert snapshot(stopped) == before


def test_a_fresh_train_on_a_run_whose_checkpoints_are_all_damaged_is_refused(stopped):
    from rankrl.loop import train

    for ckpt in checkpoints(stopped):
        state = ckpt / STATE_FILE
        state.write_bytes(state.read_bytes()[:1000])
    before = snapshot(stopped)
    with pytest.raises(RunDirError) as err:
        train(tiny_config(**SMALL_RUN), stopped)
    message = str(err.value)
    assert "holds an unfinished run whose checkpoints are all incomplete (ckpt-00003: state.pt has 1,000 of" in message
    assert "; ckpt-00002: state.pt has 1,000 of" in message and "--overwrite" in message
    assert snapshot(stopped) == before  # metrics.jsonl and eval.csv were not touched


def test_resume_skips_a_checkpoint_cut_short_and_says_so(stopped, tmp_path):
    newest, older = checkpoints(stopped)[:2]
    state = newest / STATE_FILE
    state.write_bytes(state.read_bytes()[:1000])  # power loss while writing
    with (stopped / "metrics.jsonl").open("a") as f:
        f.write('{"iteration": 3, "phase": "feed')  # ... and while appending to the logs
    with (stopped / "eval.csv").open("a") as f:
        f.write("30")
    result = rankrl("train", "--resume", "run", "--no-progress", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    printed = result.stdout + result.stderr
    assert f"skipped incomplete checkpoint {newest.name}: state.pt has 1,000 of" in printed
    assert "metrics.jsonl: dropped its last line (4), which could not be read" in printed
    assert "eval.csv: dropped its last line (3), which could not be read" in printed
    lines = (stopped / "metrics.jsonl").read_text().splitlines()
    assert [int(line.split('"iteration": ')[1].split(",")[0]) for line in lines] == list(range(4))


@pytest.fixture
def started(tmp_path) -> Path:
    """A run directory whose run stopped after its first log line, before any checkpoint."""
    run = tmp_path / "run"
    run.mkdir()
    validate(tiny_config(**SMALL_RUN)).save(run / "config.json")  # as a run writes it
    (run / "metrics.jsonl").write_text('{"iteration": 0}\n')
    return run


def test_resume_without_a_checkpoint_is_a_clear_error(started, tmp_path):
    run = started
    before = snapshot(run)
    result = rankrl("train", "--resume", "run", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "no complete checkpoint to resume from" in result.stderr
    assert snapshot(run) == before


def test_a_second_process_on_one_run_directory_is_refused(stopped, tmp_path):
    before = snapshot(stopped)
    with RunLock(stopped):
        result = rankrl("train", "--resume", "run", cwd=tmp_path)
    assert result.returncode == 2
    assert f"another rankrl process (pid {os.getpid()}) is training in it" in result.stderr
    assert snapshot(stopped) == before


def test_a_killed_process_leaves_no_lock_behind(tmp_path):
    holder = subprocess.Popen(
        [sys.executable, "-c", f"from rankrl.rundir import RunLock; import time; RunLock({str(tmp_path)!r}).acquire(); print('held', flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, text=True,
    )
    assert holder.stdout.readline().strip() == "held"
    with pytest.raises(RunDirError, match="another rankrl process"):
        RunLock(tmp_path).acquire()
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    RunLock(tmp_path).acquire().release()  # the kernel dropped the dead process's lock


def test_lock_holder_names_the_training_process_and_creates_nothing(tmp_path):
    from rankrl.rundir import lock_holder

    assert lock_holder(tmp_path / "missing") is None and not (tmp_path / "missing").exists()
    with RunLock(tmp_path):
        assert lock_holder(tmp_path) == str(os.getpid())
    assert lock_holder(tmp_path) is None  # released; the lock file stays, unheld
    RunLock(tmp_path).acquire().release()  # and probing it never blocks a trainer


def test_prepare_fresh_allows_the_same_run_stopped_before_any_checkpoint(started):
    run = started
    assert prepare_fresh(run, validate(tiny_config(**SMALL_RUN))) is None  # nothing resumable would be lost
    other = validate(tiny_config(**{**SMALL_RUN, "loop.k": 4}))
    with pytest.raises(RunDirError, match=r"other settings \(loop.k: 3 -> 4\)"):
        prepare_fresh(run, other)
    assert "not finished, no checkpoint yet" in describe_run(run)


def test_describe_run_names_the_process_training_it(started):
    with RunLock(started):
        assert describe_run(started).endswith(f": being trained now, by pid {os.getpid()}")
    assert describe_run(started).endswith(": not finished, no checkpoint yet")


@pytest.mark.parametrize(
    "args, files, message",
    [
        (["train", "--config", "missing.json"], {}, "--config: 'missing.json' (expected an existing config.json file"),
        (["train", "--config", "bad.json"], {"bad.json": "{oops"}, "--config: 'bad.json' (expected a JSON file (Expecting property name"),
        (["sweep", "missing.yaml", "--dry-run"], {}, "sweep file: 'missing.yaml' (expected an existing YAML file)"),
        (["sweep", "bad.yaml", "--dry-run"], {"bad.yaml": "grid: [1, 2\n"}, "sweep file: 'bad.yaml' (expected valid YAML (expected ',' or ']'"),
        (["train", "--preset", "quickstart", "--teacher.prompts-file", "missing.yaml", "--out", "r"], {}, "teacher.prompts_file: 'missing.yaml' (expected an existing YAML or JSON file)"),
        (["train", "--preset", "quickstart", "--teacher.prompts-file", "p.yaml", "--out", "r"], {"p.yaml": "goal_prompt: [x\n"}, "teacher.prompts_file: 'p.yaml' (expected valid YAML"),
        (["train", "--preset", "quickstart", "--teacher.prices-file", "prices.json", "--out", "r"], {"prices.json": "{x"}, "teacher.prices_file: 'prices.json' (expected valid JSON"),
        (["report", "--from-csv", "few.csv", "--out", "rep"], {"few.csv": "task,method\nx,y\n"}, "missing ['k', 'm', 'seed', 'final_success']"),
        (["train", "--preset", "quickstart", "--out", "a-file/run"], {"a-file": ""}, "a-file/run: cannot be written (Not a directory)"),
    ],
)
def test_every_file_a_user_names_gets_a_one_line_error(tmp_path, args, files, message):
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    before = snapshot(tmp_path)
    result = rankrl(*args, cwd=tmp_path, timeout=120)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert message in result.stderr
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("fault, times, code", [("full", 1, 1), ("interrupt", 1, 130), ("interrupt", 2, 130)])
def test_a_fault_while_a_checkpoint_is_written_is_one_clear_line(tmp_path, monkeypatch, capsys, fault, times, code):
    cfg_file = tmp_path / "tiny.json"
    tiny_config(**SMALL_RUN).save(cfg_file)
    run = tmp_path / "run"
    fault_state_writes(monkeypatch, fault, from_checkpoint=3, times=times)  # the checkpoint after iteration 3
    assert main(["train", "--config", str(cfg_file), "--out", str(run), "--no-progress"]) == code
    err = capsys.readouterr().err
    assert "Traceback" not in err and "RuntimeError" not in err
    kept = ["ckpt-00001", "ckpt-00002"] if (fault, times) != ("interrupt", 1) else ["ckpt-00002", "ckpt-00003"]
    if fault == "full":
        assert err.strip().splitlines() == [
            f"rankrl train: error: cannot write checkpoint ckpt-00003 in {run / 'checkpoints'}: No space left on device; "
            f"its files were removed and ckpt-00002 is intact; continue from ckpt-00002 with `rankrl train --resume {run}`"
        ]
    else:
        assert err.strip().splitlines()[-1] == "interrupted"
    assert sorted(p.name for p in checkpoints(run)) == kept and not list((run / "checkpoints").glob("*.tmp"))
    assert resume_point(run) == (run / "checkpoints" / kept[-1], [])
