"""Dry-run estimate: requests = feedback iterations x M x calls per query; tokens and cost from the price table."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import pytest
from rich.console import Console

from rankrl.cli import main
from rankrl.config import apply_overrides, get_preset
from rankrl.sweep import dry_run, estimate_run, load_sweep
from rankrl.teachers import pricing

SWEEPS = Path(__file__).resolve().parents[2] / "sweeps"
FEEDBACK_ITERATIONS = 100_000 // 500 - 18  # the paper: 182


def paper(method: str, k: int = 4, m: int = 4, **more):
    return apply_overrides(get_preset("paper"), {"loop.method": method, "loop.k": k, "loop.m": m,
                                                 "teacher.kind": "openai", **more})


@pytest.mark.parametrize("method, k, m, requests", [
    ("pl", 4, 4, 728), ("bt-kwise", 5, 4, 728), ("pl", 3, 1, 182), ("bt-pairwise", 4, 4, 728),
    ("rl-vlm-f", 4, 4, 1456), ("oracle", 4, 4, 0)])
def test_requests_match_the_papers_counts(method, k, m, requests):
    est = estimate_run(paper(method, k, m))
    assert est.requests == requests  # the paper: PL M=1 182 calls, BT-Pairwise 728, RL-VLM-F 1456
    assert est.queries == (0 if method == "oracle" else FEEDBACK_ITERATIONS * m)


def test_tokens_and_cost_come_from_the_pricing_module():
    prices = pricing.load_prices(None)
    for method, kind, n in (("pl", "rank", 5), ("bt-pairwise", "pair", 2), ("rl-vlm-f", "rlvlmf", 2)):
        cfg = paper(method, k=5)
        est = estimate_run(cfg, prices)
        per_in, per_out = pricing.estimate_request_tokens(kind, n, cfg.env.image_size, cfg.teacher.image_detail)
        assert (est.input_tokens, est.output_tokens) == (est.queries * per_in, est.queries * per_out)
        assert est.cost == pytest.approx(pricing.cost(cfg.teacher.model, est.input_tokens, est.output_tokens, prices))
        assert est.paid and est.cost > 0


def test_simulated_teacher_spends_nothing_and_caps_apply(tmp_path):
    sim = estimate_run(paper("pl", **{"teacher.kind": "sim"}))
    assert sim.requests == 728 and sim.input_tokens == 0 and sim.cost == 0 and not sim.paid
    capped = estimate_run(paper("rl-vlm-f", **{"teacher.max_requests": 101}))
    assert capped.requests == 100 and capped.queries == 50  # whole two-call queries under the cap
    full = estimate_run(paper("pl"))
    half = estimate_run(paper("pl", **{"teacher.max_cost": full.cost / 2}))
    assert half.cost <= full.cost / 2 + 1e-12 and half.requests == pytest.approx(full.requests / 2, abs=1)
    prices = tmp_path / "prices.json"
    prices.write_text(json.dumps({"models": {"my-vlm": {"input": 2.0, "output": 0.0}}}))
    mine = estimate_run(paper("pl", **{"teacher.model": "my-vlm", "teacher.prices_file": str(prices)}))
    assert mine.cost == pytest.approx(mine.input_tokens * 2.0 / 1e6)
    unknown = estimate_run(paper("pl", **{"teacher.model": "nobody-knows"}))
    assert unknown.cost is None and unknown.input_tokens > 0


def test_dry_run_lists_every_run_and_the_total_and_creates_nothing(tmp_path):
    spec = load_sweep(SWEEPS / "paper.yaml")
    buffer = io.StringIO()
    out = tmp_path / "never"
    rows = dry_run(spec, out, Console(file=buffer, width=200))
    text = buffer.getvalue()
    assert len(rows) == 135 and not out.exists()
    for run in spec.runs[:3] + spec.runs[-3:]:
        assert run.run_id in text
    total_requests = sum(e.requests for _, _, e in rows)
    assert total_requests == 3 * 5 * (6 * 728 + 728 + 1456)
    assert f"{total_requests:,}" in text
    total_cost = sum(e.cost for _, _, e in rows)
    assert f"${total_cost:,.2f}" in text
    assert "placeholder" in text  # the built-in price of gpt-5.6-luna is marked as one


def test_cli_dry_run(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["sweep", str(SWEEPS / "ablation-m1.yaml"), "--dry-run", "--out", str(out), "--steps", "50000"]) == 0
    text = capsys.readouterr().out
    # 50,000 steps: 100 iterations, 82 of them with feedback; M = 1 -> 82 requests, M = 4 -> 328.
    assert re.search(r"drawer-open/pl-k3-m1/seed4\s*│\s*new\s*│\s*-\s*│[^│]*│\s*50,000\s*│\s*82\s*│", text)
    assert re.search(r"drawer-open/bt-kwise-k3-m4/seed0\s*│\s*new\s*│\s*-\s*│[^│]*│\s*50,000\s*│\s*328\s*│", text)
    assert not out.exists()
    assert main(["sweep", str(SWEEPS / "paper.yaml"), "--dry-run", "--set", "loop.k=3"]) == 2  # grid field
    assert "the grid sets" in capsys.readouterr().err


def test_dry_run_marks_a_run_directory_with_other_settings(tmp_path):
    from rankrl.config import TrainConfig
    from rankrl.errors import ConfigError
    from rankrl.rundir import prepare_run_dir
    from rankrl.sweep.orchestrate import CONFLICT

    spec = load_sweep(SWEEPS / "ablation-m1.yaml")
    out = tmp_path / "runs"
    first, second = spec.runs[0], spec.runs[1]
    prepare_run_dir(first.run_dir(out), first.config_for(out))  # started with the sweep's settings
    changed = apply_overrides(second.config_for(out), {"reward.lr": 1e-5})
    prepare_run_dir(second.run_dir(out), changed)  # started with another learning rate
    buffer = io.StringIO()
    states = {run_id: state for run_id, state, _ in dry_run(spec, out, Console(file=buffer, width=200))}
    assert states[first.run_id] == "new" and states[second.run_id] == CONFLICT
    assert {s for r, s in states.items() if r not in (first.run_id, second.run_id)} == {"new"}
    assert "would stop on them" in buffer.getvalue() and second.run_id in buffer.getvalue()
    assert TrainConfig.load(second.run_dir(out) / "config.json").reward.lr == 1e-5  # the dry run changed nothing
    with pytest.raises(ConfigError, match="reward.lr"):  # and the real sweep does refuse it
        prepare_run_dir(second.run_dir(out), second.config_for(out))


def test_dry_run_shows_runs_another_process_trains_and_the_newest_evaluation(tmp_path):
    from rankrl.rundir import RunLock, prepare_run_dir
    from rankrl.runlog import EVAL_COLUMNS
    from rankrl.sweep.orchestrate import RUNNING

    spec = load_sweep(SWEEPS / "ablation-m1.yaml")
    out = tmp_path / "runs"
    first, second = spec.runs[0], spec.runs[1]
    for run in (first, second):
        prepare_run_dir(run.run_dir(out), run.config_for(out))
        (run.run_dir(out) / "eval.csv").write_text(
            ",".join(EVAL_COLUMNS) + "\n10000,19,0.0,0.0,1.0,0.0,20\n20000,39,0.45,0.25,2.0,0.5,20\n")
    buffer = io.StringIO()
    with RunLock(first.run_dir(out)):
        states = {run_id: state for run_id, state, _ in dry_run(spec, out, Console(file=buffer, width=200))}
    assert states[first.run_id] == RUNNING and states[second.run_id] == "new"  # no checkpoint yet
    assert re.search(rf"{first.run_id}\s*│\s*running\s*│\s*20,000: 45%\s*│", buffer.getvalue())
    buffer = io.StringIO()
    states = {run_id: state for run_id, state, _ in dry_run(spec, out, Console(file=buffer, width=200))}
    assert states[first.run_id] == "new"  # the lock went with its holder
