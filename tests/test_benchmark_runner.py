"""The benchmark runner and its report: the plan's order, one CSV per run, resume, rliable's aggregate."""

import csv
import os
import socket
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest
import torch as th

from benchmarks import aggregation, checkpoint, claims, report, run
from benchmarks.suites import SUITES, Suite, Variant, variant_names
from sb3_maxent import SACD

th.set_num_threads(1)


def test_plan_goes_part_by_part_then_seed_by_seed():
    jobs = run.plan("pybullet", None, None, None, None)
    suite = SUITES["pybullet"]
    assert len(jobs) == len(suite.tasks) * len(suite.variants) * 5
    first_part = set(suite.parts[0])
    n_first = len(suite.tasks) * len(first_part) * 5
    assert all(job.variant in first_part for job in jobs[:n_first])  # SB3 SAC, ERE, PER+ERE first
    assert [job.seed for job in jobs[: len(suite.tasks) * 3]] == [0] * (len(suite.tasks) * 3)  # seed 0 complete first
    assert {job.steps for job in jobs} == {100_000}
    discrete = run.plan("discrete", None, None, None, None)
    assert sorted({j.seed for j in discrete if j.env_id == "LunarLander-v3"}) == [0, 1, 2]
    assert sorted({j.seed for j in discrete if j.env_id == "Acrobot-v1"}) == [0, 1, 2, 3, 4]
    with pytest.raises(ValueError, match="unknown variants"):
        run.plan("pybullet", None, ["SAC++"], None, None)
    with pytest.raises(ValueError, match="unknown tasks"):
        run.plan("pybullet", ["CartPole-v1"], None, None, None)


def test_a_run_writes_its_curve_and_a_finished_run_is_never_repeated(tmp_path, capsys):
    argv = ["--suite", "discrete", "--envs", "CartPole-v1", "--variants", "SACD", "--seeds", "3"]
    argv += ["--steps", "1200", "--eval-freq", "600", "--eval-episodes", "2", "--out", str(tmp_path)]
    assert run.main(argv) == 0
    path = tmp_path / "CartPole-v1" / "sacd" / "seed3_1200.csv"
    with open(path, newline="") as file:
        rows = list(csv.DictReader(file))
    assert [int(r["step"]) for r in rows] == [600, 1200]
    assert rows[-1]["variant"] == "SACD" and rows[-1]["seed"] == "3"
    assert float(rows[-1]["env_steps_per_cpu_second"]) > 0 and float(rows[-1]["cpu_seconds"]) > 0
    assert rows[-1]["cpu"] == run.cpu_model() != ""  # speeds compare only runs on one kind of CPU
    # SACD has learned after 1000 steps: the diagnostics are in the last row
    for key in ("q_mean", "target_q_mean", "entropy", "target_entropy", "ent_coef"):
        assert np.isfinite(float(rows[-1][key])), key
    mtime = path.stat().st_mtime_ns
    capsys.readouterr()
    assert run.main(argv) == 0
    assert "1 done, 0 to run" in capsys.readouterr().out
    assert path.stat().st_mtime_ns == mtime
    assert not list(tmp_path.rglob("*.tmp"))


def _fake_run(folder, suite, variant, env_id, seed, steps, returns, cpu="", speed=100, fields=None, **logged):
    """One run's CSV; ``cpu`` is one CPU for every row, or a list of one per row (a run resumed elsewhere);
    ``logged`` are the diagnostics of its last row; ``fields`` the CSV's columns, if not the runner's."""
    cpus = [cpu] * len(returns) if isinstance(cpu, str) else cpu
    path = run.Job(suite, variant, env_id, seed, steps).path(folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=fields or run.FIELDS, extrasaction="ignore")
        writer.writeheader()
        for i, value in enumerate(returns):
            writer.writerow(
                (logged if i == len(returns) - 1 else {})
                | dict(
                    suite=suite,
                    variant=variant,
                    env_id=env_id,
                    seed=seed,
                    n_timesteps=steps,
                    step=(i + 1) * 5000,
                    return_mean=value,
                    return_std=0,
                    cpu_seconds=1,
                    env_steps_per_cpu_second=speed,
                    wall_seconds=1,
                    cpu=cpus[i],
                )
            )


def test_a_bf16_run_is_not_made_where_bfloat16_has_no_hardware(tmp_path, monkeypatch, capsys):
    """Without AMX or AVX-512 BF16, precision="bf16" trains in float32 (it warns and goes on), so the runner would
    record a float32 run under the bf16 row's name: it starts no such run, and a direct call refuses."""
    monkeypatch.setattr(run, "bf16_is_fast", lambda device: False)
    argv = ["--suite", "precision", "--seeds", "0", "--steps", "300", "--eval-freq", "300", "--eval-episodes", "1"]
    assert run.main([*argv, "--out", str(tmp_path), "--variants", "MaxEntSAC bf16"]) == 0
    out = capsys.readouterr().out
    assert "MaxEntSAC bf16 seed 0: not started: " in out and "so a bf16 run would train in float32" in out
    assert not list(tmp_path.rglob("*.csv")) and not list(tmp_path.rglob("*.claim"))
    job = run.Job("precision", "MaxEntSAC bf16", "Pendulum-v1", 0, 300)
    with pytest.raises(RuntimeError, match="neither AMX nor AVX-512 BF16"):
        run.run_job(job, tmp_path, 300, 1)
    assert run.not_runnable_here(run.Job("precision", "SB3 SAC", "Pendulum-v1", 0, 300)) is None


def test_one_model_name_of_two_cpu_generations_is_recorded_as_two_cpus():
    """Speeds compare only runs on one kind of CPU, and "AMD EPYC" named an EPYC with AVX2 only and a Zen 5 with
    AVX-512 BF16: the family, model and widest vector instructions tell them apart."""
    zen3 = "processor\t: 0\nmodel name\t: AMD EPYC\ncpu family\t: 25\nmodel\t\t: 1\nflags\t\t: fpu sse avx avx2\n\n"
    zen5 = zen3.replace("25", "26").replace(": 1\n", ": 2\n").replace("avx2", "avx2 avx512f avx512_bf16")
    sapphire = "model name\t: Intel Xeon\ncpu family\t: 6\nmodel\t\t: 143\nflags\t\t: avx2 avx512f amx_tile\n"
    assert run.cpu_model(zen3) == "AMD EPYC (family 25 model 1, AVX2)"
    assert run.cpu_model(zen5 + zen3) == "AMD EPYC (family 26 model 2, AVX-512 BF16)"  # the first processor's
    assert run.cpu_model(sapphire) == "Intel Xeon (family 6 model 143, AMX)"
    assert run.cpu_model("model name\t: Some CPU\n") == "Some CPU"
    assert run.cpu_model("") != ""


def test_the_task_table_says_which_cpus_its_speeds_come_from(tmp_path):
    _fake_run(tmp_path, "precision", "SB3 SAC", "Pendulum-v1", 0, 20_000, [-1200, -150], cpu="Xeon", speed=200)
    _fake_run(tmp_path, "precision", "SB3 SAC", "Pendulum-v1", 1, 20_000, [-1200, -150], cpu="EPYC", speed=90)
    _fake_run(tmp_path, "precision", "SB3 SAC", "Pendulum-v1", 2, 20_000, [-1200, -150], cpu="EPYC", speed=110)
    _fake_run(tmp_path, "precision", "SB3 SAC", "Pendulum-v1", 3, 20_000, [-1200, -150], speed=150)
    text = report.task_tables(aggregation.read_runs(tmp_path), "precision")
    assert "Runs: 2 on EPYC; 1 on Xeon; 1 on a CPU not recorded." in text
    # the speed column keeps each kind of CPU apart: no median mixes a slow CPU's runs with a fast one's
    assert "| 150 (CPU not recorded, 1); 100 (EPYC, 2); 200 (Xeon, 1) |" in text
    # a run resumed on another kind of CPU (the CPU is recorded per row): its speed joins no CPU's median
    _fake_run(tmp_path, "precision", "SB3 SAC", "Pendulum-v1", 4, 20_000, [-1200, -150], ["EPYC", "Xeon"], 95)
    text = report.task_tables(aggregation.read_runs(tmp_path), "precision")
    assert "1 on several CPUs (EPYC + Xeon)" in text and "100 (EPYC, 2)" in text


def test_the_diagnostics_table_gives_each_seeds_last_logged_values(tmp_path):
    """Issue 18's diagnostics, as each run logged them at its last evaluation: a value per seed in seed order, a dash
    where a run does not log one, and a variant that logs none (DQN) named under the table, not given a row."""
    for seed, q, entropy, alpha in ((1, 80.5, 0.3228, 0.4221), (0, -100.12, 0.6641, 0.00044)):
        logged = dict(q_mean=q, target_q_mean=q + 0.5, entropy=entropy, target_entropy=0.3466, ent_coef=alpha)
        _fake_run(tmp_path, "discrete", "SACD", "CartPole-v1", seed, 50_000, [100, 200], **logged)
        _fake_run(tmp_path, "discrete", "DQN", "CartPole-v1", seed, 50_000, [100, 200])
    _fake_run(tmp_path, "discrete", "SoftDQN", "CartPole-v1", 0, 50_000, [100, 200], entropy=0.0125, ent_coef=0.01)
    # a CSV older than the diagnostics, without their columns: its variant logs none of them
    old_fields = [f for f in run.FIELDS if f not in aggregation.DIAGNOSTICS]
    _fake_run(tmp_path, "discrete", "QR-DQN", "CartPole-v1", 0, 50_000, [100, 200], fields=old_fields)
    text = report.diagnostics_tables(aggregation.read_runs(tmp_path), "discrete")
    assert "| variant | seeds | mean Q | mean target Q | entropy | target entropy | ent_coef |" in text
    assert "| SACD | 0, 1 | -100.1, 80.5 | -99.62, 81 | 0.6641, 0.3228 | 0.3466, 0.3466 | 0.00044, 0.4221 |" in text
    assert "| SoftDQN | 0 | — | — | 0.0125 | — | 0.01 |" in text
    assert "DQN and QR-DQN log none of them." in text and "| DQN |" not in text
    assert "Acrobot-v1" not in text  # no run there
    assert report.diagnostics_tables(aggregation.read_runs(tmp_path), "precision") == ""


def test_one_set_of_runs_gets_one_interval_wherever_it_is_shown():
    # rliable's stratified bootstrap draws from numpy's global generator, not the one it is given: the same
    # five runs read 662.7 and 660.1 as their lower bound on two tables of one page before the reseed
    finals = [699.5, 812.4, 684.2, 808.8, 622.9]
    first = aggregation.mean_ci(finals)
    np.random.random(17)  # whatever ran in between
    assert aggregation.mean_ci(finals) == first
    assert first[0] == pytest.approx(725.56) and first[1] < first[0] < first[2]


def test_report_normalises_pairs_runs_and_aggregates_with_rliable(tmp_path):
    suite = SUITES["discrete"]
    random_scores = {"CartPole-v1": 20.0, "Acrobot-v1": -500.0, "LunarLander-v3": -180.0}
    # hand-computed normalisation: (return - random) / (reference - random)
    assert aggregation.normalise(260.0, "CartPole-v1", suite, random_scores) == pytest.approx(0.5)
    assert aggregation.normalise(-76.6, "Acrobot-v1", suite, random_scores) == pytest.approx(1.0)
    for seed in range(5):
        _fake_run(tmp_path, "discrete", "DQN", "CartPole-v1", seed, 50_000, [100, 260])
        _fake_run(tmp_path, "discrete", "SACD", "CartPole-v1", seed, 50_000, [200, 500])
    _fake_run(tmp_path, "discrete", "SACD", "Acrobot-v1", 0, 100_000, [-500, -100])  # DQN has no Acrobot run
    runs = aggregation.read_runs(tmp_path)
    assert len(runs) == 11
    matrices, tasks, seeds = aggregation.paired_matrix(runs, suite, ["DQN", "SACD"], random_scores)
    assert tasks == ["CartPole-v1"] and seeds == [0, 1, 2, 3, 4]  # only the paired task
    assert matrices["SACD"].shape == (5, 1) and matrices["SACD"][0, 0] == pytest.approx(1.0)
    text, _ = report.aggregate(runs, "discrete", random_scores)
    assert "| SACD | 1.000 [1.000, 1.000]" in text
    assert "| DQN | 0.500 [0.500, 0.500]" in text
    assert "1.00 [1.00, 1.00]" in text  # SACD beats DQN on every pair: P(SACD > DQN) = 1
    assert "normalised final return" in text and "AUC" not in text  # no discrete verdict reads the AUC
    assert "AUC" in report.task_tables(runs, "discrete")
    assert variant_names(suite, None)[0] == "DQN"


def test_verdicts_follow_one_rule_and_wait_for_the_whole_grid(tmp_path):
    suite = SUITES["discrete"]
    random_scores = {"CartPole-v1": 20.0, "Acrobot-v1": -500.0, "LunarLander-v3": -180.0}
    for env_id, seeds in suite.seeds.items():
        for seed in seeds:
            steps = suite.tasks[env_id]
            low = random_scores[env_id]
            _fake_run(tmp_path, "discrete", "DQN", env_id, seed, steps, [low, low + 10 + seed])
            _fake_run(tmp_path, "discrete", "SACD", env_id, seed, steps, [low, low + 100 + seed])  # ahead on all
            _fake_run(tmp_path, "discrete", "QR-DQN", env_id, seed, steps, [low, low + 10 + (seed * 7) % 5])
    _fake_run(tmp_path, "discrete", "SoftDQN", "CartPole-v1", 0, 50_000, [20, 500])  # 12 of 13 runs missing
    text = report.verdicts(aggregation.read_runs(tmp_path), "discrete", random_scores)
    sacd = next(line for line in text.splitlines() if line.startswith("- **SACD**"))
    assert "**ahead of** DQN" in sacd and "P(SACD > DQN) = 1.00 [1.00, 1.00]" in sacd
    assert "Ahead on CartPole-v1, Acrobot-v1, LunarLander-v3; behind on no task." in sacd
    # 5 seeds on CartPole and Acrobot, 3 on LunarLander: the 3 tasks at seeds 0-2, then the two at all 5, not cut
    assert "over 3 tasks and 3 seeds" in sacd
    assert "On CartPole-v1 and Acrobot-v1 at all their 5 seeds it is ahead of DQN: P = 1.00 [1.00, 1.00]." in sacd
    runs = aggregation.read_runs(tmp_path)
    aggregate, _ = report.aggregate(runs, "discrete", random_scores, ["DQN", "SACD", "QR-DQN"])
    assert "Tasks: CartPole-v1, Acrobot-v1, LunarLander-v3; seeds 0, 1, 2 (3 per task, paired)" in aggregate
    assert "at all of them: CartPole-v1, Acrobot-v1; seeds 0, 1, 2, 3, 4 (5 per task, paired)" in aggregate
    assert aggregate.count("| SACD | ") == 2 and "has more paired seeds" not in aggregate
    assert aggregation.wider_tasks(runs, ["DQN", "SACD"], ["CartPole-v1", "Acrobot-v1"], [0, 1, 2, 3, 4]) == []
    assert "without" not in aggregate  # every variant has every task
    # QR-DQN without LunarLander, then with 2 of its 3 seeds there, narrows the table to the tasks and seeds it has;
    # the others are then shown on every run of DQN: the three tasks at seeds 0-2
    for seed in suite.seeds["LunarLander-v3"]:
        run.Job("discrete", "QR-DQN", "LunarLander-v3", seed, 200_000).path(tmp_path).unlink()
    names = ["DQN", "SACD", "QR-DQN"]
    for seeds, gap, pairing, tables in (
        ((), "no run on LunarLander-v3 yet", "CartPole-v1, Acrobot-v1; seeds 0, 1, 2, 3, 4 (5", 2),
        (
            (0, 1),
            "seeds 0, 1 of 3 on LunarLander-v3 so far",
            "CartPole-v1, Acrobot-v1, LunarLander-v3; seeds 0, 1 (2",
            3,
        ),
    ):
        for seed in seeds:
            _fake_run(tmp_path, "discrete", "QR-DQN", "LunarLander-v3", seed, 200_000, [-180, -170 + (seed * 7) % 5])
        runs = aggregation.read_runs(tmp_path)
        assert aggregation.variants_with_every_run(runs, suite, names) == (["DQN", "SACD"], {"QR-DQN": [gap]})
        aggregate, _ = report.aggregate(runs, "discrete", random_scores, names)
        assert aggregate.startswith(f"Tasks: {pairing}")
        assert (
            f"The same on every task of DQN, without QR-DQN ({gap}): CartPole-v1, Acrobot-v1, LunarLander-v3; seeds "
            "0, 1, 2 (3 per task, paired)." in aggregate
        )
        assert aggregate.count("| SACD | ") == tables and aggregate.count("| QR-DQN | ") == tables - 1
        last = aggregate.splitlines()[-1]  # the three-task table's last row: SACD ahead of DQN on every pair
        assert last.startswith("| SACD | ") and last.endswith("| 1.00 [1.00, 1.00] |")
    assert report._few_seeds([0, 1, 2], suite) == ""
    assert report._few_seeds([0], suite) == (
        " **Only 1 seed per task so far: the intervals and probabilities are not yet meaningful** (the plan is 5 "
        "seeds on CartPole-v1 and Acrobot-v1, 3 seeds on LunarLander-v3)."
    )
    two = report._few_seeds([0, 1], SUITES["pybullet"])
    assert two.startswith(" **Only 2 seeds per task") and two.endswith("(the plan is 5 seeds).")
    # a variant's intervals do not depend on the other variants of its table; its P is the one its verdict reads
    scores = {name: np.random.default_rng(i).normal(size=(5, 3)) for i, name in enumerate(["base", "a", "b"])}
    both, _ = report._aggregate_table(scores, ["base", "a", "b"], "base")
    alone, _ = report._aggregate_table({k: scores[k] for k in ("base", "b")}, ["base", "b"], "base")
    assert both[-1] == alone[-1] and both[2] == alone[2]
    point, (low, high) = aggregation.probability_of_improvement(scores, "b", "base")
    assert both[-1].endswith(f"| {point:.2f} [{low:.2f}, {high:.2f}] |") and low < point < high
    assert "- **SoftDQN**" in text and "Verdict pending: 12 planned runs" in text
    assert "QR-DQN" not in text  # no claim of its own: rl_zoo3's tuned baseline variant
    # the same returns in another seed order: the interval crosses 0.5
    for seed in range(5):
        _fake_run(tmp_path, "precision", "SB3 SAC", "Pendulum-v1", seed, 20_000, [-1200, -150 - 10 * seed])
        _fake_run(tmp_path, "precision", "MaxEntSAC bf16", "Pendulum-v1", seed, 20_000, [-1200, -150 - 30 * seed % 50])
    text = report.verdicts(aggregation.read_runs(tmp_path), "precision", {"Pendulum-v1": -1200.0})
    assert "**not told apart from** SB3 SAC" in text and "Ahead on no task; behind on no task." in text


def test_a_borrowed_variant_runs_once_and_serves_both_suites(tmp_path, monkeypatch):
    """A suite that compares a variant with another suite's (a tuned entry against the default) borrows that
    suite's runs: its jobs are the lender's, so a run is made once, and the report reads it for both."""
    lender = SUITES["discrete"]
    tuned = Variant(SACD, zoo_entry=("sacd", None), claim="the tuned entry beats the default")
    borrower = Suite(
        tasks={"CartPole-v1": 50_000},
        variants={"SACD": lender.variants["SACD"], "SACD tuned": tuned},
        seeds={"CartPole-v1": [0, 1]},
        baseline="SACD",
        reference=lender.reference,
        reference_label=lender.reference_label,
        parts=[["SACD", "SACD tuned"]],
        borrowed={"SACD": "discrete"},
    )
    monkeypatch.setitem(SUITES, "tuning", borrower)
    jobs = run.plan("tuning", None, None, None, None)
    assert [(job.suite, job.variant, job.seed) for job in jobs] == [
        ("discrete", "SACD", 0), ("tuning", "SACD tuned", 0), ("discrete", "SACD", 1), ("tuning", "SACD tuned", 1)
    ]  # fmt: skip
    assert jobs[0] in run.plan("discrete", None, None, None, None)  # the same job, the same CSV
    for seed in (0, 1):
        _fake_run(tmp_path, "discrete", "SACD", "CartPole-v1", seed, 50_000, [100, 300])
        _fake_run(tmp_path, "tuning", "SACD tuned", "CartPole-v1", seed, 50_000, [100, 400 + seed])
    runs = aggregation.read_runs(tmp_path)
    tuning = aggregation.runs_of(runs, "tuning")
    assert (
        sorted((r["variant"], r["suite"]) for r in tuning) == [("SACD", "tuning")] * 2 + [("SACD tuned", "tuning")] * 2
    )
    assert len(aggregation.runs_of(runs, "discrete")) == 2  # the lender's own
    text, _ = report.aggregate(tuning, "tuning", {"CartPole-v1": 20.0})
    assert "| SACD tuned |" in text and "1.00 [1.00, 1.00]" in text  # ahead on both seeds
    # a borrowed variant must be the lender's at the same settings and budgets
    monkeypatch.setitem(SUITES, "tuning", replace(borrower, tasks={"CartPole-v1": 20_000}))
    with pytest.raises(ValueError, match="borrowed from suite 'discrete'"):
        run.plan("tuning", None, None, None, None)


def test_each_part_is_aggregated_apart_so_a_part_under_way_narrows_no_other(tmp_path):
    """bf16 (part 3) has runs on two of the four PyBullet tasks: part 1's aggregate still pairs all four."""
    suite = SUITES["pybullet"]
    random_scores = dict.fromkeys(suite.tasks, 0.0)
    for env_id in suite.tasks:
        for seed in (0, 1, 2):
            _fake_run(tmp_path, "pybullet", "SB3 SAC", env_id, seed, 100_000, [0, 100 + seed])
            _fake_run(tmp_path, "pybullet", "MaxEntSAC ERE", env_id, seed, 100_000, [0, 200 + seed])
    for env_id in ("HalfCheetahBulletEnv-v0", "HopperBulletEnv-v0"):
        for seed in (0, 1, 2):
            _fake_run(tmp_path, "pybullet", "MaxEntSAC bf16", env_id, seed, 100_000, [0, 100 + seed])
    runs = aggregation.read_runs(tmp_path)
    groups = report.comparisons(runs, "pybullet")
    assert groups == [(1, ["SB3 SAC", "MaxEntSAC ERE"]), (3, ["SB3 SAC", "MaxEntSAC bf16"])]  # part 2: no run yet
    first, _ = report.aggregate(runs, "pybullet", random_scores, groups[0][1])
    assert first.startswith(f"Tasks: {', '.join(suite.tasks)}; seeds 0, 1, 2") and "bf16" not in first
    assert "uses the AUC instead" in first  # ERE's verdict reads the AUC, this table the final return
    third, _ = report.aggregate(runs, "pybullet", random_scores, groups[1][1])
    assert third.startswith("Tasks: HalfCheetahBulletEnv-v0, HopperBulletEnv-v0;") and "ERE" not in third
    assert "AUC" not in third  # bf16's claim is on the final return
    # part 2 under way: seed 0 on three tasks, seed 1 on two; the wider table's 2 seeds carry the warning too
    for env_id, seeds in (
        ("HalfCheetahBulletEnv-v0", (0, 1)),
        ("HopperBulletEnv-v0", (0, 1)),
        ("Walker2DBulletEnv-v0", (0,)),
    ):
        for seed in seeds:
            _fake_run(tmp_path, "pybullet", "SQL", env_id, seed, 100_000, [0, 150 + seed])
    second, _ = report.aggregate(aggregation.read_runs(tmp_path), "pybullet", random_scores, ["SB3 SAC", "SQL"])
    wide = next(line for line in second.splitlines() if line.startswith("The same on the tasks with more seeds"))
    assert wide.startswith(
        "The same on the tasks with more seeds, at all of them: HalfCheetahBulletEnv-v0, HopperBulletEnv-v0; seeds 0"
    )
    assert wide.endswith(
        "(2 per task, paired). **Only 2 seeds per task so far: the intervals and probabilities are "
        "not yet meaningful** (the plan is 5 seeds)."
    )
    for seed in (0, 1, 2):  # the tuned entry's claim is on the final return; its baseline's (ERE's) is not
        _fake_run(tmp_path, "tuning", "MaxEntSAC ERE tuned", "HalfCheetahBulletEnv-v0", seed, 100_000, [0, 300])
    tuning, _ = report.aggregate(
        aggregation.runs_of(aggregation.read_runs(tmp_path), "tuning"), "tuning", random_scores
    )
    assert "| MaxEntSAC ERE tuned |" in tuning and "AUC" not in tuning
    # the same runs serve the two-task precision suite, which borrows both variants: its jobs are the pybullet
    # suite's, and its verdict waits for those two tasks only (2 seeds of each are missing here)
    jobs = run.plan("precision_pybullet", None, None, None, None)
    borrowed_jobs = [job for job in jobs if job.variant != "MaxEntSAC fp32"]
    assert len(borrowed_jobs) == 20 and {job.suite for job in borrowed_jobs} == {"pybullet"}
    assert set(borrowed_jobs) <= set(run.plan("pybullet", None, None, None, None))
    assert {job.suite for job in jobs if job.variant == "MaxEntSAC fp32"} == {"precision_pybullet"}  # its own row
    borrowed = aggregation.runs_of(runs, "precision_pybullet")
    assert len(borrowed) == 12  # SB3 SAC's and bf16's runs on the two tasks; not SB3 SAC's on Walker2D and Ant
    assert "Verdict pending: 8 planned runs" in report.verdicts(borrowed, "precision_pybullet", random_scores)
    # one run short of the verdict: the count and its verb agree
    for env_id, seeds in (("HalfCheetahBulletEnv-v0", (3, 4)), ("HopperBulletEnv-v0", (3,))):
        for seed in seeds:
            _fake_run(tmp_path, "pybullet", "MaxEntSAC bf16", env_id, seed, 100_000, [0, 100 + seed])
    for env_id in ("HalfCheetahBulletEnv-v0", "HopperBulletEnv-v0"):
        for seed in (3, 4):
            _fake_run(tmp_path, "pybullet", "SB3 SAC", env_id, seed, 100_000, [0, 100 + seed])
    borrowed = aggregation.runs_of(aggregation.read_runs(tmp_path), "precision_pybullet")
    pending = report.verdicts(borrowed, "precision_pybullet", random_scores)
    assert "Verdict pending: 1 planned run of it and SB3 SAC is not done." in pending


def test_a_claimed_run_is_left_to_its_process(tmp_path):
    job = run.Job("discrete", "SACD", "CartPole-v1", 0, 100)
    assert claims.claim(job.path(tmp_path), job.steps)
    assert not claims.claim(job.path(tmp_path), job.steps)  # another process sees the claim
    outcome = run._run_job_in_worker((job, tmp_path, 50, 1))[1]
    assert outcome.startswith("skipped")
    marker = job.path(tmp_path).with_suffix(".claim")
    old = marker.stat().st_mtime - claims.CLAIM_TIMEOUT_S - 1
    os.utime(marker, (old, old))  # a claim left by a process that died
    assert claims.claim(job.path(tmp_path), job.steps)


def test_a_claim_whose_process_died_here_is_taken_over_at_once(tmp_path):
    """A runner killed with its session leaves a claim that would block its run for ``CLAIM_TIMEOUT_S``: when the
    claim names this machine's process space and a pid that no longer runs, it is taken over at once."""
    job = run.Job("discrete", "SACD", "CartPole-v1", 0, 100)
    marker = job.path(tmp_path).with_suffix(".claim")
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()  # reaped: its pid no longer runs
    space = claims.process_space()
    assert space != "-"  # Linux, where the tests run

    def claimed_by(pid, where):
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.write_text(f"{socket.gethostname()} {pid} 5000 100 {where}\n")

    claimed_by(os.getpid(), space)  # a live process here
    assert not claims.claim(job.path(tmp_path), job.steps) and run.claim_status(job, tmp_path).startswith("running  ")
    claimed_by(dead.pid, "0f0e-elsewhere/4026531836")  # a pid of another machine's (or container's): not ours to test
    assert not claims.claim(job.path(tmp_path), job.steps) and run.claim_status(job, tmp_path).startswith("running  ")
    marker.write_text(f"{socket.gethostname()} {dead.pid} 5000 100\n")  # an older runner's claim: no process space
    assert not claims.claim(job.path(tmp_path), job.steps)
    claimed_by(dead.pid, space)
    assert f"pid {dead.pid} here, has died: to be taken over" in run.claim_status(job, tmp_path)
    assert claims.claim(job.path(tmp_path), job.steps)
    start = claims.process_start(os.getpid())
    assert start.isdigit() and marker.read_text().split()[1:] == [str(os.getpid()), "0", "100", space, start]
    assert not claims.left_by_dead_process(["host", "12", "0", "100", "-"])  # no process space known where it ran
    live = ["host", str(os.getpid()), "0", "100", space]
    assert not claims.left_by_dead_process([*live, start])  # this process: alive
    assert not claims.left_by_dead_process(live)  # a runner of the twenty-ninth session's: no start to compare
    assert claims.left_by_dead_process([*live, str(int(start) + 1)])  # the pid now runs another process: reused
    assert not claims.left_by_dead_process([*live, "-"])  # the start was unknown where it ran


@pytest.mark.parametrize("hard_links", [True, False])
def test_a_claim_made_while_a_stale_one_was_judged_is_not_removed(tmp_path, monkeypatch, hard_links):
    """Two runners judge one stale claim at once; the faster takes it over. The slower must then leave the fresh
    claim alone, where removing the claim by name would have let both run the run."""
    job = run.Job("discrete", "SACD", "CartPole-v1", 0, 100)
    marker = job.path(tmp_path).with_suffix(".claim")
    marker.parent.mkdir(parents=True)
    marker.write_text(f"{socket.gethostname()} 12 5000 100 elsewhere/1\n")
    old = time.time() - claims.CLAIM_TIMEOUT_S - 1
    os.utime(marker, (old, old))  # stale: unrefreshed for longer than the timeout
    is_stale, calls = claims._is_stale, []

    def judged_then_taken_over(path):
        stale = is_stale(path)
        if not calls:  # the other runner takes the claim over between this runner's judgement and its own takeover
            claims.write_claim(marker, 0, 100)  # a live process here (this one), refreshed now
        calls.append(stale)
        return stale

    def no_link(src, dst):
        raise OSError(1, "Operation not permitted")  # as on a filesystem without hard links

    monkeypatch.setattr(claims, "_is_stale", judged_then_taken_over)
    if not hard_links:
        monkeypatch.setattr(claims.os, "link", no_link)
    assert not claims.claim(job.path(tmp_path), job.steps)
    assert calls == [True, False]  # judged stale, then judged again after the rename: fresh
    assert marker.read_text().split()[1] == str(os.getpid())  # the fresh claim is where it was
    assert sorted(p.name for p in marker.parent.iterdir()) == [marker.name]  # nothing of the takeover is left


def test_a_run_in_progress_refreshes_its_claim_with_its_step(tmp_path, monkeypatch, capsys):
    """A live run rewrites its claim, so a long run is never taken for a dead one, and ``--list`` says how far it
    has come; the claim is gone when the run ends."""
    job = run.Job("discrete", "SACD", "CartPole-v1", 0, 300)
    marker = job.path(tmp_path).with_suffix(".claim")
    seen = []
    write_claim = claims.write_claim

    def spy(path, step=0, steps=0):
        write_claim(path, step, steps)
        seen.append((step, steps, run.claim_status(job, tmp_path)))

    monkeypatch.setattr(claims, "HEARTBEAT_S", 0.0)
    monkeypatch.setattr(claims, "write_claim", spy)
    assert run._run_job_in_worker((job, tmp_path, 150, 1))[1] == str(job.path(tmp_path))
    steps = [step for step, _, _ in seen]
    assert steps[0] == 0 and steps[-1] == 300 and steps == sorted(steps) and len(set(steps)) > 100
    assert {total for _, total, _ in seen} == {300}
    assert seen[-1][2].startswith("running  ") and "(step 300 of 300, on " in seen[-1][2]
    assert not marker.exists() and job.path(tmp_path).exists()
    assert run.claim_status(job, tmp_path).startswith("done     ")
    other = run.Job("discrete", "SACD", "CartPole-v1", 1, 300)
    assert run.claim_status(other, tmp_path).startswith("todo     ")
    assert claims.claim(other.path(tmp_path), other.steps)
    stale = time.time() - claims.CLAIM_TIMEOUT_S - 60
    os.utime(other.path(tmp_path).with_suffix(".claim"), (stale, stale))
    assert "to be taken over" in run.claim_status(other, tmp_path)
    assert not list(tmp_path.rglob("*.tmp"))


def test_a_stop_file_starts_no_new_run(tmp_path, capsys):
    (tmp_path / claims.STOP_FILE).touch()
    argv = ["--suite", "discrete", "--envs", "CartPole-v1", "--variants", "SACD", "--seeds", "0", "--steps", "100"]
    assert run.main([*argv, "--out", str(tmp_path)]) == 0
    assert "not started" in capsys.readouterr().out
    assert not list(tmp_path.rglob("*.csv")) and not list(tmp_path.rglob("*.claim"))


@pytest.mark.parametrize("algo, variant", [("dspg", "DSPG"), ("sql", "SQL")])
def test_the_zoo_entries_of_the_pybullet_tasks_are_the_benchmarks_settings(algo, variant):
    """``sb3-maxent train --algo dspg --env HopperBulletEnv-v0`` trains what the benchmark measured."""
    from sb3_maxent.zoo.hyperparams import load_hyperparams

    suite = SUITES["pybullet"]
    for env_id, steps in suite.tasks.items():
        entry = load_hyperparams(algo, env_id)
        assert entry.pop("n_timesteps") == steps and entry.pop("policy") == "MlpPolicy"
        assert entry == suite.variants[variant].hyperparams(env_id, suite.common), env_id


def test_the_tuning_suite_runs_the_studys_best_entry_against_the_default_it_was_tuned_from():
    """The shipped comparison: the exported entry is the study's best trial, it keeps what the study held fixed
    (the benchmark's nets, learning_starts and buffer), and the default's runs are the PyBullet grid's own."""
    import optuna
    import yaml

    from benchmarks.suites import PYBULLET_COMMON, TUNED_SAC_ERE
    from sb3_maxent import EREReplayBuffer

    suite = SUITES["tuning"]
    env_id = "HalfCheetahBulletEnv-v0"
    header = TUNED_SAC_ERE.read_text().splitlines()[0]
    assert list(yaml.safe_load(TUNED_SAC_ERE.read_text())) == [env_id]
    study_name = header.split("'")[1]  # "# tuned: optuna study '<name>', trial #<n>, ..." (sb3-maxent export)
    storage = f"sqlite:///{TUNED_SAC_ERE.parents[2] / 'docs' / 'results' / 'tuning' / (study_name + '.db')}"
    study = optuna.load_study(study_name=study_name, storage=storage)
    done = optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED
    assert len([t for t in study.trials if t.state in done]) == 30
    assert f"trial #{study.best_trial.number}," in header and f"{study.best_value:.2f}" in header
    tuned = suite.variants["MaxEntSAC ERE tuned"].hyperparams(env_id, suite.common)
    default = suite.variants["MaxEntSAC ERE"].hyperparams(env_id, suite.common)
    assert tuned["replay_buffer_class"] is default["replay_buffer_class"] is EREReplayBuffer
    for key in ("learning_starts", "buffer_size", "policy_kwargs"):
        assert tuned[key] == default[key] == PYBULLET_COMMON[key], key
    assert tuned.get("use_sde") is False and "n_timesteps" not in tuned  # the suite sets the budget
    jobs = run.plan("tuning", None, None, None, None)
    owners = {(job.suite, job.variant) for job in jobs}
    assert owners == {("pybullet", "MaxEntSAC ERE"), ("tuning", "MaxEntSAC ERE tuned")}
    assert sorted({job.seed for job in jobs}) == [0, 1, 2, 3, 4] and {job.steps for job in jobs} == {100_000}


def test_listing_into_a_reader_that_goes_away_ends_quietly(tmp_path, run_into_a_gone_reader):
    # `python -m benchmarks.run --suite pybullet --list | head -1` printed a BrokenPipeError traceback.
    result = run_into_a_gone_reader(["benchmarks.run", "--suite", "pybullet", "--list", "--out", str(tmp_path)], 300)
    assert result.returncode == 1
    assert b"Traceback" not in result.stderr and b"BrokenPipe" not in result.stderr


def test_one_task_with_more_seeds_is_named_not_aggregated_alone(tmp_path):
    """An aggregate over a single task would only repeat its task table, with intervals from its few seeds."""
    random_scores = {"CartPole-v1": 20.0, "Acrobot-v1": -500.0}
    for variant, gain in (("DQN", 10), ("SACD", 100)):
        for seed in range(5):
            _fake_run(tmp_path, "discrete", variant, "CartPole-v1", seed, 50_000, [20, 20 + gain + seed])
        for seed in range(3):
            _fake_run(tmp_path, "discrete", variant, "Acrobot-v1", seed, 100_000, [-500, -500 + gain + seed])
    runs = aggregation.read_runs(tmp_path)
    text, _ = report.aggregate(runs, "discrete", random_scores)
    assert text.startswith("Tasks: CartPole-v1, Acrobot-v1; seeds 0, 1, 2 (3 per task, paired)")
    assert "Only CartPole-v1 has more paired seeds so far; its task table shows them." in text
    assert "at all of them" not in text and text.count("| SACD | ") == 1
    # two tasks with more seeds are aggregated at all of them: test_verdicts_follow_one_rule_and_wait_for_the_whole_grid


def test_each_parts_figures_follow_its_own_table(tmp_path):
    """On the page, part 1's aggregate figure and profile sit under part 1's table, before part 3's heading."""
    suite = SUITES["pybullet"]
    for env_id in suite.tasks:
        for seed in (0, 1, 2):
            _fake_run(tmp_path, "pybullet", "SB3 SAC", env_id, seed, 100_000, [0, 100 + seed])
            _fake_run(tmp_path, "pybullet", "MaxEntSAC ERE", env_id, seed, 100_000, [0, 200 + seed])
            if env_id in ("HalfCheetahBulletEnv-v0", "HopperBulletEnv-v0"):
                _fake_run(tmp_path, "pybullet", "MaxEntSAC bf16", env_id, seed, 100_000, [0, 100 + seed])
    figures = tmp_path / "figures"
    text = report.page(tmp_path, dict.fromkeys(suite.tasks, 0.0), figures, tmp_path / "page.md")
    pybullet = text[text.index("## Suite `pybullet`") : text.index("## Suite `discrete`")]
    order = [
        "### Aggregate, part 1",
        "![pybullet_part1_aggregate](../_static/benchmark/pybullet_part1_aggregate.png)",
        "![pybullet_part1_profile](",
        "### Aggregate, part 3",
        "![pybullet_part3_aggregate](",
        "![pybullet_part3_profile](",
        "![pybullet_curves](",
        "### Per task",
    ]
    positions = [pybullet.index(line) for line in order]
    assert positions == sorted(positions)
    assert (figures / "pybullet_part1_aggregate.png").is_file() and (figures / "pybullet_curves.png").is_file()


def test_the_atari_suite_runs_the_sacd_papers_setting_against_the_zoos_atari_dqn():
    """SACD's own claim at its budget: the paper's settings against rl_zoo3's Atari DQN with one stated change (the
    warm-up), 3 seeds of 3 games, scored by the human-normalised rule."""
    from stable_baselines3 import DQN

    from benchmarks.suites import RL_ZOO_HYPERPARAMS
    from sb3_maxent.zoo.hyperparams import load_hyperparams

    suite = SUITES["atari"]
    jobs = run.plan("atari", None, None, None, None)
    assert len(jobs) == 18 and {job.steps for job in jobs} == {100_000}
    assert {job.variant for job in jobs[:6]} == {"DQN", "SACD"} and {job.seed for job in jobs[:6]} == {0}
    for env_id in suite.tasks:
        sacd = suite.hyperparams("SACD", env_id)
        assert sacd == {
            "policy": "CnnPolicy",
            "buffer_size": 100_000,
            "learning_rate": 3e-4,
            "batch_size": 64,
            "learning_starts": 20_000,
            "train_freq": 4,
            "gradient_steps": 1,
            "tau": 1.0,
            "target_update_interval": 2000,  # gradient steps: the paper's 8000 env steps at one update per 4
            "ent_coef": "auto",
        }, env_id
        zoo = load_hyperparams("dqn", env_id, conf_file=RL_ZOO_HYPERPARAMS / "dqn.yml", is_atari=True)
        assert zoo["learning_starts"] == 100_000  # the zoo's, which would leave nothing to learn at 100k steps
        dqn = suite.hyperparams("DQN", env_id)
        assert dqn == {
            key: value for key, value in zoo.items() if key not in ("n_timesteps", "env_wrapper", "frame_stack")
        } | {"learning_starts": 20_000}
        assert suite.variants["DQN"].algo_class is DQN
    pong = "PongNoFrameskip-v4"
    assert aggregation.normalise(-20.7, pong, suite, {}) == 0.0 and aggregation.normalise(14.6, pong, suite, {}) == 1.0
    stacked_differently = replace(suite.variants["SACD"], kwargs={}, zoo_entry=("sacd", None))
    with pytest.raises(ValueError, match="AtariWrapper"):
        stacked_differently.hyperparams("CartPole-v1", {}, atari=True)  # CartPole's entry wraps nothing


def test_each_published_score_names_its_own_source(tmp_path):
    """The zoo's benchmark.md has no Atari SACD score: the page names the SACD paper for those, the zoo elsewhere."""
    _fake_run(tmp_path, "atari", "DQN", "PongNoFrameskip-v4", 0, 100_000, [-21.0, -20.0])
    _fake_run(tmp_path, "precision", "SB3 SAC", "Pendulum-v1", 0, 20_000, [-1200, -150])
    runs = aggregation.read_runs(tmp_path)
    pong = report.task_tables(runs, "atari")
    assert "Published (Christodoulou 2019, SAC-Discrete's score table): SACD -20.98 at 100k." in pong
    assert "rl-baselines3-zoo" not in pong
    pendulum = report.task_tables(runs, "precision")
    assert "Published (rl-baselines3-zoo benchmark.md): SAC -157 at 20k, TD3 -151.9 at 20k." in pendulum


def test_an_atari_runs_evaluation_counts_whole_games_at_their_score():
    """The evaluation env has its Monitor below the AtariWrapper, which ends an episode at each life lost and clips
    the rewards: an evaluation episode is a whole game (all of Breakout's 5 lives) at its unclipped score."""
    from stable_baselines3.common.atari_wrappers import AtariWrapper, ClipRewardEnv, EpisodicLifeEnv
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    from sb3_maxent.envs import register_env_package

    job = run.Job("atari", "SACD", "BreakoutNoFrameskip-v4", 0, 100_000)
    register_env_package(job.env_id)
    env, eval_env = run.make_envs(job)
    chain, layer = [], eval_env.envs[0]
    while hasattr(layer, "env"):
        chain.append(type(layer))
        layer = layer.env
    assert chain[0] is AtariWrapper and chain.index(Monitor) > chain.index(EpisodicLifeEnv)  # below: whole games
    assert chain.index(Monitor) > chain.index(ClipRewardEnv)  # and unclipped scores
    assert env.observation_space.shape == eval_env.observation_space.shape == (84, 84, 4)
    model = SACD("CnnPolicy", env, buffer_size=100, seed=0)
    returns, lengths = evaluate_policy(
        model, eval_env, n_eval_episodes=1, deterministic=True, return_episode_rewards=True
    )
    lives_lost = 0
    obs = eval_env.reset()
    game_over = False
    while not game_over:  # the same game again, step by step: its life-loss "episodes" are counted apart
        obs, _, dones, infos = eval_env.step(model.predict(obs, deterministic=True)[0])
        lives_lost += int(dones[0])
        game_over = "episode" in infos[0]
    assert lives_lost == 5 and lengths[0] > 0 and float(returns[0]).is_integer()


def test_a_constant_action_scores_the_same_in_every_game_on_an_atari_evaluation_env():
    """The SACD page reads an evaluation whose 10 games all score one of these numbers as a constant argmax: on
    Space Invaders an action held for a whole game scores the same whatever the no-op start, and without firing 0."""
    from benchmarks.atari_constant_actions import constant_action_scores

    scores = constant_action_scores("SpaceInvadersNoFrameskip-v4", seed=0, episodes=2)
    assert list(scores) == ["NOOP", "FIRE", "RIGHT", "LEFT", "RIGHTFIRE", "LEFTFIRE"]
    assert all(len(set(returns)) == 1 for returns in scores.values())
    assert scores["NOOP"] == scores["LEFT"] == scores["RIGHT"] == [0.0, 0.0] and scores["FIRE"][0] > 0


def test_the_constant_action_script_takes_only_the_atari_suites_games(monkeypatch, capsys):
    """An env id is data: one of the form ``module:Env`` would make Gymnasium import ``module``. The script refuses
    any id that is not one of the suite's games with argparse's one-line error (exit 2) and builds no env."""
    from benchmarks import atari_constant_actions

    def no_env(*args):
        raise AssertionError("an env was built from a refused id")

    monkeypatch.setattr(atari_constant_actions, "atari_env", no_env)
    for hostile in ["os:system", "CartPole-v1"]:
        with pytest.raises(SystemExit) as exit_info:
            atari_constant_actions.main(["--env", hostile])
        assert exit_info.value.code == 2 and "invalid choice" in capsys.readouterr().err


def test_the_zoo_suite_runs_its_baseline_on_two_tasks_and_keeps_checkpoints_where_asked(tmp_path):
    jobs = run.plan("zoo", None, None, None, None)
    baseline = {job.env_id for job in jobs if job.variant == "SB3 SAC (zoo entry)"}
    assert baseline == {"HalfCheetahBulletEnv-v0", "HopperBulletEnv-v0"}
    assert {job.env_id for job in jobs if job.variant == "sac_per_ere"} == set(SUITES["zoo"].tasks)
    assert all(job.steps == 1_000_000 for job in jobs) and SUITES["zoo"].eval_freq == 10_000
    # the package's entries keep their model for the pretrained agent built from the run; the baseline does not
    assert {name for name, v in SUITES["zoo"].variants.items() if v.keep_model} == {"sac_per_ere", "sac_ere"}
    assert not any(v.keep_model for name, suite in SUITES.items() if name != "zoo" for v in suite.variants.values())
    # the PER+ERE part (with its baseline) comes before ERE's
    assert max(i for i, job in enumerate(jobs) if job.variant != "sac_ere") < jobs.index(
        next(job for job in jobs if job.variant == "sac_ere")
    )
    job = jobs[0]
    assert run.checkpoint_file(job, tmp_path) == job.path(tmp_path).with_suffix(".ckpt.npz")
    elsewhere = run.checkpoint_file(job, tmp_path, tmp_path / "ckpt")
    assert elsewhere == tmp_path / "ckpt" / job.path(tmp_path).relative_to(tmp_path).with_suffix(".ckpt.npz")


def test_the_zoo_table_lists_untrained_entries_without_a_score_and_finished_runs_with_one(tmp_path):
    from benchmarks import zoo_report

    assert zoo_report.first_reached([10, 20, 30], [1.0, 5.0, 9.0], 5.0) == 20
    assert zoo_report.first_reached([10, 20], [1.0, 2.0], 5.0) is None
    job = run.Job("zoo", "sac_per_ere", "HopperBulletEnv-v0", 0, 1_000_000)
    path = job.path(tmp_path)
    path.parent.mkdir(parents=True)
    header = ",".join(run.FIELDS)
    lines = [header]
    for step, value in ((500_000, 1000.0), (900_000, 2700.0), (1_000_000, 2650.0)):
        row = dict.fromkeys(run.FIELDS, "")
        row.update(step=step, return_mean=value, return_std=12.5, cpu_seconds=36_000.0, resumed=2, cpu="CPU A")
        if step == 1_000_000:
            row["cpu"] = "CPU B"  # resumed on another kind of CPU: its CPU-hours are of both
        lines.append(",".join(str(row[field]) for field in run.FIELDS))
    path.write_text("\n".join(lines) + "\n")
    going = run.Job("zoo", "sac_per_ere", "AntBulletEnv-v0", 0, 1_000_000)
    curve = {"rows": [{"step": 350_000, "return_mean": 2000.0}], "cpu": 9360.0, "wall": 9500.0, "resumed": 1}
    checkpoint.save(
        run.checkpoint_file(going, tmp_path, tmp_path / "ckpt"),
        ("zoo", "sac_per_ere", "AntBulletEnv-v0", 0),
        {"num_timesteps": 352_008, "curve": curve},
    )
    text = zoo_report.page(tmp_path, tmp_path / "page.md", tmp_path / "figures", tmp_path / "ckpt")
    hopper = next(line for line in text.splitlines() if line.startswith("| sac_per_ere | HopperBulletEnv-v0 |"))
    assert "2650.0 ± 12.5" in hopper and "900k" in hopper and "10.0" in hopper
    cheetah = next(line for line in text.splitlines() if line.startswith("| sac_per_ere | HalfCheetahBulletEnv-v0 |"))
    assert "not yet trained to its budget |" in cheetah and "±" not in cheetah
    ant = next(line for line in text.splitlines() if line.startswith("| sac_per_ere | AntBulletEnv-v0 |"))
    assert "not yet trained to its budget (seed 0 at 352k steps, 2.6 CPU-hours so far) |" in ant
    assert "2000" not in ant  # a run under way shows how far it has come, never a return
    assert "| maxent_sac | HumanoidBulletEnv-v0 | not yet trained to its budget | 20M |" in text
    assert (tmp_path / "figures" / "zoo_hopper.png").is_file()
    assert "sac_per_ere on HopperBulletEnv-v0 seed 0: several CPUs (CPU A + CPU B)." in text


def test_the_speed_settings_share_hyperparameters_and_drop_gsde_where_a_variant_cannot_use_it():
    from benchmarks import speed

    zoo = speed._hyperparams("HalfCheetahBulletEnv-v0", "cpu", "zoo", "maxent_sac")
    assert zoo["use_sde"] is True and zoo["policy_kwargs"]["net_arch"] == [400, 300] and zoo["gradient_steps"] == 8
    dspg = speed._hyperparams("HalfCheetahBulletEnv-v0", "cpu", "zoo", "dspg")
    assert "use_sde" not in dspg and dspg["policy_kwargs"] == {"net_arch": [400, 300]}
    assert speed._hyperparams("CartPole-v1", "cpu", "zoo", "sacd")["train_freq"] == 4
    assert speed._baseline("sacd") == "sb3_dqn" and speed._baseline("maxent_sac_per_ere") == "sb3_sac"
    assert speed._runs_on("sacd", "CartPole-v1") and not speed._runs_on("sacd", "Pendulum-v1")
