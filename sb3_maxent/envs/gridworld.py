"""A grid world for the tabular demonstration of why entropy helps exploration."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

#: The eight moves as (row, column) offsets, row 0 at the top: N, NE, E, SE, S, SW, W, NW.
MOVES = np.array([(-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1)])
MOVE_NAMES = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")


class GridWorldEnv(gym.Env):
    """A ``size`` x ``size`` grid: start in the middle, goal in the top-right corner, eight moves.

    Observations are the cell index ``row * size + column`` (``Discrete(size**2)``, row 0 at the top);
    actions are the eight moves of :data:`MOVES` (a move into the border leaves that coordinate
    unchanged). Reaching the goal gives reward 1 and ends the episode; every other step gives 0.
    Registered as ``sb3_maxent/GridWorld-v0`` with a 100-step time limit (truncation, reward 0).

    :param size: side of the grid (odd sizes put the start exactly in the middle)
    """

    metadata = {"render_modes": []}

    def __init__(self, size: int = 11):
        if size < 3:
            raise ValueError(f"size must be at least 3, got {size}")
        self.size = size
        self.observation_space = spaces.Discrete(size * size)
        self.action_space = spaces.Discrete(len(MOVES))
        self.start = (size // 2, size // 2)
        self.goal = (0, size - 1)
        self._position = self.start

    def _obs(self) -> int:
        return self._position[0] * self.size + self._position[1]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[int, dict]:
        super().reset(seed=seed)
        self._position = self.start
        return self._obs(), {}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict]:
        row, col = np.clip(np.add(self._position, MOVES[int(action)]), 0, self.size - 1)
        self._position = (int(row), int(col))
        reached = self._position == self.goal
        return self._obs(), float(reached), reached, False, {}
