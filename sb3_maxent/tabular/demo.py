"""The grid-world demonstration: train tabular agents side by side and draw what they learned.

Two pictures per agent, in one column each: the action values per state (colour: the value of the
most probable move, arrow: that move) and the visit counts per state-action (each cell split into
the eight directions around its centre, colour: log of the visits).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from sb3_maxent.envs import GRIDWORLD_ID, MOVE_NAMES, MOVES
from sb3_maxent.tabular.agents import AGENTS, EpisodeStats, TabularAgent, run_episodes

#: The temperature experiments of the docs: (label, temperature, episodes). Annealing needs more episodes:
#: the values learned at a high temperature must shrink back once it is low (measured, docs/guide/exploration.md).
TEMPERATURE_EXPERIMENTS = (
    ("soft, alpha = 0.05", 0.05, 500),
    ("soft, alpha = 1.0", 1.0, 500),
    ("soft, alpha annealed 0.5 -> 0.005", "exp_0.5_0.005_0.5", 1000),
)


@dataclass
class AgentRun:
    label: str
    agent: TabularAgent
    stats: EpisodeStats
    size: int

    @property
    def start_state(self) -> int:
        return (self.size // 2) * self.size + self.size // 2

    def summary(self) -> str:
        distinct = int((self.agent.visits > 0).sum())
        move = MOVE_NAMES[self.agent.greedy_action(self.start_state)]
        return (
            f"| {self.label} | {len(self.stats.returns)} | {self.stats.returns.mean():.2f} | "
            f"{self.stats.returns[-100:].mean():.2f} | {distinct} | {move} |"
        )


def heads_for_goal(move: int) -> bool:
    """Whether a move from the centre brings the agent closer to the top-right goal (N, NE or E)."""
    return MOVE_NAMES[move] in ("N", "NE", "E")


def train_agent(
    name: str,
    episodes: int,
    seed: int,
    size: int = 11,
    temperature: float | str = 0.05,
    gamma: float = 0.9,
    learning_rate: float = 0.1,
    epsilon: float = 0.1,
    label: str | None = None,
) -> AgentRun:
    """Train one tabular agent on the grid world.

    :param name: ``"egreedy"``, ``"softmax"`` or ``"soft"``
    :param gamma: discount; 0.9 by default, so that an entropy bonus ``alpha log 8 / (1 - gamma)`` at
        alpha = 0.05 stays below the goal's reward while at alpha = 1 it dominates it (docs/guide/exploration.md)
    """
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; choose from {', '.join(AGENTS)}")
    env = gym.make(GRIDWORLD_ID, size=size)
    kwargs: dict = {"learning_rate": learning_rate, "gamma": gamma, "seed": seed}
    if name == "egreedy":
        kwargs["epsilon"] = epsilon
    else:
        kwargs["temperature"] = temperature
    agent = AGENTS[name](env.observation_space.n, env.action_space.n, **kwargs)
    stats = run_episodes(agent, env, episodes, seed=seed)
    if label is None:
        label = f"{name}, eps = {epsilon}" if name == "egreedy" else f"{name}, alpha = {temperature}"
    return AgentRun(label, agent, stats, size)


def summary_table(runs: list[AgentRun]) -> str:
    header = [
        "| agent | episodes | success rate | success, last 100 | distinct state-actions | move from start |",
        "|---|---|---|---|---|---|",
    ]
    return "\n".join(header + [run.summary() for run in runs])


def draw(runs: list[AgentRun], path: str) -> None:
    """Write the pictures of ``runs`` side by side to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(2, len(runs), figsize=(4.2 * len(runs), 8.4), squeeze=False)
    for column, run in enumerate(runs):
        size, agent = run.size, run.agent
        states = np.arange(size * size)
        probs = np.stack([agent.policy(int(s)) for s in states])
        best = probs.argmax(axis=1)
        values = agent.q[states, best].reshape(size, size)

        ax = axes[0, column]
        image = ax.imshow(values, cmap="viridis")
        rows, cols = np.divmod(states, size)
        ax.quiver(cols, rows, MOVES[best, 1], -MOVES[best, 0], color="white", scale=size * 1.6, width=0.006)
        ax.set_title(f"{run.label}\nvalue and most probable move", fontsize=9)
        fig.colorbar(image, ax=ax, fraction=0.046)

        # visits: a 3x3 block per cell, the eight moves around the centre
        blocks = np.full((3 * size, 3 * size), np.nan)
        for move, (dr, dc) in enumerate(MOVES):
            blocks[1 + dr :: 3, 1 + dc :: 3] = agent.visits[:, move].reshape(size, size)
        ax = axes[1, column]
        image = ax.imshow(np.where(blocks > 0, blocks, np.nan), cmap="magma", norm=LogNorm(vmin=1))
        ax.set_title(f"visits per state-action ({int((agent.visits > 0).sum())} distinct)", fontsize=9)
        fig.colorbar(image, ax=ax, fraction=0.046)
        for row in axes[:, column]:
            row.set_xticks([])
            row.set_yticks([])
        start, goal = size // 2, (0, size - 1)
        axes[0, column].plot(start, start, "o", color="red")
        axes[0, column].plot(goal[1], goal[0], "*", color="gold", markersize=14)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
