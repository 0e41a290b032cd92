"""Returns before and after tuning: a config entry against its tuned export, same seeds, same budget.

    python -m benchmarks.tuning_before_after --algo maxent_sac --env ReacherBulletEnv-v0 \\
        --tuned tuned_maxent_sac.yml --hyperparams learning_starts:1000 --steps 10000 --seeds 0 1 2

"before" is the entry of ``zoo_configs/<algo>.yml`` with ``--hyperparams`` applied (the entry the study
started from), "after" the entry of ``--tuned`` (written by ``sb3-maxent export``). Both train for
``--steps`` steps at each seed, single-threaded, in this process, alternating; each run ends with 10
deterministic evaluation episodes. Prints a markdown table.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from benchmarks.run import run_once
from benchmarks.tables import RunResult, result_line, summary_table, write_csv
from sb3_maxent.cli import key_values
from sb3_maxent.envs import register_env_package
from sb3_maxent.zoo.hyperparams import convert_hyperparams, load_hyperparams
from sb3_maxent.zoo.registry import algo_class


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", required=True)
    parser.add_argument("--env", required=True)
    parser.add_argument("--tuned", type=Path, required=True, help="YAML file written by sb3-maxent export")
    parser.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY:VALUE", help="applied to 'before'")
    parser.add_argument("--steps", type=int, required=True, help="env steps per run (the budget the study tuned for)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--out", type=Path, default=Path("docs/results/tuning"))
    args = parser.parse_args()
    register_env_package(args.env)

    before = convert_hyperparams({**load_hyperparams(args.algo, args.env), **key_values(args.hyperparams)})
    after = load_hyperparams(args.algo, args.env, conf_file=args.tuned)
    results: list[RunResult] = []
    for seed in args.seeds:
        for label, hyperparams in (("before tuning", before), ("after tuning", after)):
            hyperparams = {**hyperparams, "n_timesteps": args.steps}
            result = run_once(f"{args.algo} {label}", algo_class(args.algo), args.env, hyperparams, seed)
            results.append(result)
            print(result_line(result), flush=True)
            write_csv(results, args.out / f"results_{args.algo}_{args.env}.csv")
    print(summary_table(results))


if __name__ == "__main__":
    main()
