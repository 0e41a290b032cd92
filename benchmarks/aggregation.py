"""The benchmark's statistics, from the runner's CSVs: what :mod:`benchmarks.report` writes on the page.

- the runs (:func:`read_runs`) and the suites' runs at their budgets (:func:`runs_of`, :func:`at_budget`);
- the normalised score, ``(return - random) / (reference - random)`` (:func:`normalise`, the rule of
  :mod:`benchmarks.suites`), with the random policy's returns measured once (:func:`measure_random_scores`);
- score matrices paired on the tasks and seeds every variant has finished (:func:`paired_matrix`, :func:`wider_tasks`,
  :func:`variants_with_every_run`), and their learning curves (:func:`curve_matrices`);
- rliable's (Agarwal et al. 2021) stratified bootstrap CIs (:func:`bootstrap`, seeded: the page is the same each time
  it is built from the same CSVs) of the mean over seeds (:func:`mean_ci`), the IQM and optimality gap
  (:func:`interval_estimates`), the probability of improvement P(X > Y) (:func:`probability_of_improvement`,
  :func:`per_task_probability`, :func:`task_probabilities`), the IQM against env steps (:func:`iqm_curves`) and the
  performance profile (:func:`performance_profiles`);
- the Bonferroni-adjusted level of a suite's verdicts (:func:`bonferroni_level`).
"""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from benchmarks.suites import RESULTS_DIR, SUITES, Suite, variant_names
from sb3_maxent.envs import register_env_package

#: the random policy's mean return per task (``python -m benchmarks.report --random-scores``)
RANDOM_SCORES = RESULTS_DIR / "random_scores.csv"
BOOTSTRAP_REPS = 2000
#: the bootstrap's seed: the page is the same each time it is built from the same CSVs
BOOTSTRAP_SEED = 0


def _rng() -> np.random.RandomState:
    """A fresh generator for one bootstrap, and numpy's global one reseeded.

    rliable's ``StratifiedBootstrap.update_indices`` draws its resamples from ``np.random`` and ignores the
    ``random_state`` it is given (rliable 1.2), so without the reseed one set of runs got a different interval
    on each table it appears in.
    """
    np.random.seed(BOOTSTRAP_SEED)
    return np.random.RandomState(BOOTSTRAP_SEED)


#: What a run logs beside its return (issue 18), the CSV's column -> its name on the page: the critics' mean Q and
#: mean target, the policy's entropy beside its target (where the coefficient is learned), and the entropy coefficient.
DIAGNOSTICS = {
    "q_mean": "mean Q",
    "target_q_mean": "mean target Q",
    "entropy": "entropy",
    "target_entropy": "target entropy",
    "ent_coef": "ent_coef",
}


def _number(text: str | None) -> float | None:
    """A CSV cell as a number; None where the run logs no such value (an empty cell, or a column older CSVs lack)."""
    return float(text) if text not in (None, "") else None


def read_runs(out: Path) -> list[dict[str, Any]]:
    """Every finished run under ``out``: its identity, learning curve and speed."""
    runs = []
    for path in sorted(out.glob("*/*/seed*_*.csv")):
        with open(path, newline="") as file:
            rows = list(csv.DictReader(file))
        if not rows:
            continue
        first, last = rows[0], rows[-1]
        runs.append(
            {
                "suite": first["suite"],
                "variant": first["variant"],
                "env_id": first["env_id"],
                "seed": int(first["seed"]),
                "n_timesteps": int(first["n_timesteps"]),
                "steps": [int(r["step"]) for r in rows],
                "returns": [float(r["return_mean"]) for r in rows],
                "final": float(last["return_mean"]),
                "auc": float(np.mean([float(r["return_mean"]) for r in rows])),
                "final_std": _number(last.get("return_std")),
                "speed": float(last["env_steps_per_cpu_second"]),
                "cpu": cpu_of(rows),
                "diagnostics": {key: _number(last.get(key)) for key in DIAGNOSTICS},
                # resumes from a checkpoint; a CSV older than the runner's checkpoints has no such column
                "resumed": max(int(r.get("resumed") or 0) for r in rows),
                "resumed_logged": "resumed" in first,
            }
        )
    return runs


def cpu_of(rows: list[dict[str, str]]) -> str:
    """The CPU a run ran on: "" where the run did not record it, and a mark of its own for a run resumed on
    another kind of CPU, whose env-steps per CPU second compare with no other run's."""
    cpus = sorted({row.get("cpu") or "" for row in rows})
    return cpus[0] if len(cpus) == 1 else "several CPUs (" + " + ".join(cpus) + ")"


def measure_random_scores(env_ids: list[str], episodes: int = 100, seed: int = 0) -> dict[str, float]:
    """Mean return of the uniform random policy over ``episodes`` episodes per task."""
    scores = {}
    for env_id in env_ids:
        register_env_package(env_id)
        env = gym.make(env_id)
        env.action_space.seed(seed)
        returns = []
        for episode in range(episodes):
            env.reset(seed=seed + episode)
            total, done = 0.0, False
            while not done:
                _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
                total += float(reward)
                done = terminated or truncated
            returns.append(total)
        scores[env_id] = float(np.mean(returns))
        print(f"{env_id}: random policy {scores[env_id]:.2f} over {episodes} episodes", flush=True)
    return scores


def read_random_scores(path: Path = RANDOM_SCORES) -> dict[str, float]:
    if not path.exists():
        raise SystemExit(f"{path} is missing: run `python -m benchmarks.report --random-scores` once")
    with open(path, newline="") as file:
        return {row["env_id"]: float(row["random_return"]) for row in csv.DictReader(file)}


def normalise(value: float, env_id: str, suite: Suite, random_scores: dict[str, float]) -> float:
    """``(value - random) / (reference - random)``: the suite's published random score where it has one (Atari's
    human-normalised score), else the measured one."""
    low = suite.random[env_id] if env_id in suite.random else random_scores[env_id]
    return (value - low) / (suite.reference[env_id] - low)


def paired_matrix(
    runs: list[dict[str, Any]],
    suite: Suite,
    names: list[str],
    random_scores: dict[str, float],
    key: str = "final",
    only: list[str] | None = None,
) -> tuple[dict[str, np.ndarray], list[str], list[int]]:
    """Normalised scores (seeds x tasks) per variant, on the tasks (of ``only``, when given) and seeds every variant
    has finished."""
    done = defaultdict(dict)
    for run in runs:
        done[(run["variant"], run["env_id"])][run["seed"]] = run[key]
    tasks = [t for t in suite.tasks if all(done.get((n, t)) for n in names) and (only is None or t in only)]
    seeds = sorted(set.intersection(*(set(done[(n, t)]) for n in names for t in tasks))) if tasks else []
    tasks = [t for t in tasks if seeds]
    matrices = {
        name: np.array([[normalise(done[(name, t)][s], t, suite, random_scores) for t in tasks] for s in seeds])
        for name in names
    }
    return matrices, tasks, seeds


def seeds_by_run(runs: list[dict[str, Any]]) -> defaultdict[tuple[str, str], set[int]]:
    """The seeds finished per (variant, task); an empty set where there is none."""
    seeds = defaultdict(set)
    for r in runs:
        seeds[(r["variant"], r["env_id"])].add(r["seed"])
    return seeds


def wider_tasks(runs: list[dict[str, Any]], names: list[str], tasks: list[str], seeds: list[int]) -> list[str]:
    """Of the paired ``tasks``, those on which every variant of ``names`` has more seeds than the ``seeds`` that all
    tasks share (the discrete suite plans 5 seeds on CartPole and Acrobot, 3 on LunarLander): the ones with the
    most. A stratified bootstrap needs as many runs on every task, so these are aggregated apart at all their seeds
    rather than cut to the shorter tasks' seeds; empty when every task has as many."""
    have = seeds_by_run(runs)
    common = {t: set.intersection(*(have[(n, t)] for n in names)) for t in tasks}
    most = max((len(s) for s in common.values()), default=0)
    return [t for t in tasks if len(common[t]) == most] if most > len(seeds) else []


def runs_of(runs: list[dict[str, Any]], suite_name: str) -> list[dict[str, Any]]:
    """The suite's runs: its own, and those of its borrowed variants that the lending suite made on this suite's tasks
    at its budgets (relabelled)."""
    suite = SUITES[suite_name]
    own = [r for r in runs if r["suite"] == suite_name]
    lent = [
        {**r, "suite": suite_name}
        for r in runs
        if r["suite"] != suite_name
        and suite.lender(r["variant"]) == r["suite"]
        and suite.tasks.get(r["env_id"]) == r["n_timesteps"]
    ]
    return own + lent


def at_budget(runs: list[dict[str, Any]], suite_name: str) -> list[dict[str, Any]]:
    """The suite's runs at the budget it plans for their task (a run at another budget is not compared)."""
    suite = SUITES[suite_name]
    return [r for r in runs if r["suite"] == suite_name and r["n_timesteps"] == suite.tasks.get(r["env_id"])]


def bootstrap(data: Any, statistic: Any, size: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """``statistic`` of ``data`` (a score matrix, or a pair of them) and its CI of coverage ``size`` (95% unless
    told): rliable's stratified bootstrap of that one entry, from a reseeded generator (:func:`_rng`). Each entry has
    a call of its own: in one call, an entry's resamples depend on those drawn before it, so the same runs would read
    another interval in a table with other variants. The same data read at two sizes are the same resamples, so the
    wider interval holds the narrower."""
    from rliable import library as rly

    point, interval = rly.get_interval_estimates(
        {"x": data}, statistic, reps=BOOTSTRAP_REPS, confidence_interval_size=size, random_state=_rng()
    )
    return point["x"], interval["x"]


def mean_ci(values: list[float]) -> tuple[float, float, float]:
    """Mean and its 95% percentile-bootstrap interval over seeds (rliable's bootstrap on one task)."""
    from rliable import metrics

    scores = np.asarray(values, dtype=float).reshape(-1, 1)
    if len(values) < 2:
        return float(scores.mean()), float("nan"), float("nan")
    point, interval = bootstrap(scores, metrics.aggregate_mean)
    low, high = np.ravel(interval)
    return float(np.ravel(point)[0]), float(low), float(high)


def variants_with_every_run(
    runs: list[dict[str, Any]], suite: Suite, names: list[str]
) -> tuple[list[str], dict[str, list[str]]]:
    """Of ``names``, those with a run at every task and seed the baseline has runs at, and for each of the others
    what it lacks, in words ("no run on T yet", "seeds 0, 1 of 3 on T so far").

    A variant missing a task, or some of a task's seeds (a run longer than a session on this CPU, not yet made),
    would narrow the paired aggregate to the tasks and seeds it has, for every variant: the page's aggregate
    (:func:`benchmarks.report.aggregate`) adds the aggregate of the others on all the baseline's runs, so that the
    missing runs hide no finished run."""
    seeds = seeds_by_run(runs)
    lacking = {}
    for name in names:
        gaps = []
        for task in suite.tasks:
            want = seeds[(suite.baseline, task)]
            have = seeds[(name, task)] & want
            if have != want:
                listed = ", ".join(map(str, sorted(have)))
                gaps.append(f"seeds {listed} of {len(want)} on {task} so far" if have else f"no run on {task} yet")
        if gaps:
            lacking[name] = gaps
    return [n for n in names if n not in lacking], lacking


def per_task_probability(
    runs: list[dict[str, Any]], suite: Suite, name: str, baseline: str, key: str, random_scores: dict[str, float]
) -> dict[str, float]:
    """P(name > baseline) on each task alone (rliable's probability of improvement on that task's column), at the
    seeds both have there: which tasks an aggregate verdict rests on."""
    from rliable import metrics

    out = {}
    for task in suite.tasks:
        matrices, tasks, _ = paired_matrix(runs, suite, [name, baseline], random_scores, key=key, only=[task])
        if tasks:
            out[task] = float(metrics.probability_of_improvement(matrices[name], matrices[baseline]))
    return out


def pair_scores(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Each pair's share of the probability of improvement: 1 where x beats y, 0.5 on a tie, 0 below."""
    x, y = np.asarray(x)[:, None], np.asarray(y)[None, :]
    return (x > y) + 0.5 * (x == y)


def probability_of_improvement(
    matrices: dict[str, np.ndarray], name: str, baseline: str, size: float = 0.95
) -> tuple[float, np.ndarray]:
    """P(name > baseline) and its stratified bootstrap CI (rliable), 95% unless ``size`` says otherwise."""
    from rliable import metrics

    point, interval = bootstrap((matrices[name], matrices[baseline]), metrics.probability_of_improvement, size)
    return float(np.ravel(point)[0]), np.ravel(interval)


def curve_matrices(
    runs: list[dict[str, Any]], suite: Suite, names: list[str], random_scores: dict[str, float]
) -> tuple[dict[str, np.ndarray], list[str], list[int], list[int]]:
    """Normalised evaluation returns (seeds x tasks x evaluation steps) per variant, on the tasks and seeds every
    variant of ``names`` has finished (at the suite's budget), at the evaluation steps all those runs share."""
    runs = [r for r in runs if r["n_timesteps"] == suite.tasks.get(r["env_id"])]
    _, tasks, seeds = paired_matrix(runs, suite, names, random_scores)
    curves = {(r["variant"], r["env_id"], r["seed"]): dict(zip(r["steps"], r["returns"], strict=True)) for r in runs}
    chosen = [curves[(n, t, s)] for n in names for t in tasks for s in seeds]
    steps = sorted(set.intersection(*(set(c) for c in chosen))) if chosen else []
    matrices = {
        name: np.array(
            [
                [[normalise(curves[(name, t, s)][step], t, suite, random_scores) for step in steps] for t in tasks]
                for s in seeds
            ]
        )
        for name in names
    }
    return matrices, tasks, seeds, steps


def _iqm_per_step(scores: np.ndarray) -> np.ndarray:
    """rliable's IQM (``metrics.aggregate_iqm``: the 25% trimmed mean over all runs and tasks) at each step."""
    from scipy.stats import trim_mean

    return trim_mean(scores.reshape(-1, scores.shape[-1]), proportiontocut=0.25, axis=0)


def iqm_curves(
    runs: list[dict[str, Any]], suite_name: str, random_scores: dict[str, float]
) -> tuple[list[int], dict[str, np.ndarray], dict[str, np.ndarray], list[str], list[int]]:
    """Each variant's IQM of the normalised score at every evaluation step and its 95% stratified bootstrap CI
    (rliable's sample-efficiency curve, each variant bootstrapped on its own as the tables are), paired on the tasks
    and seeds every variant finished; a variant without every run of the baseline is left out."""
    suite = SUITES[suite_name]
    runs = at_budget(runs, suite_name)
    present = {r["variant"] for r in runs}
    names = [n for n in variant_names(suite, None) if n in present]
    if suite.baseline not in names:
        return [], {}, {}, [], []
    names, _ = variants_with_every_run(runs, suite, names)  # one lacking runs would narrow every curve
    if len(names) < 2:
        return [], {}, {}, [], []
    matrices, tasks, seeds, steps = curve_matrices(runs, suite, names, random_scores)
    if not tasks or not steps:
        return [], {}, {}, [], []
    points, intervals = {}, {}
    for name in names:
        points[name], intervals[name] = bootstrap(matrices[name], _iqm_per_step)
    return steps, points, intervals, tasks, seeds


#: the family-wise error rate that the Bonferroni-adjusted intervals beside a suite's verdicts keep
FAMILY_ALPHA = 0.05


def bonferroni_level(m: int) -> float:
    """The coverage of each of ``m`` intervals that together keep the family-wise error rate :data:`FAMILY_ALPHA`
    (Bonferroni): ``1 - FAMILY_ALPHA / m``."""
    return 1 - FAMILY_ALPHA / m


def interval_estimates(
    matrices: dict[str, np.ndarray], names: list[str], baseline: str
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, tuple[float, np.ndarray]]]:
    """Per variant, its IQM and optimality gap (points, and their 95% stratified bootstrap CIs), and P(variant >
    baseline) with its CI for each variant but the baseline. Each variant and each pair is bootstrapped on its own,
    as the verdicts are (:func:`bootstrap`)."""
    from rliable import metrics

    def iqm_and_gap(scores: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(scores), metrics.aggregate_optimality_gap(scores)])

    points, intervals = {}, {}
    for name in names:
        points[name], intervals[name] = bootstrap(matrices[name], iqm_and_gap)
    improvement = {name: probability_of_improvement(matrices, name, baseline) for name in names if name != baseline}
    return points, intervals, improvement


def task_probabilities(matrices: dict[str, np.ndarray], name: str, baseline: str) -> list[float]:
    """P(name > baseline) on each task (column) of paired score matrices, alone."""
    from rliable import metrics

    return [
        float(metrics.probability_of_improvement(matrices[name][:, [i]], matrices[baseline][:, [i]]))
        for i in range(matrices[name].shape[1])
    ]


def performance_profiles(
    matrices: dict[str, np.ndarray], thresholds: np.ndarray
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """rliable's performance profiles of the score matrices at ``thresholds``, with their bootstrap CIs (numpy's
    global generator reseeded first: the profile's bootstrap takes no generator)."""
    from rliable import library as rly

    np.random.seed(BOOTSTRAP_SEED)
    return rly.create_performance_profile(matrices, thresholds)
