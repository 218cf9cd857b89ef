"""Provenance: git revision, package versions, and the history a run's summary carries across resumes."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

import rankrl
import rankrl.loop
from rankrl.loop import Trainer
from rankrl.provenance import extend_history, git_revision, package_versions

from loop_configs import tiny_config

needs_git = pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")


def _git(repo: Path, *args: str) -> str:
    done = subprocess.run(
        ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t", *args],
        capture_output=True, text=True, check=True,
    )
    return done.stdout.strip()


def test_package_versions_reads_installed_distributions():
    versions = package_versions(("rankrl", "torch", "no-such-distribution-rankrl"))
    assert versions["rankrl"] == rankrl.__version__
    assert versions["torch"]
    assert versions["no-such-distribution-rankrl"] is None


@needs_git
def test_git_revision_names_the_commit_and_whether_tracked_files_changed(tmp_path):
    repo = tmp_path / "repo"
    (repo / "pkg").mkdir(parents=True)
    (repo / "pkg" / "mod.py").write_text("x = 1\n")
    _git(repo, "init", "-q")
    _git(repo, "add", ".")
    _git(repo, "commit", "-q", "-m", "first")
    head = _git(repo, "rev-parse", "HEAD")

    assert git_revision(repo / "pkg") == {"commit": head, "dirty": False}
    (repo / "pkg" / "new_untracked.py").write_text("")  # untracked files are not the code that ran
    assert git_revision(repo / "pkg")["dirty"] is False
    (repo / "pkg" / "mod.py").write_text("x = 2\n")
    assert git_revision(repo / "pkg") == {"commit": head, "dirty": True}


def test_git_revision_outside_a_checkout_is_none(tmp_path):
    assert git_revision(tmp_path) is None


def test_history_grows_only_when_the_software_changes():
    first = {"git": {"commit": "a" * 40, "dirty": False}, "packages": {"torch": "2.13.0"}, "python": "3.11.7",
             "started": "2026-12-17T10:00:00+00:00"}
    later_same = {**first, "started": "2026-12-17T12:00:00+00:00"}
    new_commit = {**first, "git": {"commit": "b" * 40, "dirty": False}}
    assert extend_history([], first) == [first]
    assert extend_history([first], later_same) == [first]
    assert extend_history([first], new_commit) == [first, new_commit]


def test_a_finished_run_records_its_provenance(tmp_path):
    cfg = tiny_config(**{"loop.method": "oracle", "loop.total_steps": 200, "log.video_every": 0})
    rankrl.loop.train(cfg, tmp_path / "run", progress_bar=False)
    entries = json.loads((tmp_path / "run" / "summary.json").read_text())["provenance"]
    assert len(entries) == 1
    assert entries[0]["packages"]["rankrl"] == rankrl.__version__
    assert entries[0]["packages"]["mujoco"] == "3.3.0"
    assert entries[0]["git"] == git_revision()  # this checkout's commit, or None when installed from a wheel
    assert entries[0]["packages"] == package_versions()


def test_a_run_resumed_under_other_code_lists_both(tmp_path, monkeypatch):
    cfg = tiny_config(**{"loop.method": "oracle", "loop.total_steps": 400, "log.checkpoint_every": 1,
                         "log.video_every": 0})
    run = tmp_path / "run"
    trainer = Trainer(cfg, run)
    try:
        for _ in range(2):
            trainer.step_iteration()
    finally:
        trainer.close()
    before = trainer.provenance[0]

    other = {**before, "git": {"commit": "f" * 40, "dirty": True}}
    monkeypatch.setattr(rankrl.loop, "provenance", lambda: other)
    resumed = Trainer(cfg, run, resume=True)
    summary = resumed.run(progress_bar=False)
    assert summary["provenance"] == [before, other]
    assert json.loads((run / "summary.json").read_text())["provenance"] == [before, other]
