"""The run timeline: evaluation rows with training, teacher, reward and SAC between them."""

from __future__ import annotations

import csv
import math

from rankrl.report.timeline import TimelineRow, eval_only_timeline, timeline, warmup_summary, write_timeline_csv


def evaluation(step: int, success: float) -> dict:
    return {"env_step": step, "iteration": step // 100 - 1, "success_rate": success, "success_rate_final": success / 2,
            "mean_return": 10.0 * step, "mean_final_progress": 0.1, "episodes": 4}  # fmt: skip


def trajectory(step: int, success: float, progress: float, *, queries: int = 2, abstained: int = 0, ties: int = 0,
               tau: float | None = None, **extra) -> dict:  # fmt: skip
    line = {"iteration": step // 100 - 1, "phase": "feedback", "env_step": step, "episode_success": success,
            "episode_final_progress": progress, "feedback": {"queries": queries, "abstained": abstained, "ties": ties},
            "sac": {"entropy": -1.0, "alpha": 0.05, "q": step / 100}}  # fmt: skip
    if tau is not None:
        line["reward"] = {"reward_kendall_tau": tau}
    return {**line, **extra}


LINES = [
    {"iteration": 0, "phase": "warmup", "env_step": 100, "episode_success": 0.0, "episode_final_progress": 0.0},
    {"iteration": 1, "phase": "warmup", "env_step": 200, "episode_success": 0.0, "episode_final_progress": 0.3},
    trajectory(300, 0.0, 0.2, tau=0.4),
    trajectory(400, 1.0, 0.9, abstained=1, tau=float("nan"), eval=evaluation(400, 0.25)),
    trajectory(500, 0.0, 0.5, ties=1),
    trajectory(600, 1.0, 0.7, queries=3, tau=0.8, eval=evaluation(600, 0.5)),
    trajectory(700, 0.0, 0.1),  # after the last evaluation: in no row
]


def test_each_evaluation_counts_what_happened_since_the_one_before():
    rows = timeline(LINES)
    assert rows == [
        TimelineRow(400, 0.25, 0.125, 4000.0, 0.1, trajectories=2, successes=1, best_progress=0.9, queries=4,
                    abstained=1, ties=0, reward_kendall_tau=0.4, entropy=-1.0, alpha=0.05, q=4.0),
        TimelineRow(600, 0.5, 0.25, 6000.0, 0.1, trajectories=2, successes=1, best_progress=0.7, queries=5,
                    abstained=0, ties=1, reward_kendall_tau=0.8, entropy=-1.0, alpha=0.05, q=6.0),
    ]  # fmt: skip
    # the warm-up's 0.3 is not a training trajectory, and a NaN tau keeps the last finite one


def test_the_oracle_has_no_teacher_counts_and_no_reward_tau():
    oracle = [{k: v for k, v in line.items() if k not in ("feedback", "reward")} for line in LINES]
    rows = timeline(oracle, learned_reward=False)
    assert [(r.trajectories, r.successes, r.queries, r.abstained, r.reward_kendall_tau) for r in rows] == [
        (2, 1, None, None, None),
        (2, 1, None, None, None),
    ]


def test_an_evaluation_without_sac_statistics_leaves_them_unknown():
    [row] = timeline([{"iteration": 0, "phase": "warmup", "env_step": 100, "sac": {}, "eval": evaluation(100, 0.0)}])
    assert (row.trajectories, row.best_progress, row.entropy, row.alpha, row.q) == (0, None, None, None, None)


def test_warmup_summary_counts_trajectories_that_moved_the_object():
    summary = warmup_summary(LINES)
    assert (summary.trajectories, summary.moved, summary.best_progress) == (2, 1, 0.3)
    assert warmup_summary(LINES[2:]).best_progress is None


def test_eval_only_rows_and_csv(tmp_path):
    rows = eval_only_timeline([{k: float(v) for k, v in evaluation(400, 0.25).items()}])
    assert rows == [TimelineRow(400, 0.25, 0.125, 4000.0, 0.1)]
    path = tmp_path / "deep" / "timeline.csv"
    write_timeline_csv(timeline(LINES) + rows, path)
    with path.open(newline="") as f:
        read = list(csv.DictReader(f))
    assert [r["env_step"] for r in read] == ["400", "600", "400"]
    assert math.isclose(float(read[1]["reward_kendall_tau"]), 0.8) and read[2]["queries"] == ""
