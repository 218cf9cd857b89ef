"""`rankrl label --teacher human`: a person labels N queries at the printed URL, on the frames of an earlier run."""

import json
import os
import signal
import subprocess
import sys

import pytest
from human_helpers import PageClient
from rankrl.cli import main

SMALL = ["--image-size", "48", "--episodes", "2", "--max-steps", "24", "--stride", "3"]


def rows(out):
    return [json.loads(line) for line in (out / "labels.jsonl").read_text().splitlines()]


STARTED: list[subprocess.Popen] = []


@pytest.fixture(autouse=True)
def _no_label_process_outlives_its_test():
    yield
    while STARTED:  # a failed assertion must not leave a labelling server running
        proc = STARTED.pop()
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def start_label(*args):
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONUNBUFFERED="1", COLUMNS="250")
    cmd = [sys.executable, "-m", "rankrl", "label", "--teacher", "human", *args]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    STARTED.append(proc)
    return proc


def read_url(proc):
    for line in proc.stderr:
        if line.startswith("rankrl: label the frames at "):
            return line.removeprefix("rankrl: label the frames at ").strip()
    raise AssertionError(f"no URL printed; exit code {proc.wait()}")


def test_a_person_labels_the_frames_of_an_earlier_run(tmp_path):
    vlm_like = tmp_path / "sim"
    assert main(["label", "--task", "drawer-open", "--teacher", "sim", "--k", "3", "--n", "3", "--out", str(vlm_like), *SMALL]) == 0
    earlier = rows(vlm_like)

    out = tmp_path / "human"
    args = ["--task", "drawer-open", "--k", "3", "--n", "4", "--frames-from", str(vlm_like), "--out", str(out)]
    proc = start_label(*args, "--label-timeout", "60")
    url = read_url(proc)
    client = PageClient(url)
    state = client.wait_open(4, timeout=60)
    for query in state["queries"][:3]:
        assert client.post("/api/answer", {"query_id": query["query_id"], "ranking": [1, 2, 3]})[0] == 200
    client.post("/api/answer", {"query_id": state["queries"][3]["query_id"], "skip": True})
    assert client.post("/api/send")[0] == 200
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr
    assert "Kendall tau" in stdout and "3 of 4 queries repeat its labels.jsonl" in stdout

    labelled = rows(out)
    assert [r["frame_ids"] for r in labelled[:3]] == [r["frame_ids"] for r in earlier]  # the same queries
    assert [r["frames"] for r in labelled[:3]] == [r["frames"] for r in earlier]
    assert all(r["teacher_ranking"] == r["shown_order"] and r["raw"] == "1 > 2 > 3" for r in labelled[:3])
    assert labelled[3]["teacher_ranking"] is None and labelled[3]["reason"] == "skip" and labelled[3]["abstained"]
    assert set(labelled[0]) == set(earlier[0])  # the same labels.jsonl format as the other teachers
    summary = json.loads((out / "summary.json").read_text())
    assert summary["teacher"] == "human" and summary["answered_queries"] == 3 and summary["abstained_queries"] == 1
    assert summary["frames_from"] == str(vlm_like)

    token = url.split("token=")[1]
    files = [p for p in out.rglob("*") if p.is_file()]
    assert any("teacher_cache" in str(p) for p in files)
    assert [str(p) for p in files if token.encode() in p.read_bytes()] == []
    assert token not in stdout

    # the same command again is answered from the cache: the person is not asked twice
    proc = start_label(*args, "--label-timeout", "60")
    read_url(proc)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr
    assert all(r["cached"] for r in rows(out)) and rows(out)[3]["reason"] == "skip"


def test_frames_from_must_hold_frames_of_the_task(tmp_path, capsys):
    assert main(["label", "--task", "drawer-open", "--frames-from", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "--frames-from" in capsys.readouterr().err
    saved = tmp_path / "saved"
    assert main(["label", "--task", "drawer-open", "--k", "2", "--n", "1", "--out", str(saved), *SMALL]) == 0
    assert main(["label", "--task", "door-close", "--frames-from", str(saved), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "--task" in err and "drawer-open-v3" in err


def test_ctrl_c_keeps_every_answer_and_the_rerun_asks_only_the_rest(tmp_path):
    out = tmp_path / "me"
    # door-close: the scripted episode moves the door, so the four queries show four different frame sets
    args = ["--task", "door-close", "--k", "3", "--n", "4", "--page-size", "2", "--out", str(out), *SMALL]
    proc = start_label(*args)
    client = PageClient(read_url(proc))
    first = client.wait_open(2, timeout=60)  # the first page of two queries
    for query in first["queries"]:
        assert client.post("/api/answer", {"query_id": query["query_id"], "ranking": [3, 1, 2]})[0] == 200
    assert client.post("/api/send")[0] == 200
    second = client.wait_open(2)
    assert [q["query_id"] for q in second["queries"]] != [q["query_id"] for q in first["queries"]]
    assert [r["raw"] for r in rows(out)] == ["3 > 1 > 2"] * 2  # labels.jsonl holds the page already answered
    assert client.post("/api/answer", {"query_id": second["queries"][0]["query_id"], "skip": True})[0] == 200
    proc.send_signal(signal.SIGINT)  # one answer of the second page given, not sent
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and stderr.strip().splitlines()[-1] == "interrupted", stderr

    proc = start_label(*args)
    client = PageClient(read_url(proc))
    state = client.wait_open(1, timeout=60)  # only the one nobody answered
    assert state["queries"][0]["query_id"] == second["queries"][1]["query_id"] and state["earlier"] == 3
    assert client.post("/api/answer", {"query_id": state["queries"][0]["query_id"], "ranking": [1, 2, 3]})[0] == 200
    assert client.post("/api/send")[0] == 200
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr
    done = f"done: 4 labels written to {out / 'labels.jsonl'} (3 of them answered earlier, 1 now)"
    assert done in " ".join(stdout.split())  # the console wraps long lines
    labelled = rows(out)
    assert [r["raw"] for r in labelled] == ["3 > 1 > 2", "3 > 1 > 2", "skip", "1 > 2 > 3"]
    assert [r["cached"] for r in labelled] == [True, True, True, False]
