"""The progress bar: its fields (iterations, steps, success, teacher use, elapsed and remaining time), its
status line (shown under the bar while a teacher waits, printed once without a bar)."""

import io

from rich.console import Console

from rankrl.evaluation import EvalResult
from rankrl.progress import TrainProgress

URL = "http://127.0.0.1:8123/?token=abc"


def console() -> Console:
    return Console(file=io.StringIO(), force_terminal=True, width=160, color_system=None)


def test_the_status_shows_under_the_live_bar_until_cleared():
    out = console()
    with TrainProgress(10, 5000, enabled=True, console=out) as bar:
        bar.update(3, 1500, None, {"requests": 4, "cost": 0.0})
        bar.status(f"waiting for labels at {URL}: 2 queries open")
        shown = out.file.getvalue()
        bar.status(None)
        out.file.truncate(0)
        bar.update(4, 2000, None, {"requests": 6, "cost": 0.0})
        bar._progress.refresh()
        cleared = out.file.getvalue()
    assert f"waiting for labels at {URL}: 2 queries open" in shown and "step 1,500/5,000" in shown
    assert "waiting for labels" not in cleared and "step 2,000/5,000" in cleared


def test_without_a_bar_each_wait_is_printed_once():
    out = console()
    with TrainProgress(10, 5000, enabled=False, console=out) as bar:
        for left in (3, 2, 1):
            bar.status(f"waiting for labels at {URL}: {left} queries open")
        bar.status(None)
        bar.status(f"waiting for labels at {URL}: 4 queries open")
    lines = out.file.getvalue().splitlines()
    assert lines == [f"waiting for labels at {URL}: 3 queries open", f"waiting for labels at {URL}: 4 queries open"]


def test_the_bar_shows_iterations_steps_success_teacher_and_times():
    # A fake clock: two iterations done after 10 s of a 10-iteration run (one every 5 s) -> 40 s left.
    clock = [0.0]
    out = Console(record=True, file=io.StringIO(), force_terminal=True, width=160, color_system=None,
                  get_time=lambda: clock[0])
    last_eval = EvalResult(success_rate=0.4, success_rate_final=0.3, mean_return=1.0, mean_final_progress=0.5,
                           episodes=10)
    with TrainProgress(10, 5000, enabled=True, console=out) as bar:
        clock[0] = 5.0
        bar.update(1, 500, None, {})
        clock[0] = 10.0
        bar.update(2, 1000, last_eval, {"requests": 4, "cost": 0.125})
    text = out.export_text()
    final = text.splitlines()[-1]
    assert "train" in final and "2/10" in final  # iterations done / total
    assert "step 1,000/5,000 | success 40% | teacher 4 calls $0.12" in final
    assert "0:00:10" in final and "0:00:40" in final  # elapsed, then the estimated time remaining



def test_without_a_terminal_it_prints_a_line_at_the_start_at_each_evaluation_and_at_the_end():
    # what `nohup rankrl train ... > log` and a sweep's sweep.log get instead of a bar that never draws
    clock = [0.0]
    out = Console(file=io.StringIO(), force_terminal=False, width=80)
    evals = {4: EvalResult(0.25, 0.1, 1.0, 0.5, 20), 8: EvalResult(0.5, 0.5, 2.0, 0.9, 20)}
    with TrainProgress(10, 5000, enabled=True, console=out, heartbeat_s=1000.0, clock=lambda: clock[0]) as bar:
        assert not bar.live
        last = None
        for iteration in range(2, 11):  # resumed at iteration 2, one iteration every 10 s
            last = evals.get(iteration, last)
            bar.update(iteration, iteration * 500, last, {"requests": 3 * iteration, "cost": 0.0})
            clock[0] += 10.0
    lines = out.file.getvalue().splitlines()
    assert lines == [
        "train: iteration 2/10, step 1,000/5,000 | teacher 6 calls $0.00 | 0:00:00 elapsed",
        "train: iteration 4/10, step 2,000/5,000 | success 25% (10% at the end) | teacher 12 calls $0.00"
        " | 0:00:20 elapsed, about 0:01:00 left",
        "train: iteration 8/10, step 4,000/5,000 | success 50% (50% at the end) | teacher 24 calls $0.00"
        " | 0:01:00 elapsed, about 0:00:20 left",
        "train: iteration 10/10, step 5,000/5,000 | success 50% | teacher 30 calls $0.00 | 0:01:20 elapsed",
    ]


def test_without_a_terminal_a_long_stretch_without_evaluations_still_prints_a_line_now_and_then():
    clock = [0.0]
    out = Console(file=io.StringIO(), force_terminal=False, width=80)
    with TrainProgress(100, 50000, enabled=True, console=out, heartbeat_s=60.0, clock=lambda: clock[0]) as bar:
        for iteration in range(0, 31):  # an iteration every 25 s, no evaluation
            bar.update(iteration, iteration * 500, None, {})
            clock[0] += 25.0
    steps = [line.split(", ")[1].split(" |")[0] for line in out.file.getvalue().splitlines()]
    assert steps == ["step 0/50,000", "step 1,500/50,000", "step 3,000/50,000", "step 4,500/50,000",
                     "step 6,000/50,000", "step 7,500/50,000", "step 9,000/50,000", "step 10,500/50,000",
                     "step 12,000/50,000", "step 13,500/50,000", "step 15,000/50,000"]


def test_disabled_it_prints_nothing_even_without_a_terminal():
    out = Console(file=io.StringIO(), force_terminal=False, width=80)
    with TrainProgress(10, 5000, enabled=False, console=out) as bar:
        for iteration in range(11):
            bar.update(iteration, iteration * 500, EvalResult(1.0, 1.0, 1.0, 1.0, 20), {})
    assert out.file.getvalue() == ""


def test_the_end_of_run_report_says_how_training_went(tmp_path):
    from rankrl.progress import print_run_summary, training_success_text
    from rankrl.runlog import EVAL_COLUMNS

    (tmp_path / "eval.csv").write_text(",".join(EVAL_COLUMNS) + "\n" + "10000,19,0.5,0.25,1.0,0.3,20\n")
    summary = {"task": "door-close-v3", "method": "pl", "training_trajectories": 182, "training_successes": 72,
               "first_training_success_step": 26500.0, "training_success_streak_from_step": 76000.0,
               "reward_kendall_tau": 0.822, "labels": 10}
    out = Console(file=io.StringIO(), record=True, width=200)
    print_run_summary(tmp_path, summary, console=out)
    text = out.export_text()
    assert "training trajectories after warm-up: 72 of 182 succeeded, the first at 26,500 steps, every one from 76,000" in text
    assert "Kendall tau = 0.822" in text and "50%" in text
    # no success at all, or none at the end: the parts that do not apply are left out
    assert training_success_text({**summary, "training_successes": 0, "first_training_success_step": None,
                                  "training_success_streak_from_step": None}) == "0 of 182 succeeded"
    assert training_success_text({**summary, "training_success_streak_from_step": None}).endswith("26,500 steps")
    # a streak of one, the last trajectory: no "every one from" the run's last step
    assert training_success_text({**summary, "env_steps": 100000, "training_success_streak_from_step": 100000.0}) == (
        "72 of 182 succeeded, the first at 26,500 steps, and the last one"
    )
    assert training_success_text({**summary, "env_steps": 100000, "training_successes": 1,
                                  "first_training_success_step": 100000.0,
                                  "training_success_streak_from_step": 100000.0}) == (
        "1 of 182 succeeded, the first at 100,000 steps"
    )  # fmt: skip
    assert training_success_text({**summary, "env_steps": 100000}).endswith("every one from 76,000")
