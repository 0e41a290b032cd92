"""Tabular agents for the grid-world demonstration: epsilon-greedy, softmax and soft Q-learning.

Each agent keeps a Q table and counts its visits per state-action. The temperature of the softmax and
soft agents is a constant or an annealing string of the package's grammar (``"lin_0.5_0.005"``),
annealed over the episodes of :func:`run_episodes`.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from sb3_maxent.common.schedules import parse_annealed


def boltzmann_policy(q_values: np.ndarray, temperature: float) -> np.ndarray:
    """``pi(a|s) = exp(Q(s,a)/alpha) / sum_b exp(Q(s,b)/alpha)`` over the last axis (computed stably)."""
    logits = q_values / temperature
    logits = logits - logits.max(axis=-1, keepdims=True)
    weights = np.exp(logits)
    return weights / weights.sum(axis=-1, keepdims=True)


def soft_value(q_values: np.ndarray, temperature: float) -> np.ndarray:
    """Soft state value ``V(s) = alpha log sum_a exp(Q(s,a)/alpha)`` (Haarnoja et al. 2017, arXiv 1702.08165, eq. 3)."""
    logits = q_values / temperature
    top = logits.max(axis=-1)
    return temperature * (top + np.log(np.exp(logits - top[..., None]).sum(axis=-1)))


def q_learning_target(reward: float, next_q_values: np.ndarray, terminated: bool, gamma: float) -> float:
    """Watkins' target ``r + gamma (1 - d) max_a Q(s', a)``; a truncated episode is bootstrapped (d = 0)."""
    return reward + (0.0 if terminated else gamma * float(next_q_values.max()))


def tabular_soft_q_target(
    reward: float, next_q_values: np.ndarray, terminated: bool, gamma: float, temperature: float
) -> float:
    """Soft Q-learning target ``r + gamma (1 - d) V(s')`` with the soft value of :func:`soft_value`."""
    return reward + (0.0 if terminated else gamma * float(soft_value(next_q_values, temperature)))


class TabularAgent:
    """Q table, visit counts and the one-step update ``Q(s,a) += lr (y - Q(s,a))``.

    :param n_states: number of states
    :param n_actions: number of actions
    :param learning_rate: step size of the update
    :param gamma: discount factor
    :param seed: seed of the agent's action sampling
    """

    name = "tabular"

    def __init__(self, n_states: int, n_actions: int, learning_rate: float = 0.1, gamma: float = 0.99, seed=None):
        self.q = np.zeros((n_states, n_actions))
        self.visits = np.zeros((n_states, n_actions), dtype=np.int64)
        self.learning_rate, self.gamma = learning_rate, gamma
        self.rng = np.random.default_rng(seed)
        self.progress_remaining = 1.0

    def act(self, state: int) -> int:
        raise NotImplementedError

    def target(self, reward: float, next_state: int, terminated: bool) -> float:
        return q_learning_target(reward, self.q[next_state], terminated, self.gamma)

    def policy(self, state: int) -> np.ndarray:
        """The action probabilities the agent would act with in ``state`` now."""
        raise NotImplementedError

    def greedy_action(self, state: int) -> int:
        """The most probable move (the greedy one for Q-learning; ties to the first)."""
        return int(np.argmax(self.policy(state)))

    def _argmax(self, state: int) -> int:
        best = np.flatnonzero(self.q[state] == self.q[state].max())
        return int(self.rng.choice(best))  # random tie-breaking: a zero Q table is not "always north"

    def update(self, state: int, action: int, reward: float, next_state: int, terminated: bool) -> None:
        self.visits[state, action] += 1
        y = self.target(reward, next_state, terminated)
        self.q[state, action] += self.learning_rate * (y - self.q[state, action])


class EpsilonGreedyQLearning(TabularAgent):
    """Q-learning acting epsilon-greedily: a uniformly random move with probability ``epsilon``."""

    name = "egreedy"

    def __init__(self, *args, epsilon: float = 0.1, **kwargs):
        super().__init__(*args, **kwargs)
        self.epsilon = epsilon

    def act(self, state: int) -> int:
        if self.rng.uniform() < self.epsilon:
            return int(self.rng.integers(self.q.shape[1]))
        return self._argmax(state)

    def policy(self, state: int) -> np.ndarray:
        probs = np.full(self.q.shape[1], self.epsilon / self.q.shape[1])
        best = np.flatnonzero(self.q[state] == self.q[state].max())
        probs[best] += (1.0 - self.epsilon) / len(best)
        return probs


class SoftmaxQLearning(TabularAgent):
    """Q-learning (max target) acting with the Boltzmann policy ``softmax(Q/alpha)``.

    :param temperature: alpha, a float or an annealing string such as ``"lin_0.5_0.005"``
    """

    name = "softmax"

    def __init__(self, *args, temperature: float | str = 0.05, **kwargs):
        super().__init__(*args, **kwargs)
        self.temperature_schedule = parse_annealed(temperature, "temperature")
        if min(self.temperature_schedule.start, self.temperature_schedule.end) <= 0:
            raise ValueError(f"temperature={temperature!r} must stay positive")

    @property
    def temperature(self) -> float:
        return self.temperature_schedule(self.progress_remaining)

    def policy(self, state: int) -> np.ndarray:
        return boltzmann_policy(self.q[state], self.temperature)

    def act(self, state: int) -> int:
        return int(self.rng.choice(self.q.shape[1], p=self.policy(state)))


class SoftQLearning(SoftmaxQLearning):
    """Soft Q-learning (Haarnoja et al. 2017): the Boltzmann policy and the soft target ``r + gamma V(s')``.

    The entropy bonus is in the values themselves, so a high temperature changes where the agent wants to
    go, not only how randomly it moves.
    """

    name = "soft"

    def target(self, reward: float, next_state: int, terminated: bool) -> float:
        return tabular_soft_q_target(reward, self.q[next_state], terminated, self.gamma, self.temperature)


AGENTS: dict[str, type[TabularAgent]] = {
    cls.name: cls for cls in (EpsilonGreedyQLearning, SoftmaxQLearning, SoftQLearning)
}


@dataclass
class EpisodeStats:
    returns: np.ndarray
    lengths: np.ndarray


def run_episodes(agent: TabularAgent, env: gym.Env, episodes: int, seed: int | None = None) -> EpisodeStats:
    """Train ``agent`` for ``episodes`` episodes; temperatures anneal with the episode count."""
    returns, lengths = np.zeros(episodes), np.zeros(episodes, dtype=np.int64)
    for episode in range(episodes):
        agent.progress_remaining = 1.0 - episode / episodes
        state, _ = env.reset(seed=seed if episode == 0 else None)
        done = False
        while not done:
            action = agent.act(state)
            next_state, reward, terminated, truncated, _ = env.step(action)
            agent.update(state, action, float(reward), next_state, terminated)
            returns[episode] += reward
            lengths[episode] += 1
            state, done = next_state, terminated or truncated
    agent.progress_remaining = 0.0
    return EpisodeStats(returns, lengths)


def soft_value_iteration(env: gym.Env, gamma: float, temperature: float, iterations: int = 1000) -> np.ndarray:
    """Exact soft Q values of a deterministic tabular env by iterating ``Q(s,a) = r + gamma (1 - d) V(s')``.

    Used to check what the learning agents should converge to. The env must expose ``size``, ``goal`` and
    the dynamics of :class:`~sb3_maxent.envs.GridWorldEnv`.

    :return: Q, shape (n_states, n_actions)
    """
    from sb3_maxent.envs.gridworld import MOVES

    grid = env.unwrapped
    size = grid.size
    rows, cols = np.divmod(np.arange(size * size), size)
    next_rows = np.clip(rows[:, None] + MOVES[None, :, 0], 0, size - 1)
    next_cols = np.clip(cols[:, None] + MOVES[None, :, 1], 0, size - 1)
    next_states = next_rows * size + next_cols  # (S, A)
    reaches_goal = (next_rows == grid.goal[0]) & (next_cols == grid.goal[1])
    q = np.zeros((size * size, len(MOVES)))
    for _ in range(iterations):
        q = np.where(reaches_goal, 1.0, gamma * soft_value(q, temperature)[next_states])
    return q
