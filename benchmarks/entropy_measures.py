"""Shannon vs Tsallis vs Rényi entropy, and ensembles of policies, against SB3's own algorithm.

    python -m benchmarks.entropy_measures --envs CartPole-v1 Acrobot-v1          # SACD variants
    python -m benchmarks.entropy_measures --envs HalfCheetahBulletEnv-v0 ReacherBulletEnv-v0 \\
        InvertedPendulumSwingupBulletEnv-v0                                        # MaxEntSAC variants + SAC
    python -m benchmarks.entropy_measures --table                                 # every CSV so far

Discrete envs run SACD (``zoo_configs/sacd.yml``) with each measure and as an ensemble of 3; continuous
envs run MaxEntSAC (``zoo_configs/maxent_sac.yml``, rl_zoo3's SAC values) the same way, next to SB3's SAC
with the same hyperparameters. Automatic temperature everywhere, with each measure's target-entropy
heuristic (docs/guide/entropies.md). One process, single-threaded, seeds alternating over variants;
each run ends with 10 deterministic evaluation episodes.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from stable_baselines3 import SAC

from benchmarks.run import run_once
from benchmarks.tables import RunResult, read_csvs, result_line, summary_table, write_csv
from sb3_maxent import SACD, MaxEntSAC
from sb3_maxent.envs import register_env_package
from sb3_maxent.zoo.hyperparams import load_hyperparams

BUDGETS = {
    "CartPole-v1": 50_000,
    "Acrobot-v1": 100_000,
    "InvertedPendulumSwingupBulletEnv-v0": 100_000,
    "ReacherBulletEnv-v0": 100_000,
    "HalfCheetahBulletEnv-v0": 200_000,
}
DISCRETE = ("CartPole-v1", "Acrobot-v1", "LunarLander-v3", "MountainCar-v0")

#: variant name -> constructor arguments added to the zoo config
VARIANTS: dict[str, dict[str, Any]] = {
    "shannon": {},
    "tsallis_q2": {"entropy": "tsallis", "entropic_index": 2.0},
    "renyi_b2": {"entropy": "renyi", "order": 2.0},
    "ensemble_k3": {"n_policies": 3},
}


def csv_name(envs: list[str], seeds: list[int], variants: list[str]) -> str:
    """One file per invocation; a subset of the variants is named too, so parallel processes never share a file."""
    parts = ["results", *envs, *map(str, seeds)]
    if set(variants) != {*VARIANTS, "sb3_sac"}:
        parts += variants
    return "_".join(parts) + ".csv"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["CartPole-v1", "Acrobot-v1"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--variants", nargs="+", default=[*VARIANTS, "sb3_sac"], choices=[*VARIANTS, "sb3_sac"])
    parser.add_argument("--steps", type=int, default=None, help="env steps per run (default: the budget of each env)")
    parser.add_argument("--out", type=Path, default=Path("docs/results/entropy_measures"))
    parser.add_argument("--table", action="store_true", help="only print the table of the CSVs in --out")
    args = parser.parse_args()
    if args.table:
        print(summary_table(read_csvs(args.out)))
        return

    results: list[RunResult] = []
    for env_id in args.envs:
        register_env_package(env_id)
        discrete = env_id in DISCRETE
        algo, algo_class = ("sacd", SACD) if discrete else ("maxent_sac", MaxEntSAC)
        for seed in args.seeds:
            for variant in args.variants:
                if variant == "sb3_sac" and discrete:
                    continue
                hyperparams = load_hyperparams(algo, env_id)
                hyperparams["n_timesteps"] = args.steps or BUDGETS.get(env_id, hyperparams["n_timesteps"])
                if variant == "sb3_sac":
                    name, cls = "SB3 SAC", SAC
                else:
                    name, cls = f"{algo_class.__name__} {variant}", algo_class
                    hyperparams.update(VARIANTS[variant])
                    if variant == "renyi_b2" and not discrete:
                        hyperparams["n_entropy_samples"] = 8  # Rényi needs >= 2 samples per state
                result = run_once(name, cls, env_id, hyperparams, seed)
                results.append(result)
                print(result_line(result), flush=True)
                write_csv(results, args.out / csv_name(args.envs, args.seeds, args.variants))
    print(summary_table(results))


if __name__ == "__main__":
    main()
