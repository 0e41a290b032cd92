"""SACD and SoftDQN against SB3's DQN at equal step budgets, in one process, alternating per seed.

    python -m benchmarks.sacd_vs_dqn                        # the full table (about 2 hours on 1 core)
    python -m benchmarks.sacd_vs_dqn --envs CartPole-v1 --seeds 0
    python -m benchmarks.sacd_vs_dqn --table                # the table of every CSV written so far

SACD uses ``zoo_configs/sacd.yml``, SoftDQN ``zoo_configs/soft_dqn.yml`` (``--algos SoftDQN``), DQN uses
rl_zoo3's tuned ``dqn.yml``; all run for the budget
below, single-threaded. Each run ends with 10 deterministic evaluation episodes; the table gives the
mean ± std of those returns across seeds and the median env-steps/s of training.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import rl_zoo3
from stable_baselines3 import DQN

from benchmarks.common import RunResult, read_csvs, report, run_once, summary_table, write_csv
from sb3_maxent import SACD, SoftDQN
from sb3_maxent.zoo.hyperparams import load_hyperparams

BUDGETS = {"CartPole-v1": 50_000, "Acrobot-v1": 100_000, "LunarLander-v3": 200_000}
DQN_CONFIG = Path(rl_zoo3.__file__).parent / "hyperparams" / "dqn.yml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=list(BUDGETS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--algos", nargs="+", default=["SACD", "DQN"], choices=["SACD", "SoftDQN", "DQN"])
    parser.add_argument("--out", type=Path, default=Path("docs/results/sacd_vs_dqn"))
    parser.add_argument("--table", action="store_true", help="only print the table of the CSVs in --out")
    args = parser.parse_args()
    if args.table:
        print(summary_table(read_csvs(args.out)))
        return

    results: list[RunResult] = []
    for env_id in args.envs:
        for seed in args.seeds:
            for name, key, algo_class, config in (
                ("SACD", "sacd", SACD, None),
                ("SoftDQN", "soft_dqn", SoftDQN, None),
                ("DQN", "dqn", DQN, DQN_CONFIG),
            ):
                if name not in args.algos:
                    continue
                hyperparams = load_hyperparams(key, env_id, conf_file=config)
                hyperparams["n_timesteps"] = BUDGETS[env_id]
                result = run_once(name, algo_class, env_id, hyperparams, seed)
                results.append(result)
                print(report(result), flush=True)
            write_csv(results, args.out / f"results_{'_'.join(args.envs)}_{'_'.join(args.algos)}.csv")
    print(summary_table(results))


if __name__ == "__main__":
    main()
