"""`rankrl label`: rendered frames -> queries -> labels.jsonl, contact sheets, summary."""

import json
import socket

import numpy as np
from PIL import Image

from rankrl.cli import main
from rankrl.teachers.audit import PROGRESS_TOL, true_ranking
from rankrl.envs.episodes import FramePool
from rankrl.cli.label import sample_groups

SMALL = ["--image-size", "48", "--episodes", "2", "--max-steps", "24", "--stride", "3"]


def read_rows(out):
    return [json.loads(line) for line in (out / "labels.jsonl").read_text().splitlines()]


def test_label_with_the_simulated_teacher(tmp_path, capsys):
    out = tmp_path / "lab"
    code = main(
        ["label", "--task", "drawer-open", "--teacher", "sim", "--k", "3", "--n", "5", "--out", str(out), *SMALL]
    )
    assert code == 0
    rows = read_rows(out)
    assert len(rows) == 5
    for row in rows:
        assert len(row["frame_ids"]) == 3 and len(set(row["frame_ids"])) == 3
        progress = [f["progress"] for f in row["frames"]]
        assert row["true_ranking"] == true_ranking(progress)
        if max(progress) - min(progress) <= PROGRESS_TOL:  # frames that all look alike: the rational teacher has no order to give
            assert row["teacher_ranking"] is None and row["reason"] == "all-equal"
            continue
        assert sorted(row["teacher_ranking"]) == [0, 1, 2] and row["reason"] is None
        assert row["kendall_tau"] == 1.0
        assert {"input_tokens", "output_tokens", "latency_s", "shown_order"} <= set(row)
        assert {f["policy"] for f in row["frames"]} <= {"scripted", "random"}
    sheets = sorted((out / "sheets").glob("*.png"))
    assert [s.stem for s in sheets] == [r["query_id"] for r in rows]
    width, height = Image.open(sheets[0]).size
    assert width == 3 * (48 + 4) + 4 and height > 48
    summary = json.loads((out / "summary.json").read_text())
    all_equal = sum(r["reason"] == "all-equal" for r in rows)
    assert summary["queries"] == 5 and summary["answered_queries"] == 5 - all_equal and summary["teacher"] == "sim"
    printed = capsys.readouterr().out.replace("\n", "")  # rich wraps a long path anywhere
    assert "Kendall tau" in printed and "labels.jsonl" in printed


def test_label_with_a_vlm_and_a_pair_kind(tmp_path, server, monkeypatch):
    monkeypatch.setenv("RANKRL_LABEL_KEY", "k")
    out = tmp_path / "vlm"
    args = [
        "label",
        "--task",
        "door-close",
        "--teacher",
        "openai",
        "--base-url",
        server.base_url,
        "--model",
        "gpt-4o",
        "--api-key-env",
        "RANKRL_LABEL_KEY",
        "--kind",
        "pair",
        "--n",
        "4",
        "--out",
        str(out),
        *SMALL,
    ]
    assert main(args) == 0
    rows = read_rows(out)
    assert len(rows) == 4 and all(len(r["frame_ids"]) == 2 for r in rows)
    assert all(r["input_tokens"] > 0 and r["latency_s"] > 0 and sorted(r["shown_order"]) == [0, 1] for r in rows)
    assert server.request_count == 4
    summary = json.loads((out / "summary.json").read_text())
    assert summary["teacher_requests"] == 4 and summary["input_tokens"] == server.prompt_tokens
    # a rerun is served from the cache in the output directory
    assert main(args) == 0
    assert server.request_count == 4
    assert all(r["cached"] for r in read_rows(out))


def test_bad_arguments_name_the_value(tmp_path, capsys):
    assert main(["label", "--task", "drawer-open", "--k", "1", "--out", str(tmp_path)]) == 2
    assert "--k" in capsys.readouterr().err
    assert main(["label", "--task", "no-such-task", "--out", str(tmp_path)]) == 2
    assert "no-such-task" in capsys.readouterr().err


def test_spread_sampling_takes_one_frame_per_progress_stratum():
    progress = np.repeat(np.linspace(0.0, 1.0, 8), 5)
    pool = FramePool(np.zeros((40, 4, 4, 3), np.uint8), progress, np.zeros(40, int), np.arange(40), ["scripted"] * 40)
    groups = sample_groups(pool, 50, 4, np.random.default_rng(0), "spread")
    assert groups.shape == (50, 4)
    strata = np.digitize(progress[groups], [0.25, 0.5, 0.75])  # 8 levels -> 4 strata of 2 levels
    assert all(sorted(row) == [0, 1, 2, 3] for row in strata)
    uniform = sample_groups(pool, 50, 4, np.random.default_rng(0), "uniform")
    assert all(len(set(row)) == 4 for row in uniform)


def test_missing_api_key_fails_before_rendering(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("RANKRL_UNSET_KEY", raising=False)
    args = ["label", "--task", "drawer-open", "--teacher", "openai", "--api-key-env", "RANKRL_UNSET_KEY"]
    assert main([*args, "--out", str(tmp_path / "o")]) == 2
    assert "RANKRL_UNSET_KEY" in capsys.readouterr().err
    assert not (tmp_path / "o" / "labels.jsonl").exists()


def test_a_teacher_that_is_not_there_fails_at_once(tmp_path, capsys, monkeypatch):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        url = f"http://127.0.0.1:{s.getsockname()[1]}/v1"  # nothing listens once it is closed
    monkeypatch.setenv("RANKRL_LABEL_KEY", "k")
    args = ["label", "--task", "drawer-open", "--teacher", "openai", "--base-url", url, "--api-key-env",
            "RANKRL_LABEL_KEY", "--out", str(tmp_path / "o")]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        f"rankrl label: error: the teacher at {url} cannot be reached ([Errno 111] Connection refused): "
        "start its server, or check teacher.base_url (--base-url)"
    ]
    assert not (tmp_path / "o" / "labels.jsonl").exists() and not (tmp_path / "o" / "frames.npz").exists()
