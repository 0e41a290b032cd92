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
from stable_baselines3.common.callbacks import BaseCallback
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
    #: the learning curve, space-separated, when the run evaluated during training (``eval_freq``)
    eval_steps: str = ""
    eval_returns: str = ""


def evaluation_seed(seed: int) -> int:
    """The seed of the evaluation env of the run ``seed``: ``10_000 + seed``, apart from every training seed.
    Every benchmark seeds its evaluation env with it."""
    return 10_000 + seed


class CurveEvaluator(BaseCallback):
    """Deterministic evaluation every ``eval_freq`` steps on its own env (seeded :func:`evaluation_seed`), for a
    learning curve; its CPU and wall time are kept apart so that a run's env-steps/s leaves them out."""

    def __init__(self, env_id: str, seed: int, eval_freq: int, n_episodes: int):
        super().__init__()
        self.eval_env = Monitor(gym.make(env_id))
        self.eval_env.reset(seed=evaluation_seed(seed))
        self.eval_freq, self.n_episodes = eval_freq, n_episodes
        self.steps: list[int] = []
        self.returns: list[float] = []
        self.cpu_seconds = self.wall_seconds = 0.0

    def evaluate(self) -> None:
        cpu, wall = time.process_time(), time.perf_counter()
        mean, _ = evaluate_policy(self.model, self.eval_env, n_eval_episodes=self.n_episodes, deterministic=True)
        self.steps.append(self.num_timesteps)
        self.returns.append(float(mean))
        self.cpu_seconds += time.process_time() - cpu
        self.wall_seconds += time.perf_counter() - wall

    def _on_step(self) -> bool:
        if self.num_timesteps % self.eval_freq == 0:
            self.evaluate()
        return True


def run_once(
    name: str,
    algo_class: type[BaseAlgorithm],
    env_id: str,
    hyperparams: dict,
    seed: int,
    n_eval_episodes: int = 10,
    eval_freq: int = 0,
    curve_episodes: int = 5,
) -> RunResult:
    """Train from scratch for ``hyperparams["n_timesteps"]`` steps, then evaluate deterministically.

    With ``eval_freq > 0`` the run also records a learning curve (``curve_episodes`` deterministic episodes
    every ``eval_freq`` steps); env-steps/s then leaves the curve's evaluations out.
    """
    th.set_num_threads(1)
    hyperparams = dict(hyperparams)
    n_timesteps = int(hyperparams.pop("n_timesteps"))
    policy = hyperparams.pop("policy", "MlpPolicy")
    model = algo_class(policy, env_id, seed=seed, verbose=0, **hyperparams)
    curve = CurveEvaluator(env_id, seed, eval_freq, curve_episodes) if eval_freq > 0 else None
    start = time.perf_counter()
    model.learn(n_timesteps, callback=curve)
    train_seconds = time.perf_counter() - start - (curve.wall_seconds if curve else 0.0)
    eval_env = Monitor(gym.make(env_id))
    eval_env.reset(seed=evaluation_seed(seed))
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=n_eval_episodes, deterministic=True)
    return RunResult(
        name,
        env_id,
        seed,
        n_timesteps,
        float(mean),
        float(std),
        n_timesteps / train_seconds,
        train_seconds,
        " ".join(map(str, curve.steps)) if curve else "",
        " ".join(f"{r:.2f}" for r in curve.returns) if curve else "",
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
                        row.get("eval_steps", ""),
                        row.get("eval_returns", ""),
                    )
                )
    return results


def plot_curves(panels: dict[str, dict[str, list[tuple[list[int], list[float]]]]], path: Path) -> Path:
    """One panel per title, one line per name: the mean evaluation return over its runs, shaded from the
    runs' min to max. ``panels[title][name]`` lists each run's (eval steps, eval returns); runs are cut to
    the shortest curve of their line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.2), squeeze=False)
    axes = axes[0]
    for ax, (title, lines) in zip(axes, panels.items(), strict=True):
        for name, curves in lines.items():
            length = min(len(returns) for _, returns in curves)
            steps = np.array(curves[0][0][:length])
            returns = np.array([r[:length] for _, r in curves])
            ax.plot(steps, returns.mean(0), label=f"{name} ({len(curves)})")
            ax.fill_between(steps, returns.min(0), returns.max(0), alpha=0.15)
        ax.set_title(title)
        ax.set_xlabel("env steps")
    axes[0].set_ylabel("evaluation return")
    axes[-1].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path
