"""The grid world, the tabular agents, and the demonstration command: behaviour, not pixels."""

import math

import gymnasium as gym
import numpy as np
import pytest

from sb3_maxent.cli import main
from sb3_maxent.envs import GRIDWORLD_ID, MOVE_NAMES
from sb3_maxent.tabular.agents import (
    boltzmann_policy,
    q_learning_target,
    soft_value,
    soft_value_iteration,
    tabular_soft_q_target,
)
from sb3_maxent.tabular.demo import TEMPERATURE_EXPERIMENTS, heads_for_goal, train_agent


def test_grid_world_dynamics():
    env = gym.make(GRIDWORLD_ID, size=5)
    obs, _ = env.reset(seed=0)
    assert obs == 2 * 5 + 2  # the middle
    assert env.action_space.n == 8
    obs, reward, terminated, _, _ = env.step(MOVE_NAMES.index("NE"))
    assert (obs, reward, terminated) == (1 * 5 + 3, 0.0, False)
    obs, reward, terminated, _, _ = env.step(MOVE_NAMES.index("NE"))
    assert (obs, reward, terminated) == (4, 1.0, True)  # the top-right corner
    env.reset()
    for _ in range(5):
        obs, *_ = env.step(MOVE_NAMES.index("SW"))
    assert obs == 4 * 5 + 0  # walls hold the agent in the grid


def test_grid_world_cut_off_at_100_steps():
    env = gym.make(GRIDWORLD_ID)
    env.reset(seed=0)
    truncations = []
    for _ in range(100):
        _, reward, terminated, truncated, _ = env.step(MOVE_NAMES.index("S"))
        assert reward == 0.0 and not terminated
        truncations.append(truncated)
    assert truncations == [False] * 99 + [True]


def test_tabular_targets_by_hand():
    q = np.array([1.0, 0.0])
    # V = alpha log(e^(1/alpha) + e^0); alpha = 0.5: 0.5 log(e^2 + 1)
    assert soft_value(q, 0.5) == pytest.approx(0.5 * math.log(math.e**2 + 1))
    assert soft_value(np.array([1e4, 0.0]), 0.01) == pytest.approx(1e4)  # no overflow
    assert boltzmann_policy(q, 0.5) == pytest.approx([math.e**2 / (math.e**2 + 1), 1 / (math.e**2 + 1)])
    assert q_learning_target(0.5, q, False, 0.9) == pytest.approx(0.5 + 0.9)
    assert q_learning_target(0.5, q, True, 0.9) == 0.5
    assert tabular_soft_q_target(0.0, q, False, 0.9, 0.5) == pytest.approx(0.9 * 0.5 * math.log(math.e**2 + 1))


@pytest.mark.parametrize(
    "gamma, temperature, goal_seeking",
    [(0.9, 0.005, True), (0.9, 0.05, True), (0.9, 0.2, False), (0.9, 1.0, False), (0.99, 0.005, False)],
)
def test_exact_soft_values(gamma, temperature, goal_seeking):
    """Soft value iteration: whether the soft-optimal move from the start heads for the goal.

    The entropy stream alpha log 8 / (1 - gamma) against the goal's reward of 1 decides it.
    """
    env = gym.make(GRIDWORLD_ID)
    q = soft_value_iteration(env, gamma, temperature, iterations=2000)
    assert heads_for_goal(int(q[5 * 11 + 5].argmax())) == goal_seeking


def test_soft_q_learning_explores_more_than_epsilon_greedy():
    egreedy = train_agent("egreedy", episodes=500, seed=0)
    soft = train_agent("soft", episodes=500, seed=0, temperature=0.05)
    assert (soft.agent.visits > 0).sum() > (egreedy.agent.visits > 0).sum()
    assert egreedy.stats.returns[-100:].mean() > 0.9  # and epsilon-greedy does learn the task


def test_high_temperature_avoids_the_goal_and_annealing_restores_it():
    runs = {
        label: train_agent("soft", episodes, seed=0, temperature=temperature, label=label)
        for label, temperature, episodes in TEMPERATURE_EXPERIMENTS
    }
    hot, annealed = runs["soft, alpha = 1.0"], runs["soft, alpha annealed 0.5 -> 0.005"]
    # at alpha = 1 the entropy bonus alpha log 8 / (1 - gamma) = 20.8 outweighs the goal's reward of 1
    assert not heads_for_goal(hot.agent.greedy_action(hot.start_state))
    assert heads_for_goal(annealed.agent.greedy_action(annealed.start_state))
    assert annealed.stats.returns[-100:].mean() > 0.9


def test_command_writes_a_png(tmp_path, capsys):
    out = tmp_path / "fig.png"
    assert main(["gridworld", "--agents", "egreedy,softmax,soft", "--episodes", "20", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "distinct state-actions" in capsys.readouterr().out
    assert main(["gridworld", "--agents", "greedy", "--episodes", "5", "--out", str(out)]) == 2
