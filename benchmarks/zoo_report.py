"""The zoo-style results table of the package's own zoo entries: ``docs/results/zoo_benchmark.md``.

    python -m benchmarks.zoo_report

In the form of rl-baselines3-zoo's ``benchmark.md``: one row per shipped entry and task, with the mean and standard
deviation of the last evaluation (10 deterministic episodes), the steps trained, the seeds, the step at which the
run first reached the zoo's published SAC score, and its CPU-hours. The rows come from the ``zoo`` suite's CSVs
(:mod:`benchmarks.suites`, written by ``python -m benchmarks.run --suite zoo``); an entry whose runs have not reached
their budget is listed as such, never with a score. Each task's learning curves (every variant, the zoo's score as
a line) are drawn to ``docs/_static/benchmark/zoo_<task>.png``.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks import checkpoint
from benchmarks.aggregation import cpu_of
from benchmarks.run import MAX_SECONDS, Job, checkpoint_file, slug
from benchmarks.suites import RESULTS_DIR, SUITES, Suite, variant_names

PAGE = Path("docs/results/zoo_benchmark.md")
#: where this project's long runs keep their checkpoints (``benchmarks.run --checkpoint-dir``)
CHECKPOINTS = Path("benchmarks/checkpoints")
FIGURES = Path("docs/_static/benchmark")
SUITE = "zoo"
#: how each variant is named in the table's algorithm column: its zoo key, as ``sb3-maxent train --algo`` takes it
ALGO_KEYS = {"sac_per_ere": "sac_per_ere", "sac_ere": "sac_ere", "SB3 SAC (zoo entry)": "SB3 `SAC` (rl_zoo3's entry)"}


def read_run(path: Path) -> dict[str, Any] | None:
    """One finished run's curve, last evaluation and CPU time, or None where its CSV does not exist."""
    if not path.is_file():
        return None
    with open(path, newline="") as file:
        rows = list(csv.DictReader(file))
    if not rows:
        return None
    last = rows[-1]
    return {
        "steps": [int(row["step"]) for row in rows],
        "returns": [float(row["return_mean"]) for row in rows],
        "mean": float(last["return_mean"]),
        "std": float(last["return_std"]),
        "cpu_hours": float(last["cpu_seconds"]) / 3600,
        "resumed": int(last.get("resumed") or 0),
        "cpu": cpu_of(rows),
    }


def in_progress(job: Job, out: Path, checkpoint_dir: Path | None) -> dict[str, Any] | None:
    """How far an unfinished run has come by its checkpoint (in ``checkpoint_dir``, else beside its CSV): the
    step and the training CPU-hours so far, read from the checkpoint's JSON part only; None where there is none."""
    for folder in (checkpoint_dir, None):
        path = checkpoint_file(job, out, folder)
        if not path.is_file():
            continue
        try:
            meta = checkpoint.read_meta(path)
            entries = dict(meta["state"]["dict"])
            cpu = checkpoint.decode(entries["curve"], {})["cpu"]
            if type(cpu) not in (int, float) or not 0 <= cpu <= MAX_SECONDS:
                return None
            return {"step": meta["step"], "cpu_hours": cpu / 3600}
        except (checkpoint.CheckpointError, KeyError, TypeError, ValueError):
            return None
    return None


def first_reached(steps: list[int], returns: list[float], score: float) -> int | None:
    """The first evaluation step whose mean return is at least ``score`` (None: never)."""
    return next((step for step, value in zip(steps, returns, strict=True) if value >= score), None)


def rows(out: Path, suite: Suite, checkpoint_dir: Path | None = None) -> list[dict[str, Any]]:
    """One row per (variant, task) that the suite plans, with its finished seeds and, for the others, how far
    their checkpoints have come."""
    table = []
    for name in variant_names(suite, None):
        for env_id, budget in suite.tasks.items():
            if not suite.runs_on(name, env_id):
                continue
            seeds = suite.seeds[env_id]
            jobs = {seed: Job(SUITE, name, env_id, seed, budget) for seed in seeds}
            runs = {seed: read_run(job.path(out)) for seed, job in jobs.items()}
            progress = {seed: in_progress(job, out, checkpoint_dir) for seed, job in jobs.items() if runs[seed] is None}
            table.append(
                {
                    "variant": name,
                    "env_id": env_id,
                    "budget": budget,
                    "seeds": seeds,
                    "runs": runs,
                    "progress": progress,
                }
            )
    return table


def _cell(row: dict[str, Any], reference: float) -> list[str]:
    done = {seed: run for seed, run in row["runs"].items() if run is not None}
    if not done:
        going = [
            f"seed {seed} at {info['step'] / 1e3:.0f}k steps, {info['cpu_hours']:.1f} CPU-hours so far"
            for seed, info in row.get("progress", {}).items()
            if info is not None
        ]
        status = "not yet trained to its budget" + (f" ({'; '.join(going)})" if going else "")
        return [status, f"{row['budget'] / 1e6:g}M", "0", "—", "—"]
    means = [run["mean"] for run in done.values()]
    if len(done) == 1:
        run = next(iter(done.values()))
        score = f"{run['mean']:.1f} ± {run['std']:.1f}"
    else:
        score = f"{np.mean(means):.1f} ± {np.std(means):.1f} (over seeds)"
    reached = []
    for run in done.values():
        step = first_reached(run["steps"], run["returns"], reference)
        reached.append("not reached" if step is None else f"{step / 1e3:.0f}k")
    hours = ", ".join(f"{run['cpu_hours']:.1f}" for run in done.values())
    missing = len(row["seeds"]) - len(done)
    seeds = f"{len(done)}" + (f" ({missing} not yet trained)" if missing else "")
    return [score, f"{row['budget'] / 1e6:g}M", seeds, ", ".join(reached), hours]


#: the package's zoo files whose PyBullet entries the table lists (each entry a row, trained or not)
ENTRY_FILES = ("sac_per_ere", "sac_ere", "maxent_sac")


def shipped_entries() -> list[tuple[str, str, int]]:
    """(zoo key, env id, n_timesteps) of every PyBullet entry the package ships."""
    from sb3_maxent.zoo.hyperparams import CONFIG_DIR, read_entry, read_yaml

    entries = []
    for key in ENTRY_FILES:
        for env_id in read_yaml(CONFIG_DIR / f"{key}.yml"):
            if "Bullet" in env_id:
                entries.append((key, env_id, int(float(read_entry(CONFIG_DIR / f"{key}.yml", env_id)["n_timesteps"]))))
    return entries


def curve_figure(out: Path, suite: Suite, env_id: str, folder: Path) -> Path | None:
    """The task's learning curves (mean over seeds), with the zoo's published score as a dashed line."""
    curves = {}
    for name in variant_names(suite, None):
        if not suite.runs_on(name, env_id):
            continue
        runs = [read_run(Job(SUITE, name, env_id, seed, suite.tasks[env_id]).path(out)) for seed in suite.seeds[env_id]]
        runs = [run for run in runs if run is not None]
        if runs:
            curves[name] = runs
    if not curves:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    for name, runs in curves.items():
        length = min(len(run["steps"]) for run in runs)
        mean = np.mean([run["returns"][:length] for run in runs], axis=0)
        ax.plot(
            np.array(runs[0]["steps"][:length]) / 1e3, mean, label=f"{name} ({len(runs)} seed{'s' * (len(runs) > 1)})"
        )
    ax.axhline(suite.reference[env_id], color="grey", linestyle="--", label="rl-baselines3-zoo SAC, 1M steps")
    ax.set_xlabel("env steps (thousands)")
    ax.set_ylabel("return (10 deterministic episodes)")
    ax.set_title(env_id)
    ax.legend(fontsize=7)
    fig.tight_layout()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"zoo_{env_id.replace('BulletEnv-v0', '').lower()}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def page(
    out: Path = RESULTS_DIR, page_path: Path = PAGE, figures: Path = FIGURES, checkpoint_dir: Path | None = CHECKPOINTS
) -> str:
    suite = SUITES[SUITE]
    lines = [
        "# Zoo benchmark: the package's entries at their own budget",
        "",
        "Built by `python -m benchmarks.zoo_report` from the CSVs of `python -m benchmarks.run --suite zoo`, in the "
        "form of rl-baselines3-zoo's `benchmark.md`. Each run trains one shipped entry as it is written: "
        "`zoo_configs/sac_per_ere.yml` (MaxEntSAC with ERE and prioritized replay) and `zoo_configs/sac_ere.yml` "
        "(ERE), read by the package's own hyperparameter loader, and rl_zoo3's own `hyperparams/sac.yml` entry for "
        "SB3's `SAC` as the matched baseline (the same values: [400, 300] nets, gSDE, 8 gradient steps every 8 env "
        "steps, batch 256, buffer 300k, `learning_starts` 10k, the zoo's `lin_7.3e-4` schedule on Hopper and "
        "Walker2D). One torch thread per run, on a 2-core CPU; a run resumes from its checkpoint across sessions. "
        "Each score is the mean ± standard deviation of 10 deterministic episodes at the last evaluation "
        "(every 10k steps, on an env seeded apart from training). Reference: rl-baselines3-zoo's published SAC "
        "score at 1M steps. CPU-hours count training only (evaluations left out).",
        "",
        "| algo | env_id | mean_reward ± std | n_timesteps | seeds | first reached the zoo's SAC score | "
        "CPU-hours | curve | CSV |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    figure_paths = {}
    for env_id in suite.tasks:
        figure = curve_figure(out, suite, env_id, figures)
        if figure is not None:
            figure_paths[env_id] = figure
    table = rows(out, suite, checkpoint_dir)
    for row in table:
        env_id = row["env_id"]
        reference = suite.reference[env_id]
        score, steps, seeds, reached, hours = _cell(row, reference)
        figure = figure_paths.get(env_id)
        curve = f"[curve](../_static/benchmark/{figure.name})" if figure is not None and seeds != "0" else "—"
        done = [seed for seed, run in row["runs"].items() if run is not None]
        csvs = ", ".join(
            f"[seed {seed}](benchmark/{env_id}/{slug(row['variant'])}/seed{seed}_{row['budget']}.csv)" for seed in done
        )
        lines.append(
            f"| {ALGO_KEYS.get(row['variant'], row['variant'])} | {env_id} | {score} | {steps} | {seeds} | {reached} | "
            f"{hours} | {curve} | {csvs or '—'} |"
        )
    covered = {(ALGO_KEYS.get(row["variant"]), row["env_id"]) for row in table}
    for key, env_id, budget in shipped_entries():
        if (key, env_id) not in covered:
            lines.append(
                f"| {key} | {env_id} | not yet trained to its budget | {budget / 1e6:g}M | 0 | — | — | — | — |"
            )
    cpus = [
        f"{ALGO_KEYS.get(row['variant'], row['variant'])} on {row['env_id']} seed {seed}: "
        + (run["cpu"] or "not recorded")
        for row in table
        for seed, run in row["runs"].items()
        if run is not None
    ]
    if cpus:
        lines += ["", "The CPU of each finished run (its CPU-hours compare only with runs on one kind of CPU): "]
        lines[-1] += "; ".join(cpus) + "."
    lines += [
        "",
        "rl-baselines3-zoo's published SAC scores at 1M steps: "
        + ", ".join(f"{env_id} {score}" for env_id, score in suite.reference.items())
        + ".",
        "",
        "A row without a score has not been trained to its budget. Where its run is under way, the row gives the "
        "step and CPU-hours of the run's last checkpoint (`benchmarks/checkpoints/`, committed at each session's "
        "end; `python -m benchmarks.run --suite zoo --list --checkpoint-dir benchmarks/checkpoints` shows the step "
        "a running process has reached), never a return.",
    ]
    for figure in figure_paths.values():
        lines += ["", f"![{figure.stem}](../_static/benchmark/{figure.name})"]
    text = "\n".join(lines) + "\n"
    page_path.write_text(text)
    return text


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=RESULTS_DIR, help="the runner's results folder")
    parser.add_argument("--page", type=Path, default=PAGE)
    parser.add_argument("--figures", type=Path, default=FIGURES)
    parser.add_argument(
        "--checkpoint-dir", type=Path, default=CHECKPOINTS, help="where unfinished runs keep their checkpoints"
    )
    args = parser.parse_args(argv)
    page(args.out, args.page, args.figures, args.checkpoint_dir)
    print(args.page)


if __name__ == "__main__":
    main()
