"""The score of each constant action on the atari suite's evaluation env: what a policy that holds one action for a
whole game scores there.

    python -m benchmarks.atari_constant_actions --env SpaceInvadersNoFrameskip-v4 --seed 0

A deterministic policy that is nearly uniform (SACD's on Atari at 100k steps, see the SACD page) takes its argmax,
which can be one action whatever the frame. Its evaluation then scores the same in every game, and the score is one
of the numbers this prints; a learned policy's is not. The env is the runner's own evaluation env
(:func:`benchmarks.envs.atari_env`, seeded :func:`benchmarks.envs.evaluation_seed`), and a game is scored whole and
unclipped, as the runner's evaluations are. ``--env`` takes the atari suite's games only: an env id is data, and
Gymnasium imports the module that an id of the form ``module:Env`` names.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
from stable_baselines3.common.evaluation import evaluate_policy

from benchmarks.envs import atari_env, evaluation_seed
from benchmarks.suites import SUITES
from sb3_maxent.envs import register_env_package


class ConstantAction:
    """A policy, in the shape ``evaluate_policy`` asks for, that takes ``action`` on every frame."""

    def __init__(self, action: int) -> None:
        self.action = action

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        return np.full((observation.shape[0],), self.action, dtype=np.int64), None


def constant_action_scores(env_id: str, seed: int, episodes: int = 1) -> dict[str, list[float]]:
    """Each action's name and its whole-game scores over ``episodes`` games on the run ``seed``'s evaluation env."""
    register_env_package(env_id)
    env = atari_env(env_id, evaluation_seed(seed))
    try:
        names = env.envs[0].unwrapped.get_action_meanings()
        scores = {}
        for action, name in enumerate(names):
            returns, _ = evaluate_policy(
                ConstantAction(action), env, n_eval_episodes=episodes, deterministic=True, return_episode_rewards=True
            )
            scores[name] = [float(r) for r in returns]
        return scores
    finally:
        env.close()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", choices=list(SUITES["atari"].tasks), default="SpaceInvadersNoFrameskip-v4")
    parser.add_argument(
        "--seed", type=int, default=0, help="the run's seed (its evaluation env is seeded 10000 + seed)"
    )
    parser.add_argument("--episodes", type=int, default=3)
    args = parser.parse_args(argv)
    for name, returns in constant_action_scores(args.env, args.seed, args.episodes).items():
        print(f"{name:>12}: " + ", ".join(f"{r:.1f}" for r in returns))


if __name__ == "__main__":
    main()
