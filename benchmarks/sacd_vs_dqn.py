"""SACD and SoftDQN against SB3's DQN at equal step budgets, in one process, alternating per seed.

    python -m benchmarks.sacd_vs_dqn                        # the full table (about 2 hours on 1 core)
    python -m benchmarks.sacd_vs_dqn --envs CartPole-v1 --seeds 0
    python -m benchmarks.sacd_vs_dqn --table                # the table of every CSV written so far
    python -m benchmarks.sacd_vs_dqn --envs CartPole-v1 Acrobot-v1 --algos SACD SoftDQN DQN \
        --plot docs/_static/discrete_sacd_softdqn_dqn.png   # learning curves of those CSVs

SACD uses ``zoo_configs/sacd.yml``, SoftDQN ``zoo_configs/soft_dqn.yml`` (``--algos SoftDQN``), DQN uses
rl_zoo3's tuned ``dqn.yml``; all run for the budget
below, single-threaded. Each run evaluates 5 deterministic episodes every ``--eval-freq`` steps (the
learning curve; 0 for none) and ends with 10 deterministic evaluation episodes; the table gives the
mean ± std of those final returns across seeds and the median env-steps/s of training (the curve's
evaluations left out). The plot draws, per env, each algorithm's mean curve over seeds, shaded from min
to max.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import rl_zoo3
from stable_baselines3 import DQN

from benchmarks.run import run_once
from benchmarks.tables import RunResult, plot_curves, read_csvs, result_line, summary_table, write_csv
from sb3_maxent import SACD, SoftDQN
from sb3_maxent.zoo.hyperparams import load_hyperparams

BUDGETS = {"CartPole-v1": 50_000, "Acrobot-v1": 100_000, "LunarLander-v3": 200_000}
DQN_CONFIG = Path(rl_zoo3.__file__).parent / "hyperparams" / "dqn.yml"


def curve_panels(
    results: list[RunResult], envs: list[str], algos: list[str]
) -> dict[str, dict[str, list[tuple[list[int], list[float]]]]]:
    """env -> algo -> each run's learning curve, for the runs that recorded one."""
    panels: dict[str, dict[str, list[tuple[list[int], list[float]]]]] = {}
    for env_id in envs:
        for algo in algos:
            curves = [
                ([int(x) for x in r.eval_steps.split()], [float(y) for y in r.eval_returns.split()])
                for r in results
                if r.env_id == env_id and r.algo == algo and r.eval_steps
            ]
            if curves:
                panels.setdefault(env_id, {})[algo] = curves
    if not panels:
        raise SystemExit("no run with a learning curve in the CSVs for these --envs and --algos")
    return panels


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=list(BUDGETS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--algos", nargs="+", default=["SACD", "DQN"], choices=["SACD", "SoftDQN", "DQN"])
    parser.add_argument("--out", type=Path, default=Path("docs/results/sacd_vs_dqn"))
    parser.add_argument("--steps", type=int, default=None, help="env steps per run (default: the budget of each env)")
    parser.add_argument("--eval-freq", type=int, default=5000, help="learning-curve evaluations (0: none)")
    parser.add_argument("--table", action="store_true", help="only print the table of the CSVs in --out")
    parser.add_argument("--plot", type=Path, help="only plot the learning curves of the CSVs in --out to this file")
    args = parser.parse_args()
    if args.table:
        print(summary_table(read_csvs(args.out)))
        return
    if args.plot:
        print(plot_curves(curve_panels(read_csvs(args.out), args.envs, args.algos), args.plot))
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
                hyperparams["n_timesteps"] = args.steps or BUDGETS[env_id]
                result = run_once(name, algo_class, env_id, hyperparams, seed, eval_freq=args.eval_freq)
                results.append(result)
                print(result_line(result), flush=True)
            write_csv(results, args.out / f"results_{'_'.join([*args.envs, *args.algos, *map(str, args.seeds)])}.csv")
    print(summary_table(results))


if __name__ == "__main__":
    main()
