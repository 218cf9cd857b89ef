"""benchmarks/oracle_vs_sb3.py: the comparison's arithmetic, its cache of SB3 curves, its errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from loop_configs import tiny_config
from rankrl.config import TrainConfig, apply_overrides
from rankrl.evaluation import evaluation_env_config
from script_loader import load_script

bench = load_script("oracle_vs_sb3", folder="benchmarks")
RESULTS = Path(__file__).resolve().parents[1] / "results"


def curve(*successes: float, every: int = 10_000) -> list[dict[str, float]]:
    return [
        {"env_step": float(every * (i + 1)), "success_rate": s, "success_rate_final": s, "mean_return": 0.0}
        for i, s in enumerate(successes)
    ]


def oracle_config(**overrides):
    return tiny_config(**{"loop.method": "oracle", "eval.every_iterations": 1, "eval.episodes": 1, **overrides})


def test_steps_to_is_the_first_evaluation_at_the_level():
    rows = curve(0.0, 0.4, 0.5, 1.0)
    assert bench.steps_to(rows, 0.5) == 30_000
    assert bench.steps_to(rows, 0.4) == 20_000
    assert bench.steps_to(rows, 1.01) is None


def test_compare_uses_fifty_percent_or_the_best_level_both_reach():
    assert bench.compare(curve(0.0, 1.0), curve(0.0, 0.0, 0.6)) == (0.5, 20_000, 30_000)
    # Neither reaches 50 %: the best both reach (0.3) decides.
    assert bench.compare(curve(0.3, 0.4), curve(0.0, 0.3)) == (0.3, 10_000, 20_000)
    assert bench.compare(curve(1.0), curve(0.0, 0.0)) == (0.0, None, None)


class FakeSB3:
    """Stands in for the two-hour SB3 training: counts calls, returns a curve of the config's length."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, cfg, resume=None) -> list[dict[str, float]]:
        self.calls += 1
        every = cfg.eval.every_iterations * cfg.loop.steps_per_iteration
        n = cfg.loop.total_steps // every
        return curve(*[(i + 1) / n for i in range(n)], every=every)


@pytest.fixture
def fake_sb3(monkeypatch) -> FakeSB3:
    fake = FakeSB3()
    monkeypatch.setattr(bench, "sb3_curve", fake)
    return fake


def test_a_cached_curve_is_reused_instead_of_retrained(tmp_path, fake_sb3):
    cfg = oracle_config()
    first, found = bench.cached_sb3_curve(cfg, tmp_path)
    assert found is None and fake_sb3.calls == 1
    assert bench.sb3_curve_path(tmp_path, cfg).is_file()
    second, found = bench.cached_sb3_curve(cfg, tmp_path)
    assert fake_sb3.calls == 1 and found == bench.sb3_curve_path(tmp_path, cfg)
    assert second == first


def test_a_longer_cached_run_serves_a_shorter_one_but_not_the_reverse(tmp_path, fake_sb3):
    long = oracle_config(**{"loop.total_steps": 600})
    full, _ = bench.cached_sb3_curve(long, tmp_path)
    short = apply_overrides(long, {"loop.total_steps": 300})
    cut, found = bench.cached_sb3_curve(short, tmp_path)
    assert fake_sb3.calls == 1 and found == bench.sb3_curve_path(tmp_path, long)
    assert cut == [row for row in full if row["env_step"] <= 300]
    longer = apply_overrides(long, {"loop.total_steps": 900})
    bench.cached_sb3_curve(longer, tmp_path)
    assert fake_sb3.calls == 2


@pytest.mark.parametrize(
    "change", [{"loop.seed": 1}, {"sac.batch_size": 64}, {"env.init_states": "mt1"}, {"eval.episodes": 3},
               {"env.hand_init": "metaworld"}, {"eval.starts": "training"}]
)
def test_any_setting_sb3_reads_gets_its_own_curve(tmp_path, fake_sb3, change):
    base = oracle_config()
    bench.cached_sb3_curve(base, tmp_path)
    changed = apply_overrides(base, change)
    assert changed != base, f"{change} is the base config's own value: pick another"
    assert bench.sb3_curve_path(tmp_path, changed) != bench.sb3_curve_path(tmp_path, base)
    bench.cached_sb3_curve(changed, tmp_path)
    assert fake_sb3.calls == 2


@pytest.mark.parametrize("run", ["fixed-nowarmup/button-press/oracle/seed0", "mt1/drawer-open/oracle/seed3",
                                 "mt1/door-close/oracle/seed1"])
def test_a_published_run_finds_its_published_sb3_curve(run):
    """Settings added after the curves were cached (env.hand_init, eval.starts) keep their names for the
    runs that predate them, so the README's --sb3-cache results/sb3-curves commands train nothing."""
    cfg = TrainConfig.load(RESULTS / run / "config.json")
    found = bench.find_cached_curve(RESULTS / "sb3-curves", cfg)
    assert found is not None and found.name.startswith(f"{cfg.env.task}-{cfg.env.init_states}-seed{cfg.loop.seed}-")
    assert found.name.endswith(f"-{cfg.loop.total_steps}.csv")
    varied = apply_overrides(cfg, {"eval.starts": "varied"})  # the same run evaluated from varied starts is another
    assert bench.find_cached_curve(RESULTS / "sb3-curves", varied) is None


def test_sb3_is_evaluated_from_the_runs_evaluation_starts(monkeypatch):
    made = []

    class Made(Exception):
        pass

    def make_env(task, seed, env, pool_seed=None):
        made.append(env)
        if len(made) == 2:  # the training env, then the evaluation env: enough to see both
            raise Made
        return None

    monkeypatch.setattr(bench, "make_env", make_env)
    cfg = oracle_config(**{"env.task": "drawer-open", "env.init_states": "fixed", "eval.starts": "varied"})
    with pytest.raises(Made):
        bench.sb3_curve(cfg)
    assert made[0].init_states == "fixed" and made[1] == evaluation_env_config(cfg.env, "varied")
    assert made[1].init_states == "random"


def test_a_settings_sb3_ignores_shares_the_curve(tmp_path, fake_sb3):
    base = oracle_config()
    bench.cached_sb3_curve(base, tmp_path)
    bench.cached_sb3_curve(apply_overrides(base, {"sac.huber": not base.sac.huber}), tmp_path)
    assert fake_sb3.calls == 1


def test_a_killed_training_leaves_no_curve_behind(tmp_path, monkeypatch):
    def killed(cfg, resume=None):
        raise KeyboardInterrupt

    monkeypatch.setattr(bench, "sb3_curve", killed)
    with pytest.raises(KeyboardInterrupt):
        bench.cached_sb3_curve(oracle_config(), tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_without_a_cache_nothing_is_written(tmp_path, fake_sb3, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bench.cached_sb3_curve(oracle_config(), None)
    bench.cached_sb3_curve(oracle_config(), None)
    assert fake_sb3.calls == 2 and list(tmp_path.iterdir()) == []


def write_run(path: Path, method: str = "oracle", finished: bool = True,
              successes: tuple[float, ...] = (0.0, 0.0, 1.0, 1.0, 1.0, 1.0)) -> Path:
    path.mkdir(parents=True)
    oracle_config(**{"loop.method": method}).save(path / "config.json")
    (path / "eval.csv").write_text(
        "env_step,iteration,success_rate,success_rate_final,mean_return,mean_final_progress,episodes\n"
        + "".join(f"{100 * i},{i - 1},{s},{s},0,0,1\n" for i, s in enumerate(successes, 1))
    )
    if finished:
        (path / "summary.json").write_text(json.dumps({}))
    return path


def run_main(monkeypatch, *argv: str) -> None:
    monkeypatch.setattr("sys.argv", ["oracle_vs_sb3.py", *argv])
    threads = torch.get_num_threads()
    try:
        bench.main()
    finally:
        torch.set_num_threads(threads)  # main() pins one thread; the rest of the suite keeps its own


def test_sb3_only_trains_for_an_unfinished_run_and_the_comparison_reuses_it(tmp_path, fake_sb3, monkeypatch, capsys):
    run = write_run(tmp_path / "run", finished=False)
    cache = tmp_path / "cache"
    run_main(monkeypatch, "--sb3-only", "--ours", str(run), "--sb3-cache", str(cache))
    assert fake_sb3.calls == 1 and len(list(cache.glob("*.csv"))) == 1
    with pytest.raises(SystemExit, match="not finished.*--sb3-only"):
        run_main(monkeypatch, "--ours", str(run), "--sb3-cache", str(cache))
    (run / "summary.json").write_text(json.dumps({"wall_seconds": {"sac": 1200.4, "eval": 34.2}}))
    capsys.readouterr()
    run_main(monkeypatch, "--ours", str(run), "--sb3-cache", str(cache))
    out = capsys.readouterr().out
    assert fake_sb3.calls == 1 and "curve read from" in out
    assert "seed 0: rankrl 1,235 s, SB3 read from the cache; steps to 50% success: rankrl 300, SB3 300" in out
    # rankrl first reaches 50 % at step 300; the fake SB3 (1/6, 2/6, ...) at step 300 too.
    assert "ratio (SB3 steps / rankrl steps to 50% success; mean over 1 of 1 seeds): 1.00x" in out
    assert "over 1 seeds" not in out  # one seed: its own line says it all


def test_the_ratio_says_which_threshold_each_seed_used(tmp_path, fake_sb3, monkeypatch, capsys):
    # the fake SB3 climbs 1/6, 2/6, ... per evaluation; seed 1's rankrl stays at 30 %, so seed 1 is compared at
    # the best both reach: 30 %, SB3 at step 200 (2/6), rankrl at 300
    reaches = write_run(tmp_path / "seed0")  # 50 % at step 300, like SB3
    stays_low = write_run(tmp_path / "seed1", successes=(0.0, 0.2, 0.3, 0.3, 0.3, 0.3))
    oracle_config(**{"loop.seed": 1}).save(stays_low / "config.json")
    run_main(monkeypatch, "--ours", str(reaches), str(stays_low), "--sb3-cache", str(tmp_path / "cache"))
    out = capsys.readouterr().out
    assert "steps to 50% success: rankrl 300, SB3 300" in out and "steps to 30% success: rankrl 300, SB3 200" in out
    assert ("ratio (SB3 steps / rankrl steps to 50% success, lowered to the best both reached where one stayed "
            "below 50%: 30% on seed 1; mean over 2 of 2 seeds): 0.83x") in out  # (1 + 200 / 300) / 2


def test_threshold_text():
    assert bench.threshold_text([(0, 0.5), (1, 0.5)]) == "50% success"
    assert bench.threshold_text([(0, 0.5), (3, 0.15), (4, 0.05)]) == (
        "50% success, lowered to the best both reached where one stayed below 50%: 15% on seed 3, 5% on seed 4")


def test_a_run_that_never_succeeds_is_bounded_by_sb3s_first_success(tmp_path, fake_sb3, monkeypatch, capsys):
    run = write_run(tmp_path / "run", successes=(0.0,) * 6)
    run_main(monkeypatch, "--ours", str(run), "--sb3-cache", str(tmp_path / "cache"))
    out = capsys.readouterr().out
    # the fake SB3 succeeds (1/6) at the first evaluation, step 100, of a 600-step run
    assert "first success: rankrl never, SB3 100" in out and "steps to 0%" not in out
    assert "ratio: below 0.17x" in out and "more than 6.0x SB3's steps to its first success" in out
    assert "undefined" not in out


def test_seeds_where_only_one_learner_succeeds_each_give_their_own_bound(tmp_path, monkeypatch, capsys):
    def sb3_succeeds_only_for_seed_1(cfg, resume=None):  # seed 0: never; seed 1: 1/6, 2/6, ... from step 100
        n = cfg.loop.total_steps // 100
        return curve(*[(i + 1) / n if cfg.loop.seed == 1 else 0.0 for i in range(n)], every=100)

    monkeypatch.setattr(bench, "sb3_curve", sb3_succeeds_only_for_seed_1)
    ahead = write_run(tmp_path / "seed0", successes=(0.0, 0.0, 0.2, 0.1, 0.0, 0.0))
    behind = write_run(tmp_path / "seed1", successes=(0.0,) * 6)
    config = oracle_config(**{"loop.seed": 1})
    config.save(behind / "config.json")
    run_main(monkeypatch, "--ours", str(ahead), str(behind), "--no-cache")
    out = capsys.readouterr().out
    assert "seed 0: rankrl time not recorded, SB3" in out and "first success: rankrl 300, SB3 never" in out
    assert "first success: rankrl never, SB3 100" in out
    # 600 steps: SB3 needs more than 600 / 300 = 2x rankrl's steps on seed 0, rankrl more than 6x SB3's on seed 1
    assert "ratio: above 2.00x on 1 seed(s)" in out and "ratio: below 0.17x on 1 seed(s)" in out
    assert "mean over" not in out and "undefined" not in out
    assert "over 2 seeds: rankrl first on 1, SB3 first on 1, level on 0, neither succeeded on 0" in out
    assert "sign test over the 2 seed(s) one learner led: p = 1.000" in out
    assert "no paired t-test (the same difference on every seed)" in out  # every return here is 0


def test_runs_of_different_lengths_are_each_compared_over_their_own(tmp_path, monkeypatch, capsys):
    def sb3_never_succeeds(cfg, resume=None):
        return curve(*[0.0] * (cfg.loop.total_steps // 100), every=100)

    monkeypatch.setattr(bench, "sb3_curve", sb3_never_succeeds)
    long = write_run(tmp_path / "seed0", successes=(0.0, 0.0, 0.2, 0.1, 0.0, 0.0))  # 600 steps
    short = write_run(tmp_path / "seed1", successes=(0.0, 0.0, 0.5))
    oracle_config(**{"loop.seed": 1, "loop.total_steps": 300}).save(short / "config.json")
    run_main(monkeypatch, "--ours", str(long), str(short), "--no-cache")
    out = capsys.readouterr().out
    assert "300 to 600 steps (each run's own)" in out
    # both first succeed at step 300: 600 / 300 = 2x on the long run, 300 / 300 = 1x on the short one
    assert "ratio: above 1.00x on 2 seed(s): rankrl succeeded and SB3 never did in 300 steps" in out


def with_returns(rows: list[dict[str, float]], *returns: float) -> list[dict[str, float]]:
    return [{**row, "mean_return": r} for row, r in zip(rows, returns)]


def test_who_was_first_on_a_seed():
    assert bench.first_learner(curve(0.0, 1.0), curve(0.0, 0.0, 1.0)) == "rankrl"
    assert bench.first_learner(curve(0.0, 0.0), curve(0.0, 0.5)) == "SB3"
    assert bench.first_learner(curve(0.0, 0.2), curve(0.0, 0.0)) == "rankrl"  # SB3 never succeeded
    assert bench.first_learner(curve(1.0, 1.0), curve(0.6, 0.0)) == "level"
    assert bench.first_learner(curve(0.0, 0.0), curve(0.0, 0.0)) == "neither"


def test_the_summary_over_seeds_counts_firsts_and_pairs_the_returns_by_seed():
    curves = [
        (with_returns(curve(1.0, 1.0), 100, 200), with_returns(curve(0.0, 1.0), 0, 0)),
        (with_returns(curve(0.0, 1.0), 300, 400), with_returns(curve(0.0, 0.0), 100, 100)),
        (with_returns(curve(0.0, 0.0), 0, 0), with_returns(curve(0.0, 0.0), 0, 0)),
    ]
    text = "\n".join(bench.seed_summary(curves))
    assert "over 3 seeds: rankrl first on 2, SB3 first on 0, level on 0, neither succeeded on 1" in text
    assert "sign test over the 2 seed(s) one learner led: p = 0.500" in text  # 2 of 2 heads: P = 2 * 1/4
    # rankrl succeeded on seeds 0 and 1, SB3 on seed 0 only: the table [[2, 1], [1, 2]] has p = 1
    assert "succeeded at some evaluation: rankrl on 2 of 3 seeds, SB3 on 1 of 3 (Fisher's exact test p = 1.000)" in text
    # per step, the mean over seeds: rankrl (100 + 300 + 0) / 3 at 10k, (200 + 400 + 0) / 3 at 20k
    assert "  10000       133        33" in text and "  20000       200        33" in text
    # per seed, rankrl 150, 350, 0 against 0, 100, 0; differences 150, 250, 0 (mean 133, sd 126)
    # give t = 1.84 on 2 df, two-sided p = 0.208
    assert "rankrl 167 ± 101, SB3 33 ± 33; paired t-test p = 0.208" in text


def test_the_count_of_seeds_that_ever_succeeded_is_tested_with_fishers_exact_test():
    never, always = with_returns(curve(0.0, 0.0), 1, 2), with_returns(curve(0.0, 1.0), 1, 3)
    text = "\n".join(bench.seed_summary([(never, always)] * 4))
    # [[0, 4], [4, 0]]: of the C(8, 4) = 70 ways to split eight seeds, two are as extreme
    assert "rankrl on 0 of 4 seeds, SB3 on 4 of 4 (Fisher's exact test p = 0.029)" in text
    assert "over 4 seeds: rankrl first on 0, SB3 first on 4" in text


def test_the_return_summary_uses_only_the_evaluations_every_seed_has():
    curves = [(with_returns(curve(0.0, 0.0, 0.0), 1, 2, 900), with_returns(curve(0.0, 0.0, 0.0), 1, 1, 0)),
              (with_returns(curve(0.0, 0.0), 3, 5), with_returns(curve(0.0, 0.0), 2, 2))]
    text = "\n".join(bench.seed_summary(curves))
    assert "over all 2 evaluations" in text and "30000" not in text
    assert "sign test" not in text  # nobody led on any seed
    assert "rankrl on 0 of 2 seeds, SB3 on 0 of 2" in text


def test_bad_arguments_are_refused_with_the_reason(tmp_path, fake_sb3, monkeypatch):
    with pytest.raises(SystemExit):
        run_main(monkeypatch, "--sb3-only")
    with pytest.raises(SystemExit, match="a pl run; the comparison needs an Oracle run"):
        run_main(monkeypatch, "--ours", str(write_run(tmp_path / "pl", method="pl")))
    with pytest.raises(SystemExit, match="no config.json"):
        run_main(monkeypatch, "--ours", str(tmp_path / "missing"))
    with pytest.raises(SystemExit, match="ran only 600"):
        run_main(monkeypatch, "--ours", str(write_run(tmp_path / "oracle")), "--steps", "900")
    assert fake_sb3.calls == 0


@pytest.mark.parametrize(("argv", "named"), [
    (["--task", "drawr-open"], "env.task"),
    (["--task", "cartpole", "--init-states", "fixed"], "env.init_states"),
])
def test_a_bad_setting_is_one_line_before_any_training(argv, named):
    """From the command line: exit status 2 and the field's name, not a traceback after rankrl's run."""
    script = Path(__file__).resolve().parents[1] / "benchmarks" / "oracle_vs_sb3.py"
    done = subprocess.run([sys.executable, str(script), *argv, "--steps", "1000"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr[-2000:]
    assert done.stderr.startswith(f"error: invalid value for {named}") and done.stderr.count("\n") == 1


def test_sb3_really_trains_and_its_curve_is_cached(tmp_path, capsys):
    cfg = oracle_config(
        **{"env.task": "cartpole", "loop.total_steps": 200, "env.max_episode_steps": 50, "sac.batch_size": 16}
    )
    rows, found = bench.cached_sb3_curve(cfg, tmp_path)
    assert found is None
    assert [row["env_step"] for row in rows] == [100.0, 200.0]
    assert all(0.0 <= row["success_rate"] <= 1.0 for row in rows)
    progress = [line for line in capsys.readouterr().out.splitlines() if line.startswith("SB3, seed 0:")]
    assert [line.split(":")[1].split(" steps")[0].strip() for line in progress] == ["100 / 200", "200 / 200"]
    again, found = bench.cached_sb3_curve(cfg, tmp_path)
    assert found is not None and again == rows


def tiny_sb3_config():
    return oracle_config(
        **{"env.task": "cartpole", "loop.total_steps": 200, "env.max_episode_steps": 50, "sac.batch_size": 16}
    )


def test_a_killed_sb3_run_resumes_from_its_last_evaluation(tmp_path, monkeypatch, capsys):
    cfg = tiny_sb3_config()
    save = bench.save_resume_point

    def save_then_die(*args, **kwargs):
        save(*args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(bench, "save_resume_point", save_then_die)
    with pytest.raises(KeyboardInterrupt):
        bench.cached_sb3_curve(cfg, tmp_path)
    folder = bench.sb3_resume_folder(tmp_path, cfg)
    assert not bench.sb3_curve_path(tmp_path, cfg).exists()
    point = bench.latest_resume_point(folder)
    assert point is not None and point.name == "step-000000100"
    killed_rows = json.loads((point / "state.json").read_text())["rows"]
    assert [row["env_step"] for row in killed_rows] == [100.0]
    capsys.readouterr()

    monkeypatch.setattr(bench, "save_resume_point", save)
    rows, found = bench.cached_sb3_curve(cfg, tmp_path)
    out = capsys.readouterr().out
    assert found is None and "resumed at 100 / 200 steps" in out
    # only the second half was trained again: one evaluation, at 200
    progress = [line for line in out.splitlines() if line.startswith("SB3, seed 0:") and "success" in line]
    assert [line.split(":")[1].split(" steps")[0].strip() for line in progress] == ["200 / 200"]
    assert [row["env_step"] for row in rows] == [100.0, 200.0] and rows[0] == killed_rows[0]
    # the curve is written and the resume points, weights and buffer, are gone
    assert bench.sb3_curve_path(tmp_path, cfg).is_file() and not folder.exists()


def test_a_resumed_model_carries_its_steps_buffer_and_weights(tmp_path):
    from stable_baselines3 import SAC as SB3SAC

    from rankrl.envs import make_env

    cfg = tiny_sb3_config()
    env = make_env(cfg.env.task, 0, cfg.env)
    model = SB3SAC("MlpPolicy", env, batch_size=16, learning_starts=10, seed=0, device="cpu",
                   policy_kwargs={"net_arch": [8]})
    model.learn(60)
    point = bench.save_resume_point(tmp_path, model, [{"env_step": 50.0}], 1.5)
    loaded, rows, seconds = bench.load_resume_point(point, make_env(cfg.env.task, 0, cfg.env))
    assert loaded.num_timesteps == 60 and loaded.replay_buffer.size() == model.replay_buffer.size() == 60
    assert rows == [{"env_step": 50.0}] and seconds == 1.5
    for a, b in zip(model.policy.parameters(), loaded.policy.parameters()):
        assert torch.equal(a, b)
    assert torch.equal(model.log_ent_coef, loaded.log_ent_coef)


def test_a_half_written_resume_point_is_passed_over(tmp_path):
    (tmp_path / "step-000000100").mkdir()
    (tmp_path / "step-000000100" / "state.json").write_text("{}")
    (tmp_path / "step-000000200").mkdir()  # killed before its state.json: incomplete
    assert bench.latest_resume_point(tmp_path) == tmp_path / "step-000000100"
    assert bench.latest_resume_point(tmp_path / "missing") is None
