"""The package's continuous-action algorithms side by side with SB3's SAC, at shared hyperparameters.

    python -m benchmarks.algorithms --envs ReacherBulletEnv-v0 --steps 10000 --seeds 0 1
    python -m benchmarks.algorithms --table docs/results/algorithms

Variants: ``sb3_sac`` (SB3's SAC), ``maxent_sac``, ``maxent_sac_oac`` (``exploration="oac"``), ``dspg``
(``n_action_samples=4``) and ``sql`` (``ent_coef=0.1``, its default). All share SB3's SAC defaults except
the ones below, which keep the particle methods affordable on a 2-core CPU: nets [64, 64], learning rate
1e-3 and ``learning_starts=1000``. One process, single-threaded, seeds alternating over variants; each run
ends with 10 deterministic evaluation episodes. Results go to ``<out>/results_<env><tag>.csv``.
"""

from __future__ import annotations

import argparse
import copy
from pathlib import Path
from typing import Any

from stable_baselines3 import SAC

from benchmarks.run import run_once
from benchmarks.tables import RunResult, read_csvs, result_line, summary_table, write_csv
from sb3_maxent import DSPG, SQL, MaxEntSAC
from sb3_maxent.envs import register_env_package

#: Shared by every variant (SB3's SAC defaults otherwise).
COMMON: dict[str, Any] = {"learning_rate": 1e-3, "learning_starts": 1000, "policy_kwargs": {"net_arch": [64, 64]}}

#: variant name -> (class, constructor arguments added to COMMON)
VARIANTS: dict[str, tuple[type, dict[str, Any]]] = {
    "sb3_sac": (SAC, {}),
    "maxent_sac": (MaxEntSAC, {}),
    "maxent_sac_oac": (MaxEntSAC, {"exploration": "oac"}),
    "dspg": (DSPG, {"n_action_samples": 4}),
    "sql": (SQL, {}),
}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["ReacherBulletEnv-v0"])
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    parser.add_argument("--out", type=Path, default=Path("docs/results/algorithms"))
    parser.add_argument("--tag", default="", help="suffix of the CSV name, to keep the results of several calls")
    parser.add_argument("--table", type=Path, help="print the table of every CSV in this folder and stop")
    args = parser.parse_args(argv)
    if args.table:
        print(summary_table(read_csvs(args.table)))
        return
    for env_id in args.envs:
        register_env_package(env_id)
        results: list[RunResult] = []
        for seed in args.seeds:
            for name in args.variants:
                algo_class, extra = VARIANTS[name]
                # a fresh copy per run: SB3's SAC writes use_sde into the policy_kwargs it is given
                hyperparams = copy.deepcopy({**COMMON, **extra, "n_timesteps": args.steps})
                result = run_once(name, algo_class, env_id, hyperparams, seed)
                results.append(result)
                print(result_line(result), flush=True)
                write_csv(results, args.out / f"results_{env_id}{args.tag}.csv")
        print(summary_table(results))


if __name__ == "__main__":
    main()
