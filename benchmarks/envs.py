"""The environments a benchmark run evaluates on, shared by the runner (:mod:`benchmarks.run`) and the studies.

Every run evaluates on an environment of its own, seeded :func:`evaluation_seed`, apart from every training seed; each
env has a ``Monitor`` under any wrapper, so that an evaluation returns the game's own score of whole episodes.
"""

from __future__ import annotations

import gymnasium as gym
from stable_baselines3.common.env_util import make_atari_env
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecFrameStack

from benchmarks.suites import ATARI_FRAME_STACK


def evaluation_seed(seed: int) -> int:
    """The seed of the evaluation env of the run ``seed``: ``10_000 + seed``, apart from every training seed.
    Every benchmark seeds its evaluation env with it."""
    return 10_000 + seed


def evaluation_env(env_id: str, seed: int) -> Monitor:
    """A run's evaluation env on a task that is not an Atari game: the env under a ``Monitor``, seeded
    :func:`evaluation_seed` (its action space too)."""
    eval_env = Monitor(gym.make(env_id))
    eval_env.reset(seed=evaluation_seed(seed))
    eval_env.action_space.seed(evaluation_seed(seed))
    return eval_env


def atari_env(env_id: str, seed: int) -> VecFrameStack:
    """The zoo's Atari env, as an Atari suite trains and evaluates on it: SB3's ``make_atari_env`` (its
    ``AtariWrapper`` over a ``Monitor``) under ``VecFrameStack``."""
    return VecFrameStack(make_atari_env(env_id, n_envs=1, seed=seed), ATARI_FRAME_STACK)
