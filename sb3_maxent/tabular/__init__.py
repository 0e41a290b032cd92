"""Tabular agents and pictures for the grid-world demonstration."""

from sb3_maxent.tabular.agents import (
    AGENTS,
    EpsilonGreedyQLearning,
    SoftmaxQLearning,
    SoftQLearning,
    run_episodes,
)

__all__ = ["AGENTS", "EpsilonGreedyQLearning", "SoftQLearning", "SoftmaxQLearning", "run_episodes"]
