"""How SACD's target_entropy_ratio changes learning: the runs behind its default.

    python -m benchmarks.sacd_target_entropy                     # CartPole-v1, 4 ratios x 2 seeds, 30k steps
    python -m benchmarks.sacd_target_entropy --ratios 0.5 0.98 --seeds 0 --steps 20000

Hyperparameters from ``zoo_configs/sacd.yml`` (automatic temperature); only the ratio changes.
Prints, per ratio, the final deterministic return (10 episodes, mean ± std across seeds), the final
alpha and the largest alpha seen during training.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.evaluation import evaluate_policy

from benchmarks.envs import evaluation_env
from sb3_maxent import SACD
from sb3_maxent.zoo.hyperparams import load_hyperparams


class MaxAlpha(BaseCallback):
    """Largest temperature seen during training."""

    def __init__(self) -> None:
        super().__init__()
        self.max_alpha = 0.0

    def _on_step(self) -> bool:
        alpha = self.model.temperature.value(self.model._current_progress_remaining).item()
        self.max_alpha = max(self.max_alpha, alpha)
        return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="CartPole-v1")
    parser.add_argument("--ratios", nargs="+", type=float, default=[0.3, 0.5, 0.7, 0.98])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    parser.add_argument("--steps", type=int, default=30_000)
    args = parser.parse_args()
    th.set_num_threads(1)

    rows = [
        "| target_entropy_ratio | final return (mean ± std) | final alpha | max alpha |",
        "|---|---|---|---|",
    ]
    for ratio in args.ratios:
        returns, finals, maxima = [], [], []
        for seed in args.seeds:
            hyperparams = load_hyperparams("sacd", args.env)
            hyperparams.pop("n_timesteps")
            model = SACD(hyperparams.pop("policy"), args.env, seed=seed, target_entropy_ratio=ratio, **hyperparams)
            callback = MaxAlpha()
            model.learn(args.steps, callback=callback)
            mean, _ = evaluate_policy(model, evaluation_env(args.env, seed), n_eval_episodes=10, deterministic=True)
            returns.append(mean)
            finals.append(model.temperature.value(0.0).item())
            maxima.append(callback.max_alpha)
            print(
                f"ratio={ratio} seed={seed}: return {mean:.1f}, alpha {finals[-1]:.3g} (max {maxima[-1]:.3g})",
                flush=True,
            )
        summary = f"{np.mean(returns):.1f} ± {np.std(returns):.1f} | {np.mean(finals):.3g} | {np.max(maxima):.3g}"
        rows.append(f"| {ratio} | {summary} |")
    print(f"{args.env}, {args.steps} steps, seeds {args.seeds}")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
