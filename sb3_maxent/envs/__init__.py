"""Small environments of the package, registered with Gymnasium when ``sb3_maxent`` is imported."""

import gymnasium as gym

from sb3_maxent.envs.gridworld import MOVE_NAMES, MOVES, GridWorldEnv

GRIDWORLD_ID = "sb3_maxent/GridWorld-v0"

if GRIDWORLD_ID not in gym.registry:
    gym.register(id=GRIDWORLD_ID, entry_point=GridWorldEnv, max_episode_steps=100)

__all__ = ["GRIDWORLD_ID", "MOVES", "MOVE_NAMES", "GridWorldEnv"]
