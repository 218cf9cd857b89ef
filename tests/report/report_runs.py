"""Fabricated run directories with known numbers, in the layout of docs/architecture.md ("run directory")."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Optional

from rankrl.config import apply_overrides, get_preset

EVAL_COLUMNS = ["env_step", "iteration", "success_rate", "success_rate_final", "mean_return",
                "mean_final_progress", "episodes"]


def write_run(
    root: Path,
    task: str,
    method: str,
    seed: int,
    final: float,
    *,
    k: int = 4,
    m: int = 4,
    sampling: str = "uniform",
    curve: Optional[list[tuple[int, float]]] = None,
    requests: int = 0,
    input_tokens: int = 0,
    cost: float = 0.0,
    pairwise_accuracy: Optional[float] = None,
    finished: bool = True,
    provenance: Optional[list[dict]] = None,
    init_states: Optional[str] = None,
    hand_init: Optional[str] = None,
    eval_starts: Optional[str] = None,
    curve_end: Optional[list[float]] = None,
    training: Optional[dict] = None,
    overrides: Optional[dict] = None,
) -> Path:
    """One run directory: config.json, eval.csv and (when finished) summary.json.

    ``curve`` is (env_step, success at any step) per evaluation; ``curve_end`` the success at
    the episode's end for each (default: the same as at any step); ``overrides``: more dotted
    config fields (``teacher.beta``, say).
    """
    run_dir = root / f"{task}-{method}-k{k}-m{m}-{sampling}-s{seed}"
    run_dir.mkdir(parents=True)
    cfg = apply_overrides(get_preset("quickstart"), {
        "env.task": f"{task}-v3", "loop.method": method, "loop.k": k, "loop.m": m,
        "loop.sampling": sampling, "loop.seed": seed, "log.out": str(run_dir),
        **({"env.init_states": init_states} if init_states else {}),
        **({"env.hand_init": hand_init} if hand_init else {}),
        **({"eval.starts": eval_starts} if eval_starts else {}), **(overrides or {})})
    cfg.save(run_dir / "config.json")
    curve = curve if curve is not None else [(5000, final / 2), (10000, final)]
    curve_end = curve_end if curve_end is not None else [success for _, success in curve]
    with (run_dir / "eval.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(EVAL_COLUMNS)
        for i, ((step, success), end) in enumerate(zip(curve, curve_end, strict=True)):
            writer.writerow([step, i, success, end, 1.0, 0.5, 20])
    if finished:
        summary = {
            "status": "finished", "final_success_rate": final, "final_success_rate_final": curve_end[-1],
            "env_steps": curve[-1][0], "iterations": 20, "teacher_requests": requests,
            "input_tokens": input_tokens, "output_tokens": requests * 10, "estimated_cost": cost,
            "discarded_queries": 0, "abstained_queries": 0, "label_kendall_tau": pairwise_accuracy,
            "label_pairwise_accuracy": pairwise_accuracy, "label_top1_accuracy": pairwise_accuracy,
            "reward_kendall_tau": None, "wall_seconds": {"env": 1.0},
        }
        if provenance is not None:
            summary["provenance"] = provenance
        summary.update(training or {})
        (run_dir / "summary.json").write_text(json.dumps(summary))
    return run_dir
