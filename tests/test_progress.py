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
