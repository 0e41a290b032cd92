"""Every continuous-action variant of the package beside SB3's SAC on the PyBullet tasks, one setting.

    python -m benchmarks.pybullet_suite run --worker 0 --workers 2 &   # two processes on two cores,
    python -m benchmarks.pybullet_suite run --worker 1 --workers 2     # each takes every other run
    python -m benchmarks.pybullet_suite table                          # tables from the CSVs so far
    python -m benchmarks.pybullet_suite plot                           # learning curves, docs/_static/

One setting for every variant, so that a difference in the table comes from the variant alone: rl_zoo3's
SAC values for the PyBullet tasks (learning rate 7.3e-4, batch 256, buffer 300k, gamma 0.98, tau 0.02,
8 updates every 8 steps, automatic temperature) with three changes that make 3 seeds of 4 tasks and 11
variants fit a 2-core CPU machine: networks [64, 64] instead of [400, 300], ``learning_starts`` 1000
instead of 10000, and no gSDE (DSPG, SQL and the sampled Tsallis and Rényi estimates need the plain
Gaussian actor). Budgets are ``--steps`` (default 20k) per run.

Groups of variants (``--groups``), in the order runs are made:

- ``buffers`` (docs/guide/buffers.md): SB3 SAC; MaxEntSAC with uniform, ERE, PER and PER+ERE replay.
- ``entropies`` (docs/guide/entropies.md): MaxEntSAC with Tsallis q=2, Rényi order 2 (8 entropy
  samples), an ensemble of 3.
- ``algorithms`` (docs/modules/maxent_sac.md): MaxEntSAC with OAC, DSPG (4 action samples), SQL
  (alpha 0.1, its default).
- ``dspg`` (docs/modules/dspg.md): DSPG with the clip on the mean's gradient (earlier builds) or the summed
  objective's (the authors'), with a per-state baseline, and with the authors' 100 action samples.

Runs go group by group (in ``--groups`` order), then seed by seed over tasks and variants, so a
cut-off suite still has whole seeds of the first groups. Each run evaluates ``--eval-episodes``
deterministic episodes every ``--eval-freq`` steps and at the end; the final return is the last
evaluation, the AUC the mean of all of them. env-steps/s is the training process's CPU time
(``time.process_time``, one torch thread) without the evaluations, so runs of two workers sharing a
machine stay comparable. Each finished run is appended to
``<out>/runs_w<worker><tag>.csv``; a restarted worker skips the runs already there.
"""

from __future__ import annotations

import argparse
import copy
import csv
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import SAC

from benchmarks.envs import evaluation_env
from benchmarks.run import LearningCurve, train
from benchmarks.suites import PYBULLET_COMMON
from benchmarks.tables import plot_curves
from sb3_maxent import DSPG, SQL, EREReplayBuffer, MaxEntSAC, PrioritizedEREReplayBuffer, PrioritizedReplayBuffer
from sb3_maxent.envs import register_env_package

TASKS = [
    "InvertedPendulumSwingupBulletEnv-v0",
    "ReacherBulletEnv-v0",
    "HalfCheetahBulletEnv-v0",
    "HopperBulletEnv-v0",
]

#: rl_zoo3's SAC settings for the PyBullet tasks, with the three changes the module docstring gives: the
#: benchmark's setting (benchmarks.suites) with learning_starts 1000 for these 20k-step runs.
COMMON: dict[str, Any] = {**PYBULLET_COMMON, "learning_starts": 1000}

#: group -> variant -> (class, constructor arguments over COMMON)
GROUPS: dict[str, dict[str, tuple[type, dict[str, Any]]]] = {
    "buffers": {
        "SB3 SAC": (SAC, {}),
        "MaxEntSAC uniform": (MaxEntSAC, {}),
        "MaxEntSAC ERE": (MaxEntSAC, {"replay_buffer_class": EREReplayBuffer}),
        "MaxEntSAC PER": (MaxEntSAC, {"replay_buffer_class": PrioritizedReplayBuffer}),
        "MaxEntSAC PER+ERE": (MaxEntSAC, {"replay_buffer_class": PrioritizedEREReplayBuffer}),
    },
    "entropies": {
        "MaxEntSAC Tsallis q=2": (MaxEntSAC, {"entropy": "tsallis", "entropic_index": 2.0}),
        "MaxEntSAC Rényi order 2": (MaxEntSAC, {"entropy": "renyi", "order": 2.0, "n_entropy_samples": 8}),
        "MaxEntSAC ensemble K=3": (MaxEntSAC, {"n_policies": 3}),
    },
    "algorithms": {
        "MaxEntSAC OAC": (MaxEntSAC, {"exploration": "oac"}),
        "DSPG": (DSPG, {"n_action_samples": 4}),
        "SQL": (SQL, {"ent_coef": 0.1}),
    },
    # docs/modules/dspg.md: which of the authors' choices moves DSPG on a PyBullet task (issue 16)
    "dspg": {
        "DSPG clip mean (earlier)": (DSPG, {"n_action_samples": 10, "clip_objective": "mean"}),
        "DSPG clip sum (authors')": (DSPG, {"n_action_samples": 10}),
        "DSPG clip sum + baseline": (DSPG, {"n_action_samples": 10, "baseline": True}),
        "DSPG clip sum, 100 samples": (DSPG, {"n_action_samples": 100}),
    },
}
VARIANTS = {name: spec for group in GROUPS.values() for name, spec in group.items()}
#: the rows each group's table compares against (they are run once, in ``buffers``)
BASELINES = ("SB3 SAC", "MaxEntSAC uniform")

FIELDS = [
    "variant",
    "env_id",
    "seed",
    "n_timesteps",
    "final_return",
    "auc",
    "cpu_steps_per_second",
    "wall_steps_per_second",
    "eval_steps",
    "eval_returns",
]


def run_one(variant: str, env_id: str, seed: int, args: argparse.Namespace) -> dict[str, Any]:
    th.set_num_threads(1)
    algo_class, extra = VARIANTS[variant]
    # a fresh copy per run: SB3's SAC writes use_sde into the policy_kwargs it is given
    kwargs = copy.deepcopy({**COMMON, **extra})
    model = algo_class("MlpPolicy", env_id, seed=seed, verbose=0, **kwargs)
    curve = LearningCurve(evaluation_env(env_id, seed), args.eval_freq, args.eval_episodes)
    train(model, curve, args.steps)
    cpu, wall = curve.train_times()  # the evaluations left out
    curve.evaluate_last()
    returns = [row["return_mean"] for row in curve.rows]
    return {
        "variant": variant,
        "env_id": env_id,
        "seed": seed,
        "n_timesteps": args.steps,
        "final_return": returns[-1],
        "auc": float(np.mean(returns)),
        "cpu_steps_per_second": args.steps / cpu,
        "wall_steps_per_second": args.steps / wall,
        "eval_steps": " ".join(str(row["step"]) for row in curve.rows),
        "eval_returns": " ".join(f"{r:.2f}" for r in returns),
    }


def read_runs(folder: Path) -> list[dict[str, Any]]:
    runs = []
    for path in sorted(folder.glob("runs_w*.csv")):
        with open(path, newline="") as file:
            for row in csv.DictReader(file):
                for key in ("final_return", "auc", "cpu_steps_per_second", "wall_steps_per_second"):
                    row[key] = float(row[key])
                row["seed"], row["n_timesteps"] = int(row["seed"]), int(row["n_timesteps"])
                row["eval_steps"] = [int(s) for s in row["eval_steps"].split()]
                row["eval_returns"] = [float(r) for r in row["eval_returns"].split()]
                runs.append(row)
    return runs


def jobs(args: argparse.Namespace) -> list[tuple[str, str, int]]:
    """(variant, env, seed) in run order: group by group, then seed by seed, task by task."""
    order = []
    for group in args.groups:
        for seed in args.seeds:
            for env_id in args.envs:
                for variant in GROUPS[group]:
                    if not args.variants or variant in args.variants:
                        order.append((variant, env_id, seed))
    return order


def cmd_run(args: argparse.Namespace) -> None:
    out = args.out / f"runs_w{args.worker}{args.tag}.csv"
    done = {(r["variant"], r["env_id"], r["seed"], r["n_timesteps"]) for r in read_runs(args.out)}
    todo = [job for i, job in enumerate(jobs(args)) if i % args.workers == args.worker]
    args.out.mkdir(parents=True, exist_ok=True)
    for variant, env_id, seed in todo:
        if (variant, env_id, seed, args.steps) in done:
            continue
        register_env_package(env_id)
        row = run_one(variant, env_id, seed, args)
        new_file = not out.exists()
        with open(out, "a", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=FIELDS)
            if new_file:
                writer.writeheader()
            writer.writerow(row)
        print(
            f"{env_id} {variant} seed {seed}: final {row['final_return']:.1f}, AUC {row['auc']:.1f}, "
            f"{row['cpu_steps_per_second']:.0f} steps/s (CPU)",
            flush=True,
        )


def _rows_of(group: str) -> list[str]:
    """The variants a group's table and plot show: the baselines first, then the group's own."""
    return [*BASELINES, *(name for name in GROUPS[group] if name not in BASELINES)]


def _mean_std(values: list[float]) -> str:
    return f"{np.mean(values):.1f} ± {np.std(values):.1f}"


def tables(runs: list[dict[str, Any]], groups: list[str]) -> str:
    """One markdown table per group: final return and AUC (mean ± std over seeds), CPU env-steps/s, and
    the steps/s relative to MaxEntSAC uniform on the same task (ratio of medians)."""
    out = []
    for group in groups:
        names = _rows_of(group)
        rows = [
            f"**{group}**",
            "",
            "| task | variant | seeds | final return | AUC | env-steps/s (CPU) | vs uniform |",
            "|---|---|---|---|---|---|---|",
        ]
        for env_id in TASKS:
            base = [r["cpu_steps_per_second"] for r in runs if r["env_id"] == env_id and r["variant"] == BASELINES[1]]
            for name in names:
                group_runs = [r for r in runs if r["env_id"] == env_id and r["variant"] == name]
                if not group_runs:
                    continue
                speed = float(np.median([r["cpu_steps_per_second"] for r in group_runs]))
                ratio = f"{100 * (speed / np.median(base) - 1):+.0f}%" if base else "—"
                rows.append(
                    f"| {env_id.replace('BulletEnv-v0', '')} | {name} | {len(group_runs)} "
                    f"| {_mean_std([r['final_return'] for r in group_runs])} "
                    f"| {_mean_std([r['auc'] for r in group_runs])} | {speed:.0f} | {ratio} |"
                )
        out.append("\n".join(rows))
    return "\n\n".join(out)


def plot(runs: list[dict[str, Any]], groups: list[str], folder: Path) -> list[Path]:
    """Per group, one panel per task: mean evaluation return over seeds, shaded from min to max."""
    tasks = [env_id for env_id in TASKS if any(r["env_id"] == env_id for r in runs)]
    paths = []
    for group in groups:
        # task -> variant -> each run's (eval steps, eval returns)
        panels: dict[str, dict[str, list[tuple[list[int], list[float]]]]] = {}
        for env_id in tasks:
            lines = panels.setdefault(env_id.replace("BulletEnv-v0", ""), {})
            for name in _rows_of(group):
                curves = [
                    (r["eval_steps"], r["eval_returns"]) for r in runs if r["env_id"] == env_id and r["variant"] == name
                ]
                if curves:
                    lines[name] = curves
        paths.append(plot_curves(panels, folder / f"pybullet_{group}.png"))
    return paths


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mode", choices=["run", "table", "plot"])
    parser.add_argument("--groups", nargs="+", default=list(GROUPS), choices=list(GROUPS))
    parser.add_argument("--envs", nargs="+", default=TASKS)
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), help="only these (default: all)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--eval-freq", type=int, default=5000)
    parser.add_argument("--eval-episodes", type=int, default=5)
    parser.add_argument("--worker", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("docs/results/pybullet_suite"))
    parser.add_argument("--plots", type=Path, default=Path("docs/_static"))
    parser.add_argument("--tag", default="", help="suffix of this worker's CSV, for a run beside others")
    args = parser.parse_args(argv)
    if not 0 <= args.worker < args.workers:
        parser.error(f"--worker must be in [0, {args.workers}), got {args.worker}")
    if args.mode == "run":
        cmd_run(args)
        return
    # tables and plots of the runs of --seeds on --envs (by default seeds 0-2 on every task)
    runs = [r for r in read_runs(args.out) if r["seed"] in args.seeds and r["env_id"] in args.envs]
    if args.mode == "table":
        print(tables(runs, args.groups))
    else:
        for path in plot(runs, args.groups, args.plots):
            print(path)


if __name__ == "__main__":
    main()
