"""Helpers shared by the benchmark scripts: one training run, and the results table."""

from __future__ import annotations

import csv
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor


@dataclass
class RunResult:
    algo: str
    env_id: str
    seed: int
    n_timesteps: int
    mean_return: float
    std_return: float
    steps_per_second: float
    train_seconds: float


def run_once(
    name: str,
    algo_class: type[BaseAlgorithm],
    env_id: str,
    hyperparams: dict,
    seed: int,
    n_eval_episodes: int = 10,
) -> RunResult:
    """Train from scratch for ``hyperparams["n_timesteps"]`` steps, then evaluate deterministically."""
    th.set_num_threads(1)
    hyperparams = dict(hyperparams)
    n_timesteps = int(hyperparams.pop("n_timesteps"))
    policy = hyperparams.pop("policy", "MlpPolicy")
    model = algo_class(policy, env_id, seed=seed, verbose=0, **hyperparams)
    start = time.perf_counter()
    model.learn(n_timesteps)
    train_seconds = time.perf_counter() - start
    eval_env = Monitor(gym.make(env_id))
    eval_env.reset(seed=10_000 + seed)
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=n_eval_episodes, deterministic=True)
    return RunResult(
        name, env_id, seed, n_timesteps, float(mean), float(std), n_timesteps / train_seconds, train_seconds
    )


def report(result: RunResult) -> str:
    """One line per finished run, printed as the benchmarks go."""
    return (
        f"{result.env_id} {result.algo} seed={result.seed}: {result.mean_return:.1f} ± {result.std_return:.1f} "
        f"({result.steps_per_second:.0f} steps/s)"
    )


def summary_table(results: list[RunResult]) -> str:
    """Markdown table: mean ± std across seeds of the final return, and median env-steps/s."""
    rows = [
        "| env | algo | steps | seeds | final return (mean ± std over seeds) | env-steps/s (median) |",
        "|---|---|---|---|---|---|",
    ]
    keys = sorted({(r.env_id, r.algo) for r in results}, key=lambda k: (k[0], k[1]))
    for env_id, algo in keys:
        group = [r for r in results if r.env_id == env_id and r.algo == algo]
        returns = np.array([r.mean_return for r in group])
        speed = np.median([r.steps_per_second for r in group])
        rows.append(
            f"| {env_id} | {algo} | {group[0].n_timesteps} | {len(group)} | "
            f"{returns.mean():.1f} ± {returns.std():.1f} | {speed:.0f} |"
        )
    return "\n".join(rows)


def write_csv(results: list[RunResult], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(asdict(results[0])))
        writer.writeheader()
        for result in results:
            writer.writerow(asdict(result))


def read_csvs(folder: Path) -> list[RunResult]:
    """All results written by :func:`write_csv` under ``folder``."""
    results = []
    for path in sorted(folder.glob("results_*.csv")):
        with open(path, newline="") as file:
            for row in csv.DictReader(file):
                results.append(
                    RunResult(
                        row["algo"],
                        row["env_id"],
                        int(row["seed"]),
                        int(row["n_timesteps"]),
                        *(float(row[k]) for k in ("mean_return", "std_return", "steps_per_second", "train_seconds")),
                    )
                )
    return results
