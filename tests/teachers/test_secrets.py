"""The API key never appears in logs, printed output, config dumps or any file of the run directory."""

import json
import logging

from fake_server import grey_query
from rankrl.cli import main
from rankrl.config import TrainConfig
from rankrl.teachers import make_teacher

SECRET = "sk-rankrl-SECRET-3f9a7c1e5b2d4680"
ENV = "RANKRL_SECRET_TEST_KEY"


def test_api_key_is_never_written_or_logged(tmp_path, server, monkeypatch, caplog, capsys):
    monkeypatch.setenv(ENV, SECRET)
    for name in (None, "openai", "httpx2", "httpx", "httpcore", "rankrl"):
        caplog.set_level(logging.DEBUG, logger=name)
    run = tmp_path / "run"

    # a labelling session, then a teacher session with faults (so that warnings and errors are logged)
    assert (
        main(
            [
                "label",
                "--task",
                "drawer-open",
                "--teacher",
                "openai",
                "--base-url",
                server.base_url,
                "--model",
                "gpt-4o",
                "--api-key-env",
                ENV,
                "--k",
                "3",
                "--n",
                "3",
                "--out",
                str(run / "label"),
                "--image-size",
                "48",
                "--episodes",
                "2",
                "--max-steps",
                "12",
                "--stride",
                "3",
            ]
        )
        == 0
    )
    cfg = TrainConfig()
    cfg.teacher.kind, cfg.teacher.base_url, cfg.teacher.api_key_env = "openai", server.base_url, ENV
    cfg.teacher.model, cfg.teacher.max_retries, cfg.teacher.timeout_s = "gpt-4o", 1, 0.4
    cfg.save(run / "config.json")
    teacher = make_teacher(cfg.teacher, "drawer-open", seed=0, run_dir=run)
    queries = [grey_query(f"q{i}", [0.1 * i, 0.5, 0.9]) for i in range(4)]
    server.inject(queries[0].jpegs, "500", "500")
    server.inject(queries[1].jpegs, "invalid_perm")
    server.inject(queries[2].jpegs, "drop")
    results = teacher.answer(queries)
    server.default_fault = "429"  # retried, then discarded with a warning
    results += teacher.answer([grey_query("late", [0.3, 0.6])])
    server.default_fault = "401"  # a server that quotes the key back in its error message
    results += teacher.answer([grey_query("auth", [0.3, 0.7])])
    assert results[-1].discarded and results[-1].reason == "auth"
    (run / "teacher_state.json").write_text(json.dumps(teacher.state_dict()))
    (run / "counters.json").write_text(json.dumps(teacher.counters()))
    (run / "results.jsonl").write_text("\n".join(json.dumps(r.to_dict()) for r in results))
    teacher.close()

    assert any(rec["authorization"] == f"Bearer {SECRET}" for rec in server.records)  # the key was used
    assert caplog.text and "discarded" in caplog.text  # logs were captured at all
    files = [p for p in run.rglob("*") if p.is_file()]
    assert len(files) > 5 and any(p.suffix == ".png" for p in files) and any("teacher_cache" in str(p) for p in files)
    leaks = [str(p) for p in files if SECRET.encode() in p.read_bytes()]
    assert leaks == []
    printed = capsys.readouterr()
    assert SECRET not in caplog.text and SECRET not in printed.out and SECRET not in printed.err
    assert SECRET not in repr(teacher) and SECRET not in repr(vars(teacher))
    assert SECRET not in json.dumps(teacher.counters()) and SECRET not in json.dumps(cfg.to_dict())
