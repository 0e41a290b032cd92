"""The studies' results: one row per run (:class:`RunResult`, made by :func:`benchmarks.run.run_once`), their
``results_*.csv`` files, the markdown table and the learning-curve plots."""

from __future__ import annotations

import csv
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np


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


def result_line(result: RunResult) -> str:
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
