"""The results page's generated pieces (issue 53, item 5), on small fake CSVs: the resumed runs' mark, each variant's
settings table, the zoo entries' differences, the per-task P and the task a verdict rests on, the Bonferroni-adjusted
intervals, the wording of "not told apart", the Atari reading and the IQM-against-steps curves."""

import csv
import inspect
from dataclasses import replace

import numpy as np
import pytest

from benchmarks import aggregation, report, run
from benchmarks.suites import SUITES, Suite, Variant
from sb3_maxent import DSPG, SACD, SQL, EREReplayBuffer, MaxEntSAC, PrioritizedReplayBuffer, SoftDQN


@pytest.fixture(autouse=True)
def few_resamples(monkeypatch):
    monkeypatch.setattr(aggregation, "BOOTSTRAP_REPS", 200)  # seeded all the same: the words below do not move


def write_run(folder, suite, variant, env_id, seed, steps, returns, stds=None, resumed=None, fields=None):
    """One run's CSV: ``returns`` one per evaluation, ``stds`` their spread over the episodes (0 by default),
    ``resumed`` the ``resumed`` column per row (0 by default); ``fields`` the columns, if not the runner's."""
    path = run.Job(suite, variant, env_id, seed, steps).path(folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=fields or run.FIELDS, extrasaction="ignore")
        writer.writeheader()
        for i, value in enumerate(returns):
            writer.writerow(
                dict(
                    suite=suite,
                    variant=variant,
                    env_id=env_id,
                    seed=seed,
                    n_timesteps=steps,
                    step=(i + 1) * 5000,
                    return_mean=value,
                    return_std=stds[i] if stds else 0,
                    cpu_seconds=1,
                    env_steps_per_cpu_second=100,
                    wall_seconds=1,
                    cpu="EPYC",
                    resumed=resumed[i] if resumed else 0,
                )
            )


def test_a_resumed_run_is_marked_in_its_task_table_and_counted_on_the_page(tmp_path):
    write_run(tmp_path, "precision", "SB3 SAC", "Pendulum-v1", 0, 20_000, [-1200, -150])
    write_run(tmp_path, "precision", "SB3 SAC", "Pendulum-v1", 1, 20_000, [-1200, -150, -140], resumed=[0, 1, 2])
    write_run(tmp_path, "precision", "MaxEntSAC bf16", "Pendulum-v1", 0, 20_000, [-1200, -150], resumed=[0, 1])
    # a CSV from before the runner's checkpoints: no resumed column, a run made in one go
    old = [f for f in run.FIELDS if f != "resumed"]
    write_run(tmp_path, "precision", "MaxEntSAC bf16", "Pendulum-v1", 1, 20_000, [-1200, -150], fields=old)
    runs = aggregation.read_runs(tmp_path)
    assert sorted((r["variant"], r["seed"], r["resumed"], r["resumed_logged"]) for r in runs) == [
        ("MaxEntSAC bf16", 0, 1, True),
        ("MaxEntSAC bf16", 1, 0, False),
        ("SB3 SAC", 0, 0, True),
        ("SB3 SAC", 1, 2, True),
    ]
    text = report.task_tables(runs, "precision")
    assert "| SB3 SAC | 0, 1† |" in text and "| MaxEntSAC bf16 | 0†, 1 |" in text
    assert (
        "† Resumed from its checkpoint (its CSV's `resumed` column): SB3 SAC seed 1 twice; MaxEntSAC bf16 seed 0 once."
        in text
    )
    summary = report.resumed_summary(runs)
    assert "marked † in its task table" in summary and "(2 of the 4 runs)" in summary
    assert "1 CSVs have no `resumed` column" in summary and "none of them was resumed" in summary
    # no resumed run: no mark, no footnote
    write_run(tmp_path, "precision", "SB3 SAC", "Pendulum-v1", 1, 20_000, [-1200, -150])
    write_run(tmp_path, "precision", "MaxEntSAC bf16", "Pendulum-v1", 0, 20_000, [-1200, -150])
    text = report.task_tables(aggregation.read_runs(tmp_path), "precision")
    assert "†" not in text


def _default(klass, name):
    return inspect.signature(klass.__dict__["__init__"]).parameters[name].default


def test_the_settings_table_gives_each_variants_own_settings_from_its_kwargs_and_its_classes_defaults(monkeypatch):
    table = report.variant_settings("pybullet")
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in table.splitlines() if line.startswith("| ")]
    rows = {row[0]: row for row in cells}
    ere, per = rows["MaxEntSAC ERE"], rows["MaxEntSAC PER+ERE"]
    assert ere[2] == "EREReplayBuffer" and per[2] == "PrioritizedEREReplayBuffer"
    for name in ("eta0", "c_min", "period"):  # the defaults in force, as the class declares them
        for row in (ere, per):
            assert f"`{name}` {_default(EREReplayBuffer, name)}" in row[4]
    for name in ("alpha", "beta0"):
        assert f"`{name}` {_default(PrioritizedReplayBuffer, name)}" in per[4] and f"`{name}`" not in ere[4]
    assert "annealed linearly to 1" in per[4]
    assert f"`n_action_samples` {_default(DSPG, 'n_action_samples')} (M," in rows["DSPG"][4]
    assert rows["DSPG + baseline"][3] == "`baseline` True"  # set by the suite
    for name in ("n_value_particles", "n_svgd_particles"):
        assert f"`{name}` {_default(SQL, name)}" in rows["SQL"][4]
    assert rows["SQL"][3] == "`ent_coef` 0.1 (temperature)"
    assert "`entropy` tsallis, `entropic_index` 2.0" in rows["MaxEntSAC Tsallis q=2"][3]
    assert f"`n_entropy_samples` {_default(MaxEntSAC, 'n_entropy_samples')}" in rows["MaxEntSAC Tsallis q=2"][4]
    assert rows["MaxEntSAC bf16"][3] == "`precision` bf16" and rows["SB3 SAC"][3:] == ["—", "—"]
    # a suite's buffer kwargs are the variant's, not the default
    pybullet = SUITES["pybullet"]
    variant = Variant(MaxEntSAC, {"replay_buffer_class": EREReplayBuffer, "replay_buffer_kwargs": {"c_min": 100}})
    variants = {"SB3 SAC": pybullet.variants["SB3 SAC"], "x": variant}
    monkeypatch.setitem(SUITES, "pybullet", replace(pybullet, variants=variants, parts=[list(variants)]))
    row = next(line for line in report.variant_settings("pybullet").splitlines() if line.startswith("| x |"))
    assert "| `c_min` 100 (the smallest window, in transitions) |" in row and "`eta0`" in row.split(" | ")[4]
    # a suite none of whose variants has settings of its own has no table
    assert report.variant_settings("discrete") == "" and report.variant_settings("atari") == ""


def test_the_zoo_entries_linear_rate_is_named_as_a_constant_here():
    text = report.zoo_differences("pybullet")
    assert (
        "`learning_rate: lin_7.3e-4` on HopperBulletEnv-v0 and Walker2DBulletEnv-v0, a rate decayed linearly from "
        "7.3e-4 to 0 over the run, which this suite runs as the constant 0.00073 on every task" in text
    )
    assert "`use_sde: True` on every task" in text and "gamma" not in text  # the values the suite keeps are not named


def _tiny_suite(monkeypatch, tasks=("CartPole-v1", "Acrobot-v1"), seeds=(0, 1, 2, 3, 4)):
    discrete = SUITES["discrete"]
    suite = Suite(
        tasks={t: discrete.tasks[t] for t in tasks},
        variants={
            "DQN": discrete.variants["DQN"],
            "SACD": Variant(SACD, zoo_entry=("sacd", None), claim="discrete SAC beats DQN"),
            "SoftDQN": Variant(SoftDQN, zoo_entry=("soft_dqn", None), claim="soft Q-learning learns as well as DQN"),
        },
        seeds={t: list(seeds) for t in tasks},
        baseline="DQN",
        reference={t: discrete.reference[t] for t in tasks},
        reference_label=discrete.reference_label,
        parts=[["DQN", "SACD", "SoftDQN"]],
    )
    monkeypatch.setitem(SUITES, "discrete", suite)
    return suite


def test_each_verdict_gives_its_per_task_p_the_task_it_rests_on_and_its_bonferroni_interval(tmp_path, monkeypatch):
    suite = _tiny_suite(monkeypatch)
    random_scores = {"CartPole-v1": 0.0, "Acrobot-v1": -500.0}
    for seed in range(5):
        write_run(tmp_path, "discrete", "DQN", "CartPole-v1", seed, 50_000, [0, 100 + seed])
        write_run(tmp_path, "discrete", "SACD", "CartPole-v1", seed, 50_000, [0, 400 + seed])  # above every DQN run
        write_run(tmp_path, "discrete", "DQN", "Acrobot-v1", seed, 100_000, [-500, -300])
        write_run(tmp_path, "discrete", "SACD", "Acrobot-v1", seed, 100_000, [-500, -301 + seed])  # P = 0.7 here
        for env_id in suite.tasks:  # SoftDQN: the runs of DQN, seed for seed
            dqn = [0, 100 + seed] if env_id == "CartPole-v1" else [-500, -300]
            write_run(tmp_path, "discrete", "SoftDQN", env_id, seed, suite.tasks[env_id], dqn)
    runs = aggregation.read_runs(tmp_path)
    per_task = aggregation.per_task_probability(runs, suite, "SACD", "DQN", "final", random_scores)
    assert per_task == {"CartPole-v1": 1.0, "Acrobot-v1": pytest.approx(0.7)}
    text = report.verdicts(runs, "discrete", random_scores)
    sacd = next(line for line in text.splitlines() if line.startswith("- **SACD**"))
    assert "**ahead of** DQN at this budget: P(SACD > DQN) = 0.85" in sacd
    assert "Per task, P = CartPole-v1 1.00, Acrobot-v1 0.70." in sacd
    assert "Without CartPole-v1, the task of its highest P, it would be not told apart from DQN: P = 0.70" in sacd
    assert sacd.endswith("DQN.") and "so the verdict rests on CartPole-v1." in sacd
    # two verdicts in the suite: each one's interval at 1 - 0.05/2, which holds the 95% one
    assert "Bonferroni-adjusted for the suite's 2 verdicts (97.5% CI): [" in sacd
    matrices, _, _ = aggregation.paired_matrix(runs, suite, ["SACD", "DQN"], random_scores)
    _, (low, high) = aggregation.probability_of_improvement(matrices, "SACD", "DQN")
    _, (adj_low, adj_high) = aggregation.probability_of_improvement(matrices, "SACD", "DQN", 0.975)
    assert adj_low <= low <= high <= adj_high
    # "not told apart" is never worded as equivalence, whatever the claim says
    soft = next(line for line in text.splitlines() if line.startswith("- **SoftDQN**"))
    assert "**not told apart from** DQN at this budget (a test of a difference, not of equivalence)" in soft
    assert "Per task, P = CartPole-v1 0.50, Acrobot-v1 0.50." in soft and "Without" not in soft
    # one verdict drawn (SoftDQN's runs on Acrobot missing): it is corrected for the two the suite plans, as it will
    # be when the other is drawn
    for seed in range(5):
        run.Job("discrete", "SoftDQN", "Acrobot-v1", seed, 100_000).path(tmp_path).unlink()
    text = report.verdicts(aggregation.read_runs(tmp_path), "discrete", random_scores)
    assert "Verdict pending" in text
    assert text.count("Bonferroni-adjusted for the suite's 2 verdicts (97.5% CI)") == 1


def test_no_claim_or_page_sentence_reads_not_told_apart_as_equivalence():
    for suite in SUITES.values():
        for variant in suite.variants.values():
            assert "learns what" not in variant.claim, variant.claim
    for name in ("precision", "precision_pybullet"):
        claim = SUITES[name].variants["MaxEntSAC bf16"].claim
        assert "not told apart from float32" in claim and "not a test of equivalence" in claim


def test_the_atari_verdict_says_what_was_learned_and_why_its_interval_cannot_pass_one_half(tmp_path):
    """The atari suite's runs as they ended: Pong a tie at -21 (every point lost), Breakout SACD below every DQN run,
    Space Invaders SACD at a held action's score (every game the same)."""
    finals = {
        "PongNoFrameskip-v4": ({"DQN": [-21.0] * 3, "SACD": [-21.0] * 3}, {"DQN": 0.0, "SACD": 0.0}),
        "BreakoutNoFrameskip-v4": ({"DQN": [13.1, 11.5, 11.8], "SACD": [2.2, 3.6, 2.7]}, {"DQN": 1.0, "SACD": 4.4}),
        "SpaceInvadersNoFrameskip-v4": (
            {"DQN": [134.5, 338.5, 264.0], "SACD": [285.0, 270.0, 285.0]},
            {"DQN": 60.0, "SACD": 0.0},
        ),
    }
    for env_id, (returns, stds) in finals.items():
        for variant, values in returns.items():
            for seed, value in enumerate(values):
                write_run(tmp_path, "atari", variant, env_id, seed, 100_000, [0.0, value], stds=[1.0, stds[variant]])
    text = report.verdicts(aggregation.read_runs(tmp_path), "atari", {})
    assert "**not told apart from** DQN at this budget (a test of a difference, not of equivalence)" in text
    assert (
        "Per task, P = PongNoFrameskip-v4 0.50, BreakoutNoFrameskip-v4 0.00, SpaceInvadersNoFrameskip-v4 0.67." in text
    )
    assert (
        "This interval cannot rise above 0.5 in any resample: every run of both on PongNoFrameskip-v4 ends at -21.0, "
        "a tie, which counts half (P = 0.5 there in every resample); every SACD run on BreakoutNoFrameskip-v4 ends "
        "below every DQN run (P = 0 there); so P, a mean over tasks, is at most the mean of each task's best pair, "
        "(0.5 + 0 + 1) / 3 = 0.50" in text
    )
    assert (
        "**SACD learned nothing that its scores show on these games, and it is behind DQN on BreakoutNoFrameskip-v4**"
        in text
    )
    assert "each of its runs scores the same in every game of its last evaluation (285.0, 270.0, 285.0)" in text
    assert text.count("a held action's score") == 1  # not on Pong, where DQN's games score alike too: a tie
    assert "within 0.05 of the random policy's score (normalised 0.04)" in text  # Breakout: (2.83 - 1.7) / 28.8
    assert SUITES["atari"].reference_label == "the human score (DQN Zoo's atari_data.py)"
    words = report.atari_scores_text()
    assert (
        "dqn_zoo/atari_data.py" in words and "Pong -20.7 and 14.6" in words and "SpaceInvaders 148 and 1668.7" in words
    )


def test_a_learned_atari_score_is_not_called_nothing(tmp_path):
    for env_id in SUITES["atari"].tasks:
        human = SUITES["atari"].reference[env_id]
        for seed in range(3):
            write_run(tmp_path, "atari", "DQN", env_id, seed, 100_000, [0.0, human / 4 + seed], stds=[1, 1])
            write_run(tmp_path, "atari", "SACD", env_id, seed, 100_000, [0.0, human / 2 + seed], stds=[1, 1])
    text = report.verdicts(aggregation.read_runs(tmp_path), "atari", {})
    assert "learned nothing" not in text and "cannot rise above" not in text
    assert "cannot fall below 0.5" in text or "**ahead of** DQN" in text


def test_the_iqm_curve_is_the_iqm_of_the_normalised_scores_at_each_evaluation(tmp_path):
    suite = SUITES["pybullet"]
    random_scores = dict.fromkeys(suite.tasks, 0.0)
    for env_id in suite.tasks:
        for seed in range(3):
            write_run(tmp_path, "pybullet", "SB3 SAC", env_id, seed, 100_000, [0, 100 * seed, 200 * seed])
            write_run(tmp_path, "pybullet", "MaxEntSAC ERE", env_id, seed, 100_000, [0, 300, 400 + seed])
    write_run(tmp_path, "pybullet", "SQL", "AntBulletEnv-v0", 0, 100_000, [0, 1, 2])  # one run: SQL is left out
    runs = aggregation.read_runs(tmp_path)
    matrices, tasks, seeds, steps = aggregation.curve_matrices(runs, suite, ["SB3 SAC", "MaxEntSAC ERE"], random_scores)
    assert matrices["SB3 SAC"].shape == (3, 4, 3) and steps == [5000, 10000, 15000] and seeds == [0, 1, 2]
    hopper = tasks.index("HopperBulletEnv-v0")
    assert matrices["MaxEntSAC ERE"][2, hopper, 2] == pytest.approx(402 / suite.reference["HopperBulletEnv-v0"])
    steps, points, intervals, _, _ = aggregation.iqm_curves(runs, "pybullet", random_scores)
    assert list(points) == ["SB3 SAC", "MaxEntSAC ERE"]  # SQL, without every run of SB3 SAC, is left out
    from rliable import metrics

    for i in range(3):
        assert points["SB3 SAC"][i] == pytest.approx(metrics.aggregate_iqm(matrices["SB3 SAC"][..., i]))
    low, high = intervals["MaxEntSAC ERE"]
    assert np.all(low <= points["MaxEntSAC ERE"] + 1e-12) and np.all(points["MaxEntSAC ERE"] <= high + 1e-12)
    lines = report.iqm_curve_section(runs, "pybullet", random_scores, tmp_path / "figures")
    assert "![pybullet_iqm_curve](../_static/benchmark/pybullet_iqm_curve.png)" in lines
    assert (tmp_path / "figures" / "pybullet_iqm_curve.png").stat().st_size > 0
    assert "each panel is one variant against SB3 SAC" in "\n".join(lines)


def test_the_bound_note_says_which_tasks_pin_the_interval_to_one_side():
    """The discrete suite's SACD pattern: capped at 500 on CartPole (ties, never below), below on Acrobot, above on
    LunarLander: P can never fall below 0.5, so "ahead" was out of reach whatever the resamples."""
    tasks = ["CartPole-v1", "Acrobot-v1", "LunarLander-v3"]
    matrices = {
        "SACD": np.array([[1.0, 0.1, 0.9], [1.0, 0.2, 0.95], [1.0, 0.3, 0.99]]),
        "DQN": np.array([[1.0, 0.8, 0.5], [0.8, 0.9, 0.6], [0.9, 0.95, 0.7]]),
    }
    text = report._bound_note([], matrices, tasks, "SACD", "DQN", "final", "not told apart from")
    assert text.startswith(" This interval cannot fall below 0.5 in any resample: no SACD run on CartPole-v1 ends")
    assert "every SACD run on LunarLander-v3 ends above every DQN run (P = 1 there)" in text
    assert "Acrobot-v1" not in text  # its worst pair, 0, pins nothing
    assert "the mean of each task's worst pair, (0.5 + 0 + 1) / 3 = 0.50" in text
    assert report._bound_note([], matrices, tasks, "SACD", "DQN", "final", "ahead of") == ""
    matrices["SACD"][1, 0] = 0.7  # a CartPole run below DQN's: the interval can pass 0.5, nothing to explain
    assert report._bound_note([], matrices, tasks, "SACD", "DQN", "final", "not told apart from") == ""
