"""The benchmark's results page, built from the runner's CSVs with rliable (Agarwal et al. 2021): its tables, text
and figures; the statistics are :mod:`benchmarks.aggregation`'s.

    python -m benchmarks.report                      # docs/results/benchmark.md and its figures
    python -m benchmarks.report --random-scores      # measure the random policy's return per task (once)

Scores are normalised per task, ``(return - random) / (reference - random)`` (the rule of
:mod:`benchmarks.suites`). Per suite the page gives:

- a table of each variant's own settings (ERE's window, PER's exponents, DSPG's M, SQL's particles, the entropy and
  the precision), read from the suite's kwargs or zoo entry and the classes' signatures;
- a verdict per claimed variant (:func:`verdicts`): the probability of improvement over the baseline with its 95% CI,
  the P of each task alone, the P without the task an ahead or behind leans on most, why an interval cannot pass 0.5
  where it cannot, on Atari what the scores say was learned, and the Bonferroni-adjusted interval over the suite's
  verdicts (they are drawn at 95% each, uncorrected);
- one table per task: final return and AUC (mean of the learning curve), mean [95% CI] over seeds, and the
  median env-steps per CPU second; a run resumed from its checkpoint is marked, its resumes under the table;
- the aggregate over tasks: IQM and optimality gap of the normalised final scores with 95% stratified bootstrap
  confidence intervals, and each variant's probability of improvement over the suite's baseline (SB3's SAC or
  DQN), all from ``rliable``;
- the performance profile, the aggregate figure and the learning curves, and for the PyBullet suite the IQM of the
  normalised score against env steps with its 95% CI band (rliable's sample-efficiency curve).

The aggregate takes, for each variant, the tasks and seeds that every variant of the table has finished, so
that a benchmark still running is summarised on paired runs only; the page says which. A stratified bootstrap
needs as many runs on every task, so where tasks have different numbers of seeds (the discrete suite: 5 on
CartPole and Acrobot, 3 on LunarLander) the aggregate and the verdict are given twice: on every task at the seeds
all share, and on the tasks with more seeds at all of theirs. A variant that lacks a task or seeds the baseline
has (QR-DQN's LunarLander runs outlast a session on a 2-core CPU) would narrow the table to the tasks and seeds it
has, so the aggregate is given again without it, on every run of the baseline.
"""

from __future__ import annotations

import argparse
import csv
import inspect
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from benchmarks import aggregation
from benchmarks.suites import (
    PUBLISHED,
    PUBLISHED_SOURCE,
    PYBULLET_COMMON,
    RESULTS_DIR,
    RL_ZOO_HYPERPARAMS,
    SUITES,
    Suite,
    variant_names,
)
from sb3_maxent import DSPG, SQL, EREReplayBuffer, MaxEntSAC, PrioritizedReplayBuffer

PAGE = Path("docs/results/benchmark.md")
#: suites reported on a page of their own (``zoo``: ``python -m benchmarks.zoo_report``)
OWN_PAGES = frozenset({"zoo"})
FIGURES = Path("docs/_static/benchmark")


def _fmt(mean: float, low: float, high: float) -> str:
    return f"{mean:.1f}" if np.isnan(low) else f"{mean:.1f} [{low:.1f}, {high:.1f}]"


def _by_cpu(runs: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """Runs grouped by the CPU each ran on ("" where the run did not record it)."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for run in runs:
        groups.setdefault(run["cpu"], []).append(run)
    return groups


def speed_note(runs: list[dict[str, Any]]) -> str:
    """Which CPUs a table's runs ran on: env-steps per CPU second compare only runs on one kind of CPU."""
    counts = {cpu: len(group) for cpu, group in _by_cpu(runs).items()}
    where = "; ".join(
        f"{count} on {cpu or 'a CPU not recorded'}" for cpu, count in sorted(counts.items(), key=lambda item: -item[1])
    )
    return (
        f"Runs: {where}. The speeds (median per variant, one torch thread) compare only runs on one kind of CPU, "
        "and even there only roughly: on a shared host one configuration's speed moves between sessions."
    )


def speed_cell(group: list[dict[str, Any]]) -> str:
    """A variant's median env-steps per CPU second, apart for each kind of CPU its runs ran on (runs on two kinds
    of CPU have no one median: a slower CPU's runs would read as a slower algorithm)."""
    by_cpu = _by_cpu(group)
    if len(by_cpu) == 1:
        return f"{np.median([run['speed'] for run in group]):.0f}"
    return "; ".join(
        f"{np.median([run['speed'] for run in runs]):.0f} ({cpu or 'CPU not recorded'}, {len(runs)})"
        for cpu, runs in sorted(by_cpu.items(), key=lambda item: item[0] or "CPU not recorded")
    )


#: a task table's mark of a run resumed from its checkpoint, explained under the table
RESUMED_MARK = "†"


def _times(count: int) -> str:
    return {1: "once", 2: "twice"}.get(count, f"{count} times")


def seed_cell(group: list[dict[str, Any]]) -> str:
    """A task table's seeds, each run resumed from its checkpoint marked :data:`RESUMED_MARK`."""
    return ", ".join(f"{r['seed']}{RESUMED_MARK if r['resumed'] else ''}" for r in group)


def resumed_note(task_runs: list[dict[str, Any]], names: list[str]) -> str:
    """The footnote of a task table with resumed runs: which, and how many times (the CSV's ``resumed`` column);
    "" where none was resumed."""
    order = {name: i for i, name in enumerate(names)}
    resumed = sorted((r for r in task_runs if r["resumed"]), key=lambda r: (order.get(r["variant"], 0), r["seed"]))
    if not resumed:
        return ""
    listed = "; ".join(f"{r['variant']} seed {r['seed']} {_times(r['resumed'])}" for r in resumed)
    return (
        f"{RESUMED_MARK} Resumed from its checkpoint (its CSV's `resumed` column): {listed}. At each resume a new "
        "episode starts where the simulator's state was lost; the cut is stored as a truncation."
    )


def resumed_summary(runs: list[dict[str, Any]]) -> str:
    """The page's sentence on resumed runs: how many there are, and how many CSVs predate the column."""
    resumed = sum(1 for r in runs if r["resumed"])
    unlogged = sum(1 for r in runs if not r["resumed_logged"])
    text = (
        f"A run resumed from its checkpoint is marked {RESUMED_MARK} in its task table, with its resumes under the "
        f"table ({resumed} of the {len(runs)} runs)."
    )
    if unlogged:
        text += (
            f" {unlogged} CSVs have no `resumed` column: they were written before the runner took checkpoints, "
            "when a run cut short left no CSV and was made again from its start, so none of them was resumed."
        )
    return text


def task_tables(runs: list[dict[str, Any]], suite_name: str) -> str:
    suite = SUITES[suite_name]
    names = variant_names(suite, None)
    out = []
    for env_id, budget in suite.tasks.items():
        task_runs = [r for r in runs if r["env_id"] == env_id and r["n_timesteps"] == budget]
        if not task_runs:
            continue
        rows = [
            f"**{env_id}** ({budget // 1000}k steps)",
            "",
            "| variant | seeds | final return, mean [95% CI] | AUC, mean [95% CI] | env-steps/s (CPU) |",
            "|---|---|---|---|---|",
        ]
        for name in names:
            group = sorted((r for r in task_runs if r["variant"] == name), key=lambda r: r["seed"])
            if group:
                rows.append(
                    f"| {name} | {seed_cell(group)} "
                    f"| {_fmt(*aggregation.mean_ci([r['final'] for r in group]))} "
                    f"| {_fmt(*aggregation.mean_ci([r['auc'] for r in group]))} "
                    f"| {speed_cell(group)} |"
                )
        note = resumed_note(task_runs, names)
        rows += ["", speed_note(task_runs)] + (["", note] if note else [])
        published = PUBLISHED.get(env_id, {})
        if published:
            rows += [
                "",
                f"Published ({PUBLISHED_SOURCE.get(env_id, 'rl-baselines3-zoo benchmark.md')}): "
                + ", ".join(f"{algo} {value:g} at {budget_label}" for algo, (value, budget_label) in published.items())
                + ".",
            ]
        out.append("\n".join(rows))
    return "\n\n".join(out)


#: Each class's own settings, which the settings table gives at the value each variant runs with: its kwargs' or its
#: zoo entry's, else the class's default (read from the class's signature, so the table follows the code).
OWN_SETTINGS: dict[type, tuple[str, ...]] = {
    MaxEntSAC: ("entropy", "precision"),
    DSPG: ("n_action_samples", "baseline", "clip_objective", "max_grad_norm"),
    SQL: ("ent_coef", "n_value_particles", "n_svgd_particles", "kernel_update_ratio", "precision"),
    EREReplayBuffer: ("eta0", "c_min", "period"),
    PrioritizedReplayBuffer: ("alpha", "beta0", "eps"),
}


#: settings read only with an entropy other than Shannon's (the entropy -> its own settings)
ENTROPY_SETTINGS = {"tsallis": ("entropic_index", "n_entropy_samples"), "renyi": ("order", "n_entropy_samples")}


#: what a setting is, beside its value in the settings table
SETTING_NOTES = {
    "eta0": "annealed linearly to 1 over training",
    "c_min": "the smallest window, in transitions",
    "period": "K, updates per sweep of the window",
    "alpha": "priority exponent",
    "beta0": "importance-sampling exponent, annealed linearly to 1 over training",
    "n_action_samples": "M, actions sampled per state",
    "clip_objective": "the objective whose gradient is clipped",
    "max_grad_norm": "the actor's gradient-norm clip",
    "n_value_particles": "uniform actions per next state for the soft value",
    "n_svgd_particles": "sampler actions per state for SVGD",
    "kernel_update_ratio": "share of the SVGD particles moved",
    "ent_coef": "temperature",
    "entropic_index": "Tsallis' q",
    "n_entropy_samples": "actions sampled per state for the entropy estimate",
}


def _default(klass: type, name: str) -> Any:
    """The default of ``klass``'s own ``__init__`` argument ``name``."""
    return inspect.signature(klass.__dict__["__init__"]).parameters[name].default


def _own_settings(klass: type | None, given: dict[str, Any]) -> list[tuple[str, Any, bool]]:
    """(name, value, set) for each of :data:`OWN_SETTINGS` along ``klass``'s MRO: the value in ``given`` (set) or
    the default of the class that declares it."""
    found: dict[str, tuple[Any, bool]] = {}
    for base in klass.__mro__ if klass is not None else ():
        for name in OWN_SETTINGS.get(base, ()):
            if name not in found:
                found[name] = (given[name], True) if name in given else (_default(base, name), False)
        entropy = found.get("entropy", ("shannon", False))[0]
        for name in ENTROPY_SETTINGS.get(entropy, ()) if base is MaxEntSAC else ():
            found[name] = (given[name], True) if name in given else (_default(base, name), False)
    return [(name, value, is_set) for name, (value, is_set) in found.items()]


def _setting(name: str, value: Any) -> str:
    note = SETTING_NOTES.get(name)
    if name == "period" and value == "rollout":
        note = "K, the transitions collected since the last update (the paper's schedule)"
    return f"`{name}` {value}" + (f" ({note})" if note else "")


def variant_settings(suite_name: str) -> str:
    """The suite's settings table: per variant, its class and replay buffer, and the settings of their own (ERE's
    eta0, c_min and sweep; PER's alpha and beta0; DSPG's M; SQL's particles; the entropy and precision), each at the
    value the variant runs with: set by the suite's kwargs or the variant's zoo entry, or else the class's default.
    "" for a suite none of whose variants has such settings."""
    suite = SUITES[suite_name]
    rows, any_own = [], False
    for name in variant_names(suite, None):
        variant = suite.variants[name]
        cells: dict[str, list[str]] = {"set": [], "default": []}
        per_task = {}
        for env_id in suite.tasks:
            params = suite.hyperparams(name, env_id)
            buffer = params.get("replay_buffer_class")
            settings = _own_settings(variant.algo_class, params)
            settings += _own_settings(buffer, params.get("replay_buffer_kwargs") or {})
            per_task[env_id] = (buffer.__name__ if buffer else "—", settings)
        values = list(per_task.values())
        buffer_name, settings = values[0]
        any_own = any_own or any(task_settings for _, task_settings in values)
        if any(v != values[0] for v in values[1:]):  # a zoo entry per task: each task's values
            for env_id, (_, settings) in per_task.items():
                for setting, value, is_set in settings:
                    cells["set" if is_set else "default"].append(f"{_setting(setting, value)} on {env_id}")
            buffer_name = "; ".join(f"{b} on {t}" for t, (b, _) in per_task.items())
        else:
            for setting, value, is_set in settings:
                cells["set" if is_set else "default"].append(_setting(setting, value))
        if variant.zoo_entry is not None:
            key, conf_file = variant.zoo_entry
            source = f"the `{key}` entry of `{conf_file.name if conf_file else 'zoo_configs/' + key + '.yml'}`"
            cells["set"].insert(0, source)
        rows.append(
            f"| {name} | {variant.algo_class.__name__} | {buffer_name} | {', '.join(cells['set']) or '—'} "
            f"| {', '.join(cells['default']) or '—'} |"
        )
    if not any_own:
        return ""
    return "\n".join(
        [
            "Each variant's class and replay buffer, and the settings of their own, over the suite's common settings: "
            "as the suite's kwargs or the variant's zoo entry set them, else the class's default (read from its "
            "signature when the page is built):",
            "",
            "| variant | class | replay buffer | set by the suite or its zoo entry | the class's defaults |",
            "|---|---|---|---|---|",
            *rows,
        ]
    )


def zoo_differences(suite_name: str, algo: str = "sac") -> str:
    """Where rl_zoo3's own entries for the suite's tasks (``hyperparams/<algo>.yml``) differ from the suite's common
    settings, key by key with the tasks it is so on: the zoo's ``lin_7.3e-4`` on Hopper and Walker2D, a rate decayed
    linearly to 0, is a constant here."""
    suite = SUITES[suite_name]
    entries = yaml.safe_load((RL_ZOO_HYPERPARAMS / f"{algo}.yml").read_text())
    differences: dict[tuple[str, str], list[str]] = defaultdict(list)
    for env_id in suite.tasks:
        for key, value in entries[env_id].items():
            if key not in ("n_timesteps", "policy") and suite.common.get(key) != value:
                differences[(key, str(value))].append(env_id)
    parts = []
    for (key, value), tasks in differences.items():
        where = "every task" if len(tasks) == len(suite.tasks) else " and ".join(tasks)
        text = f"`{key}: {value}` on {where}"
        if key == "learning_rate" and value.startswith("lin_"):
            text += (
                f", a rate decayed linearly from {value[4:]} to 0 over the run, which this suite runs as the constant "
                f"{suite.common.get(key)} on every task"
            )
        parts.append(text)
    if not parts:
        return ""
    return f"rl_zoo3's own entries (`hyperparams/{algo}.yml`) differ from these in: " + "; ".join(parts) + "."


def diagnostics_tables(runs: list[dict[str, Any]], suite_name: str) -> str:
    """Per task, each variant's :data:`~benchmarks.aggregation.DIAGNOSTICS` at its last evaluation, one value per
    seed in seed order, so that a run whose Q-values diverge is told from one that explores too little. A variant
    that logs none of them (DQN and QR-DQN log only their loss) is named under the table; a value it does not log is
    a dash."""
    suite = SUITES[suite_name]
    out = []
    for env_id, budget in suite.tasks.items():
        task_runs = [r for r in runs if r["env_id"] == env_id and r["n_timesteps"] == budget]
        rows, silent = [], []
        for name in variant_names(suite, None):
            group = sorted((r for r in task_runs if r["variant"] == name), key=lambda r: r["seed"])
            if not group:
                continue
            if all(r["diagnostics"][key] is None for r in group for key in aggregation.DIAGNOSTICS):
                silent.append(name)
                continue
            cells = [
                ", ".join("—" if r["diagnostics"][key] is None else f"{r['diagnostics'][key]:.4g}" for r in group)
                for key in aggregation.DIAGNOSTICS
            ]
            rows.append(f"| {name} | {', '.join(str(r['seed']) for r in group)} | " + " | ".join(cells) + " |")
        if not rows:
            continue
        text = [
            f"**{env_id}** ({budget // 1000}k steps)",
            "",
            "| variant | seeds | " + " | ".join(aggregation.DIAGNOSTICS.values()) + " |",
            "|---|---|" + "---|" * len(aggregation.DIAGNOSTICS),
            *rows,
        ]
        if silent:
            text += ["", f"{' and '.join(silent)} {'logs' if len(silent) == 1 else 'log'} none of them."]
        out.append("\n".join(text))
    return "\n\n".join(out)


def comparisons(runs: list[dict[str, Any]], suite_name: str) -> list[tuple[int, list[str]]]:
    """The variants aggregated together: per part of the suite (its number from 1, and its variants that have runs,
    after the baseline).

    Each part is a finished comparison of its own (the plan runs them in turn), so a part whose runs cover only
    some tasks so far never shrinks another part's aggregate to those tasks. A suite without parts is one.
    """
    suite = SUITES[suite_name]
    present = {r["variant"] for r in runs if r["suite"] == suite_name}
    parts = suite.parts or [variant_names(suite, None)]
    groups = []
    for number, part in enumerate(parts, start=1):
        names = [suite.baseline] + [n for n in part if n != suite.baseline and n in present]
        if suite.baseline in present and len(names) > 1:
            groups.append((number, names))
    return groups


def aggregate(
    runs: list[dict[str, Any]], suite_name: str, random_scores: dict[str, float], names: list[str] | None = None
) -> tuple[str, dict[str, Any]]:
    """IQM and optimality gap with 95% stratified bootstrap CIs, and P(variant > baseline), as markdown.

    Over ``names`` (default: every variant with runs), paired on the tasks and seeds that all of them finished;
    then, where two or more tasks have more seeds than all share (:func:`~benchmarks.aggregation.wider_tasks`), on
    those tasks at all their seeds (one such task is only named: its own table shows it);
    then, where some variants lack a task or seeds that the baseline has
    (:func:`~benchmarks.aggregation.variants_with_every_run`), the others on every run of the baseline.
    """
    suite = SUITES[suite_name]
    present = {r["variant"] for r in runs if r["suite"] == suite_name}
    names = [n for n in variant_names(suite, None) if n in present and (names is None or n in names)]
    if suite.baseline not in names or len(names) < 2:
        return "Not enough finished runs for an aggregate yet.", {}
    runs = aggregation.at_budget(runs, suite_name)
    matrices, tasks, seeds = aggregation.paired_matrix(runs, suite, names, random_scores)
    if not tasks:
        return "No task has finished runs of every variant yet.", {}
    table, stats = _aggregate_table(matrices, names, suite.baseline)
    lines = [
        f"Tasks: {_pairing(tasks, seeds)} "
        f"Each score is a run's normalised final return: 1 is {suite.reference_label}; 0 the random policy."
        + (
            " A verdict on learning faster uses the AUC instead, so its P can differ from this table's."
            if any(suite.variants[n].claim_measure == "auc" for n in names if n != suite.baseline)
            else ""
        )
        + _few_seeds(seeds, suite),
        "",
        *table,
    ]
    wider = aggregation.wider_tasks(runs, names, tasks, seeds)
    if len(wider) == 1:
        # an aggregate over one task is that task's table again, with intervals from its few seeds alone
        lines += ["", f"Only {wider[0]} has more paired seeds so far; its task table shows them."]
    elif wider:
        matrices, wide_tasks, wide_seeds = aggregation.paired_matrix(runs, suite, names, random_scores, only=wider)
        lines += [
            "",
            f"The same on the tasks with more seeds, at all of them: {_pairing(wide_tasks, wide_seeds)}"
            + _few_seeds(wide_seeds, suite),
            "",
            *_aggregate_table(matrices, names, suite.baseline)[0],
        ]
    complete, lacking = aggregation.variants_with_every_run(runs, suite, names)
    if len(complete) > 1 and lacking:
        matrices, full_tasks, full_seeds = aggregation.paired_matrix(runs, suite, complete, random_scores)
        if len(full_tasks) > len(tasks) or len(full_seeds) > len(seeds):
            lines += [
                "",
                f"The same on every task of {suite.baseline}, without "
                + "; ".join(f"{name} ({' and '.join(gaps)})" for name, gaps in lacking.items())
                + f": {_pairing(full_tasks, full_seeds)}"
                + _few_seeds(full_seeds, suite),
                "",
                *_aggregate_table(matrices, complete, suite.baseline)[0],
            ]
    return "\n".join(lines), stats


def _pairing(tasks: list[str], seeds: list[int]) -> str:
    """The caption's tasks and the seeds paired on each of them."""
    return f"{', '.join(tasks)}; seeds {', '.join(map(str, seeds))} ({len(seeds)} per task, paired)."


def _few_seeds(seeds: list[int], suite: Suite) -> str:
    """The caption's warning where fewer than 3 seeds per task are paired so far, with the suite's plan."""
    if len(seeds) >= 3:
        return ""
    planned = defaultdict(list)
    for env_id, plan in suite.seeds.items():
        planned[len(plan)].append(env_id)
    plan = (
        f"{next(iter(planned))} seeds"
        if len(planned) == 1
        else ", ".join(f"{n} seeds on {' and '.join(tasks)}" for n, tasks in planned.items())
    )
    return (
        f" **Only {len(seeds)} seed{'s' * (len(seeds) != 1)} per task so far: the intervals and probabilities are not"
        f" yet meaningful** (the plan is {plan})."
    )


def _aggregate_table(
    matrices: dict[str, np.ndarray], names: list[str], baseline: str
) -> tuple[list[str], dict[str, Any]]:
    """The aggregate's markdown table (IQM, optimality gap, P(variant > baseline), rliable's 95% stratified
    bootstrap CIs, :func:`~benchmarks.aggregation.interval_estimates`) and its statistics, for the figures."""
    points, intervals, improvement = aggregation.interval_estimates(matrices, names, baseline)
    lines = [
        f"| variant | IQM [95% CI] | optimality gap [95% CI] | P(variant > {baseline}) [95% CI] |",
        "|---|---|---|---|",
    ]
    for name in names:
        iqm, gap = points[name]
        (iqm_low, gap_low), (iqm_high, gap_high) = intervals[name]
        if name in improvement:
            point, (low, high) = improvement[name]
            prob = f"{point:.2f} [{low:.2f}, {high:.2f}]"
        else:
            prob = "—"
        iqm_text, gap_text = f"{iqm:.3f} [{iqm_low:.3f}, {iqm_high:.3f}]", f"{gap:.3f} [{gap_low:.3f}, {gap_high:.3f}]"
        lines.append(f"| {name} | {iqm_text} | {gap_text} | {prob} |")
    return lines, {"matrices": matrices, "points": points, "intervals": intervals, "names": names}


#: an Atari variant whose mean normalised final return is within this of 0 (the random policy's) has, on that game,
#: learned nothing that its score shows
NEAR_RANDOM = 0.05


def verdicts(runs: list[dict[str, Any]], suite_name: str, random_scores: dict[str, float]) -> str:
    """A plain-words verdict per variant, written only once it and the baseline have every planned run.

    The rule, the same for every variant: the probability of improvement over the baseline (rliable, 95%
    stratified bootstrap CI) on the measure the variant's paper speaks of (:attr:`Variant.claim_measure`: the
    final return, or the AUC for claims about learning faster). Its interval above 0.5: the variant is ahead;
    below 0.5: behind; across 0.5: not told apart at this budget, which is no test of equivalence. The tasks on which
    it is ahead or behind are those where its mean's 95% CI lies wholly above or below the baseline's. Where some
    tasks have more seeds than all share (:func:`~benchmarks.aggregation.wider_tasks`), the probability on those
    tasks at all their seeds follows. Then: the P of each task alone
    (:func:`~benchmarks.aggregation.per_task_probability`); for a verdict of ahead or behind, the P without the task
    it leans on most; where no resample could put the interval on one side of 0.5, why
    (:func:`_bound_note`); on Atari, what the scores say was learned (:func:`atari_reading`); and, for a suite of
    several verdicts, each one's interval at the Bonferroni-adjusted level ``1 - FAMILY_ALPHA / m``, m the verdicts
    the suite plans (drawn yet or not).
    """
    suite = SUITES[suite_name]
    planned = {(t, s) for t in suite.tasks for s in suite.seeds[t]}
    runs = aggregation.at_budget(runs, suite_name)
    done: dict[str, set[tuple[str, int]]] = defaultdict(set)
    for run in runs:
        done[run["variant"]].add((run["env_id"], run["seed"]))
    claimed = _claimed(suite)
    # the family a verdict is corrected for is every verdict the suite plans, drawn yet or not: a verdict drawn
    # while others wait is corrected as it will be when all are in
    lines = []
    for name in claimed:
        variant = suite.variants[name]
        head = f"- **{name}**. Claim: {variant.claim}."
        missing = len(planned - done[name]) + len(planned - done[suite.baseline])
        if missing:
            noun, verb = ("run", "is") if missing == 1 else ("runs", "are")
            pending = f"{missing} planned {noun} of it and {suite.baseline} {verb} not done"
            lines.append(f"{head} Verdict pending: {pending}.")
            continue
        key = variant.claim_measure
        matrices, tasks, seeds = aggregation.paired_matrix(runs, suite, [name, suite.baseline], random_scores, key=key)
        prob, (low, high) = aggregation.probability_of_improvement(matrices, name, suite.baseline)
        word = _word(low, high)
        ahead, behind = [], []
        for task in tasks:
            mine = aggregation.mean_ci([r[key] for r in runs if r["variant"] == name and r["env_id"] == task])
            base = aggregation.mean_ci([r[key] for r in runs if r["variant"] == suite.baseline and r["env_id"] == task])
            if mine[1] > base[2]:
                ahead.append(task)
            elif mine[2] < base[1]:
                behind.append(task)
        where = f" Ahead on {', '.join(ahead) or 'no task'}; behind on {', '.join(behind) or 'no task'}."
        measure = "AUC" if key == "auc" else "final return"
        wider = aggregation.wider_tasks(runs, [name, suite.baseline], tasks, seeds)
        also = ""
        if wider:
            wide, wide_tasks, wide_seeds = aggregation.paired_matrix(
                runs, suite, [name, suite.baseline], random_scores, key, wider
            )
            wide_prob, (wide_low, wide_high) = aggregation.probability_of_improvement(wide, name, suite.baseline)
            also = (
                f" On {' and '.join(wide_tasks)} at all their {len(wide_seeds)} seeds it is "
                f"{_word(wide_low, wide_high)} {suite.baseline}: P = {wide_prob:.2f} [{wide_low:.2f}, {wide_high:.2f}]."
            )
        caveat = " (a test of a difference, not of equivalence)" if word == "not told apart from" else ""
        per_task = aggregation.per_task_probability(runs, suite, name, suite.baseline, key, random_scores)
        tasks_p = " Per task, P = " + ", ".join(f"{t} {p:.2f}" for t, p in per_task.items()) + "."
        extra = _leaning_note(matrices, tasks, name, suite.baseline, word)
        extra += _bound_note(runs, matrices, tasks, name, suite.baseline, key, word)
        if suite.atari:
            extra += atari_reading(runs, suite, name, random_scores, behind)
        if len(claimed) > 1:
            level = aggregation.bonferroni_level(len(claimed))
            _, (adj_low, adj_high) = aggregation.probability_of_improvement(matrices, name, suite.baseline, level)
            extra += (
                f" Bonferroni-adjusted for the suite's {len(claimed)} verdicts ({100 * level:.4g}% CI): "
                f"[{adj_low:.2f}, {adj_high:.2f}], {_word(adj_low, adj_high)} {suite.baseline}."
            )
        lines.append(
            f"{head} On the {measure}, {name} is **{word}** {suite.baseline} at this budget{caveat}: "
            f"P({name} > {suite.baseline}) = {prob:.2f} [{low:.2f}, {high:.2f}] over {len(tasks)} "
            f"task{'s' * (len(tasks) != 1)} and {len(seeds)} seeds.{also}{where}{tasks_p}{extra}"
        )
    return "\n".join(lines)


def _leaning_note(matrices: dict[str, np.ndarray], tasks: list[str], name: str, baseline: str, word: str) -> str:
    """For a verdict of ahead (behind) over two or more tasks, the same P without the task of the highest (lowest)
    P, at the same seeds: whether the verdict rests on that one task."""
    if word == "not told apart from" or len(tasks) < 2:
        return ""
    per_task = aggregation.task_probabilities(matrices, name, baseline)
    drop = int(np.argmax(per_task) if word == "ahead of" else np.argmin(per_task))
    keep = [i for i in range(len(tasks)) if i != drop]
    rest = {n: matrices[n][:, keep] for n in (name, baseline)}
    prob, (low, high) = aggregation.probability_of_improvement(rest, name, baseline)
    after = _word(low, high)
    text = (
        f" Without {tasks[drop]}, the task of its {'highest' if word == 'ahead of' else 'lowest'} P, it would be "
        f"{after} {baseline}: P = {prob:.2f} [{low:.2f}, {high:.2f}] over the other {len(keep)} "
        f"task{'s' * (len(keep) != 1)}"
    )
    return text + (f", so the verdict rests on {tasks[drop]}." if after != word else ".")


def _bound_note(
    runs: list[dict[str, Any]],
    matrices: dict[str, np.ndarray],
    tasks: list[str],
    name: str,
    baseline: str,
    key: str,
    word: str,
) -> str:
    """Where no resample could carry P's interval past 0.5 on one side, why: P is a mean over tasks of a share of
    run pairs, so it is at most the mean of each task's best pair (at least that of its worst). A task whose runs
    all tie gives 0.5 in every resample (a tie counts half), one where every run is below every run of the other
    gives 0, and the verdict's interval is then pinned to its side of 0.5 by those tasks, not by evidence of parity."""
    pairs = [aggregation.pair_scores(matrices[name][:, i], matrices[baseline][:, i]) for i in range(len(tasks))]
    ceiling, floor = float(np.mean([p.max() for p in pairs])), float(np.mean([p.min() for p in pairs]))
    if word != "behind" and ceiling <= 0.5:
        side, bound, best = "rise above", ceiling, [p.max() for p in pairs]
    elif word != "ahead of" and floor >= 0.5:
        side, bound, best = "fall below", floor, [p.min() for p in pairs]
    else:
        return ""
    reasons = []
    for task, pair, limit in zip(tasks, pairs, best, strict=True):
        values = {r[key] for r in runs if r["env_id"] == task and r["variant"] in (name, baseline)}
        if (pair == 0.5).all() and len(values) == 1:
            reasons.append(
                f"every run of both on {task} ends at {next(iter(values)):.1f}, a tie, which counts half (P = 0.5 "
                "there in every resample)"
            )
        elif limit == 0 and side == "rise above":  # the best pair is below: every pair is
            reasons.append(f"every {name} run on {task} ends below every {baseline} run (P = 0 there)")
        elif limit == 1 and side == "fall below":
            reasons.append(f"every {name} run on {task} ends above every {baseline} run (P = 1 there)")
        elif limit == 0.5:
            beyond, sign = ("above", "≤") if side == "rise above" else ("below", "≥")
            reasons.append(f"no {name} run on {task} ends {beyond} a {baseline} run, and some tie (P {sign} 0.5 there)")
    terms = " + ".join(f"{b:g}" for b in best)
    return (
        f" This interval cannot {side} 0.5 in any resample: {'; '.join(reasons) or 'the runs are so ordered'}; so P, "
        f"a mean over tasks, is {'at most' if side == 'rise above' else 'at least'} the mean of each task's "
        f"{'best' if side == 'rise above' else 'worst'} pair, ({terms}) / {len(tasks)} = {bound:.2f}, and the "
        f"rule's '{'behind' if side == 'rise above' else 'ahead'}' needs the interval wholly "
        f"{'below' if side == 'rise above' else 'above'} 0.5."
    )


def atari_reading(
    runs: list[dict[str, Any]], suite: Suite, name: str, random_scores: dict[str, float], behind: list[str]
) -> str:
    """What a variant's Atari scores say it learned, game by game: a tie of every run of both variants; each run's
    games all scoring alike in its last evaluation where the other variant's do not (a held action's score: a
    near-uniform policy's argmax can be one action for the whole game, ``python -m benchmarks.atari_constant_actions``);
    a mean normalised final return within :data:`NEAR_RANDOM` of the random policy's. Where every game is one of the
    last two, it says plainly that the variant learned nothing that its scores show, and names the games it is
    ``behind`` the baseline on (the verdict's per-task rule)."""
    parts, nothing = [], True
    for task in suite.tasks:
        mine = sorted((r for r in runs if r["variant"] == name and r["env_id"] == task), key=lambda r: r["seed"])
        base = [r for r in runs if r["variant"] == suite.baseline and r["env_id"] == task]
        if not mine:
            continue
        finals = [r["final"] for r in mine]
        score = float(np.mean([aggregation.normalise(v, task, suite, random_scores) for v in finals]))
        held = all(r["final_std"] == 0 for r in mine)
        near = abs(score) < NEAR_RANDOM
        tie = base and len({r["final"] for r in mine + base}) == 1
        if tie:
            text = f"on {task} every run of it and of {suite.baseline} ends at {finals[0]:.1f}, a tie"
        else:
            text = f"on {task} it ends at {np.mean(finals):.1f}"
        if near:
            text += f", within {NEAR_RANDOM} of the random policy's score (normalised {score:.2f})"
        if held and not tie:
            text += (
                f"; each of its runs scores the same in every game of its last evaluation "
                f"({', '.join(f'{v:.1f}' for v in finals)}): a held action's score "
                "(`python -m benchmarks.atari_constant_actions`), not a learned policy's"
            )
        parts.append(text)
        nothing = nothing and (near or held)
    if not parts:
        return ""
    lag = f", and it is behind {suite.baseline} on {' and '.join(behind)}" if behind else ""
    head = f" **{name} learned nothing that its scores show on these games{lag}**: " if nothing else f" {name}: "
    return head + "; ".join(parts) + "."


def _word(low: float, high: float) -> str:
    """The verdict's rule: the CI above 0.5 is ahead, below 0.5 behind, across 0.5 not told apart."""
    return "ahead of" if low > 0.5 else "behind" if high < 0.5 else "not told apart from"


def aggregate_figures(stats: dict[str, Any], stem: str, folder: Path) -> list[Path]:
    """The rliable aggregate figure and performance profile of one comparison, as ``<stem>_aggregate.png`` and
    ``<stem>_profile.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import plot_utils

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    if stats:
        names = stats["names"]
        fig, _ = plot_utils.plot_interval_estimates(
            stats["points"],
            stats["intervals"],
            metric_names=["IQM", "Optimality gap"],
            algorithms=names,
            xlabel="normalised score",
        )
        paths.append(folder / f"{stem}_aggregate.png")
        fig.savefig(paths[-1], dpi=80, bbox_inches="tight")
        plt.close(fig)
        thresholds = np.linspace(0.0, 1.5, 61)
        distributions, distribution_cis = aggregation.performance_profiles(stats["matrices"], thresholds)
        fig, ax = plt.subplots(figsize=(5, 3.2))
        plot_utils.plot_performance_profiles(
            distributions,
            thresholds,
            performance_profile_cis=distribution_cis,
            ax=ax,
            xlabel=r"normalised score $\tau$",
            colors=dict(zip(names, plt.cm.tab10.colors, strict=False)),
        )
        ax.legend(names, fontsize=7)
        paths.append(folder / f"{stem}_profile.png")
        fig.savefig(paths[-1], dpi=80, bbox_inches="tight")
        plt.close(fig)
    return paths


def curve_figure(runs: list[dict[str, Any]], suite_name: str, folder: Path) -> list[Path]:
    """The suite's learning curves, one panel per task, as ``<suite>_curves.png``."""
    from benchmarks.tables import plot_curves

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    suite = SUITES[suite_name]
    panels: dict[str, dict[str, list[tuple[list[int], list[float]]]]] = {}
    for env_id in suite.tasks:
        for name in variant_names(suite, None):
            curves = [(r["steps"], r["returns"]) for r in runs if r["env_id"] == env_id and r["variant"] == name]
            if curves:
                panels.setdefault(env_id.replace("BulletEnv-v0", ""), {})[name] = curves
    if panels:
        paths.append(plot_curves(panels, folder / f"{suite_name}_curves.png"))
    return paths


#: suites whose page section has the aggregate IQM against env steps (:func:`iqm_curve_figure`)
IQM_CURVE_SUITES = ("pybullet",)


def iqm_curve_figure(
    steps: list[int], points: dict[str, np.ndarray], intervals: dict[str, np.ndarray], baseline: str, path: Path
) -> Path:
    """The IQM-against-steps curves, one panel per variant against the baseline, drawn by rliable's
    ``plot_utils.plot_sample_efficiency_curve`` (the IQM, its 95% CI as a band)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import plot_utils

    others = [n for n in points if n != baseline]
    columns = min(4, len(others))
    rows = -(-len(others) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.6 * columns, 3.0 * rows), squeeze=False, sharey=True)
    colours = dict(zip(points, plt.cm.tab10.colors, strict=False))
    frames = np.array(steps) / 1000
    for ax, name in zip(axes.flat, others, strict=False):
        plot_utils.plot_sample_efficiency_curve(
            frames,
            {n: points[n] for n in (baseline, name)},
            {n: intervals[n] for n in (baseline, name)},
            algorithms=[baseline, name],
            colors={n: colours[n] for n in (baseline, name)},
            ax=ax,
            xlabel="env steps (thousands)",
            ylabel="IQM normalised score",
            labelsize="small",
            ticklabelsize="small",
        )
        ax.set_title(name, fontsize="small")
        ax.legend(ax.get_lines()[:2], [baseline, name], fontsize=6, loc="upper left")
    for ax in list(axes.flat)[len(others) :]:
        ax.set_visible(False)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def iqm_curve_section(
    runs: list[dict[str, Any]], suite_name: str, random_scores: dict[str, float], folder: Path
) -> list[str]:
    """The page lines of the suite's IQM-against-steps figure (``<suite>_iqm_curve.png``) and its caption."""
    suite, reps = SUITES[suite_name], aggregation.BOOTSTRAP_REPS
    steps, points, intervals, tasks, seeds = aggregation.iqm_curves(runs, suite_name, random_scores)
    if not steps:
        return []
    path = iqm_curve_figure(steps, points, intervals, suite.baseline, folder / f"{suite_name}_iqm_curve.png")
    last = {name: (points[name][-1], intervals[name][0][-1], intervals[name][1][-1]) for name in points}
    return [
        "",
        "### Aggregate IQM against env steps",
        "",
        f"At each evaluation step, the IQM of the normalised evaluation return over {_pairing(tasks, seeds)[:-1]}, "
        f"with its 95% stratified bootstrap CI as a band ({reps} resamples, rliable's sample-efficiency "
        f"curve); each panel is one variant against {suite.baseline}. 1 is {suite.reference_label}, 0 the random "
        "policy. rliable's bootstrap resamples the runs of each step apart, so the last step's interval is not the "
        f"aggregate table's to the digit (its IQM is). At {steps[-1] // 1000}k steps: "
        + ", ".join(f"{name} {iqm:.3f} [{low:.3f}, {high:.3f}]" for name, (iqm, low, high) in last.items())
        + ".",
        *_figure_lines([path]),
    ]


DIAGNOSTICS_NOTE = (
    "What each run logged at its last evaluation (its CSV's last row; a run with a TensorBoard log has them at "
    "every update, under `train/`), one value per seed, each a mean over the gradient steps of the last update "
    "(one `train()` call): the critics' mean Q and mean target, the policy's entropy beside the target that a "
    "learned entropy coefficient steers it to, and the coefficient (SB3's `ent_coef`). Q-values that diverge show "
    "in the first two columns; a policy that explores too little, or one that stays near uniform, in the entropy "
    "and the coefficient."
)


#: where the Atari suite's random and human scores come from
ATARI_SCORES_SOURCE = "DQN Zoo's (google-deepmind/dqn_zoo, `dqn_zoo/atari_data.py`)"


def atari_scores_text() -> str:
    """The page's words on the Atari normalisation: the source of the random and human scores, and each game's."""
    suite = SUITES["atari"]
    games = ", ".join(
        f"{env_id.replace('NoFrameskip-v4', '')} {suite.random[env_id]:g} and {suite.reference[env_id]:g}"
        for env_id in suite.tasks
    )
    return f"{ATARI_SCORES_SOURCE} random and human scores ({games})"


def _claimed(suite: Suite) -> list[str]:
    """The variants with a claim, in run order: the verdicts the suite plans, the family each is corrected for."""
    return [n for n in variant_names(suite, None) if n != suite.baseline and suite.variants[n].claim]


def page(out: Path, random_scores: dict[str, float], figures_folder: Path, page_path: Path) -> str:
    runs = aggregation.read_runs(out)
    reps, alpha = aggregation.BOOTSTRAP_REPS, aggregation.FAMILY_ALPHA
    sections = [
        "# Benchmark: every variant at 100k steps, with confidence intervals",
        "",
        "Built by `python -m benchmarks.report` from the CSVs in `docs/results/benchmark/`, which "
        "`python -m benchmarks.run` writes (one per run; see its docstring for the protocol). Each run: 10 "
        "deterministic evaluation episodes every 5k steps on an environment seeded apart from training; the final "
        "return is the last evaluation, the AUC the mean of the curve. env-steps/s is per CPU second of training "
        "(one torch thread, evaluations left out); it compares only runs on one kind of CPU, so each task table says "
        "which CPUs its runs ran on (each run records it; the earliest runs did not). Normalised score: "
        "(return - random) / (reference - random), "
        "random = the uniform random policy's mean return over 100 episodes, reference = the zoo's published "
        "score. A run cut short (a session's end, a killed process) resumes from its checkpoint, taken every 10 "
        "minutes: weights, optimizers, replay buffer, counters and RNG states come back, and a new episode starts "
        "where the simulator's state was lost (the cut is stored as a truncation); each CSV's `resumed` column "
        f"counts its resumes. {resumed_summary(runs)} A run longer than a session keeps its checkpoints in "
        "`benchmarks/checkpoints/`, committed when the session ends, and the next session resumes it from there. "
        "Aggregates: rliable's IQM and optimality gap with 95% stratified bootstrap CIs "
        f"({reps} resamples) and the probability of improvement over the baseline.",
        "",
        "Random-policy returns: " + ", ".join(f"{k} {v:.1f}" for k, v in random_scores.items()) + ".",
        "",
        "Settings. PyBullet: every variant runs rl_zoo3's PyBullet SAC values ("
        + ", ".join(f"{k} {v}" for k, v in PYBULLET_COMMON.items() if k != "policy_kwargs")
        + f"), with networks {PYBULLET_COMMON['policy_kwargs']['net_arch']} instead of the zoo's [400, 300] (a 2-core "
        "CPU runs those about 4x slower) and without gSDE (DSPG, SQL and the sampled Tsallis estimate need the plain "
        "Gaussian actor). "
        + zoo_differences("pybullet")
        + " Each variant's own settings (ERE's window, PER's exponents, DSPG's M, SQL's particles and temperature, "
        "the entropy and the precision) are in its suite's settings table, read from the suite's kwargs and the "
        "classes' defaults. Discrete: each algorithm's tuned zoo entry (rl_zoo3's `dqn.yml` and "
        "`qrdqn.yml`, the package's `sacd.yml` with 3-step returns on Acrobot and LunarLander, and `soft_dqn.yml`), "
        "at the budget of the task. Precision: SB3's SAC defaults ([256, 256], batch 256, one gradient step per env "
        "step) with the zoo's learning rate 1e-3 on Pendulum-v1, SB3's SAC against MaxEntSAC with "
        '`precision="bf16"` (MaxEntSAC at float32 computes SB3\'s SAC to 1e-5); bf16 runs are made only where '
        "bfloat16 has hardware (AMX or AVX-512 BF16, or a GPU), since elsewhere they would train in float32. "
        "`precision_pybullet`: the same "
        "comparison at the PyBullet setting, on HalfCheetah and Hopper; its runs are the `pybullet` suite's own "
        "(borrowed, made once). `tuning`: the best entry of the 30-trial `sac_ere` study on HalfCheetah "
        "(`benchmarks/tuned/`, trials of 50k steps, see the zoo guide) against the default it was tuned from, the "
        "`pybullet` suite's `MaxEntSAC ERE` (borrowed), at 100k steps; the tuned entry sets its own values, "
        "nets [64, 64] and `learning_starts` 10k as the default has them. "
        "`atari`: the SACD paper's own claim, at its budget of 100k steps (400k frames), on Pong, Breakout and Space "
        "Invaders (`NoFrameskip-v4`, SB3's `AtariWrapper` and 4 stacked frames, as the zoo trains Atari; an "
        "evaluation counts whole games at their unclipped score): SACD at the paper's settings (`sacd.yml`) but "
        "the package's target entropy, 0.5 log|A| instead of the paper's 0.98 log|A| (see the SACD page), "
        "against rl_zoo3's Atari DQN with `learning_starts` 20k as SACD has it, since the zoo's 100k would leave "
        "nothing to learn from at this budget (its epsilon, decayed over the first 10% of the steps, is then 0.01 "
        "when learning starts); 3 seeds. Its scores are human-normalised, the Atari rule: 0 is the random and 1 the "
        f"human score, {atari_scores_text()}. An evaluation scores the deterministic policy, its argmax, whatever it "
        "learned: a near-uniform SACD policy's argmax can be one action for the whole game, which scores alike in "
        "every game (on Space Invaders 0, 270 or 285, by the action; `python -m "
        "benchmarks.atari_constant_actions` prints each action's score), so read SACD's Atari returns beside the "
        "suite's diagnostics (its entropy against log|A|, the uniform policy's).",
        "",
        "Verdicts are written per variant once it and the baseline have every planned run (all tasks, all seeds), "
        "by one rule: rliable's probability of improvement over the baseline, on the final return or, for claims "
        "about learning faster, on the AUC; its 95% CI above 0.5 is ahead, below 0.5 behind, across 0.5 not told "
        'apart. The rule tests for a difference: "not told apart" says that these runs show none, not that there '
        "is none, so it is never a finding of equivalence (that would need an equivalence test with a stated margin, "
        "e.g. two one-sided tests on the normalised score, which this page does not make). Each verdict is drawn at "
        "95% on its own, without a multiple-comparison correction: beside each verdict of a suite that plans m > 1 of "
        f"them (the `pybullet` suite plans {len(_claimed(SUITES['pybullet']))}; a verdict drawn while others wait is "
        "corrected for all m), its interval at the Bonferroni-adjusted level "
        f"1 - {alpha}/m says whether it stands the correction. Each verdict also gives the P of each task "
        "alone (rliable's probability of improvement on that task, at the seeds both have there), and, for an ahead "
        "or behind over several tasks, the P without the task of its highest (lowest) P, at the same seeds: "
        "whether it rests on one task. Where tasks have different numbers of seeds (the discrete suite), aggregates "
        "and verdicts are given "
        "on every task at the seeds all share, then on the tasks with more seeds at all of theirs. Where a variant "
        "lacks runs that the baseline has (a task, or some of its seeds), the aggregate is given again without it, "
        "on every run of the baseline. "
        "The runs are made in the order SB3 SAC, ERE and PER+ERE; then SQL, Tsallis and DSPG; then bf16 "
        "(bf16 on HalfCheetah and Hopper, the `precision_pybullet` comparison, ahead of the others). "
        "A suite in parts has one aggregate per part (its variants and the baseline, paired on the tasks and seeds "
        "they all finished), so that a part still under way does not narrow the others.",
    ]
    for suite_name, suite in SUITES.items():
        if suite_name in OWN_PAGES:
            continue
        suite_runs = aggregation.runs_of(runs, suite_name)
        planned = sum(len(suite.seeds[t]) for t in suite.tasks) * len(suite.variants)
        sections += [
            "",
            f"## Suite `{suite_name}`",
            "",
            f"{len(suite_runs)} of {planned} planned runs {'is' if len(suite_runs) == 1 else 'are'} done.",
        ]
        if not suite_runs:
            continue
        settings = variant_settings(suite_name)
        if settings:
            sections += ["", "### Settings of each variant", "", settings]
        sections += ["", "### Verdicts", "", verdicts(suite_runs, suite_name, random_scores)]
        groups = comparisons(suite_runs, suite_name)
        for number, names in groups:
            text, stats = aggregate(suite_runs, suite_name, random_scores, names)
            stem = suite_name if len(suite.parts) <= 1 else f"{suite_name}_part{number}"
            title = "Aggregate" if len(suite.parts) <= 1 else f"Aggregate, part {number}: {', '.join(names[1:])}"
            sections += ["", f"### {title}", "", text]
            sections += _figure_lines(aggregate_figures(stats, stem, figures_folder))
        if not groups:
            sections += ["", "### Aggregate", "", "Not enough finished runs for an aggregate yet."]
        if suite_name in IQM_CURVE_SUITES:
            sections += iqm_curve_section(suite_runs, suite_name, random_scores, figures_folder)
        sections += _figure_lines(curve_figure(suite_runs, suite_name, figures_folder))
        sections += ["", "### Per task", "", task_tables(suite_runs, suite_name)]
        diagnostics = diagnostics_tables(suite_runs, suite_name)
        if diagnostics:
            sections += ["", "### Diagnostics at the last evaluation", "", DIAGNOSTICS_NOTE, "", diagnostics]
    text = "\n".join(sections) + "\n"
    page_path.write_text(text)
    return text


def _figure_lines(paths: list[Path]) -> list[str]:
    """The page's Markdown lines that show these figures, each after a blank line (the page is in ``docs/results``)."""
    lines = []
    for path in paths:
        relative = Path("../_static/benchmark") / path.name
        lines += ["", f"![{path.stem}]({relative.as_posix()})"]
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=RESULTS_DIR, help="the runner's results folder")
    parser.add_argument("--page", type=Path, default=PAGE)
    parser.add_argument("--figures", type=Path, default=FIGURES)
    parser.add_argument("--random-scores", action="store_true", help="measure the random policy per task and stop")
    args = parser.parse_args(argv)
    if args.random_scores:
        env_ids = [env_id for suite in SUITES.values() for env_id in suite.tasks if env_id not in suite.random]
        scores = aggregation.measure_random_scores(env_ids)
        aggregation.RANDOM_SCORES.parent.mkdir(parents=True, exist_ok=True)
        with open(aggregation.RANDOM_SCORES, "w", newline="") as file:
            writer = csv.writer(file)
            writer.writerow(["env_id", "random_return", "episodes", "seed"])
            for env_id, value in scores.items():
                writer.writerow([env_id, f"{value:.4f}", 100, 0])
        return
    page(args.out, aggregation.read_random_scores(), args.figures, args.page)
    print(args.page)


if __name__ == "__main__":
    main()
