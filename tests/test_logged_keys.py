"""What a user sees in TensorBoard: the spread of Q, the buffers' state, and an entropy key for every algorithm."""

import pytest
import torch as th
from helpers import small
from stable_baselines3.common.logger import configure

from sb3_maxent import DSPG, SACD, SQL, EREReplayBuffer, MaxEntSAC, PrioritizedEREReplayBuffer, SoftDQN

th.set_num_threads(1)
Q_KEYS = {"train/q_mean", "train/q_std", "train/q_min", "train/q_max", "train/target_q_mean"}


def _keys_after_a_short_run(model):
    model.set_logger(configure(None, []))
    model.learn(120)
    return dict(model.logger.name_to_value)


@pytest.mark.parametrize(
    "model_class, env_id, entropy_key",
    [
        (SACD, "CartPole-v1", "train/entropy"),
        (MaxEntSAC, "Pendulum-v1", "train/entropy"),
        (SoftDQN, "CartPole-v1", "train/entropy"),
        (DSPG, "Pendulum-v1", "train/entropy"),
        (SQL, "Pendulum-v1", "train/entropy_knn"),
    ],
)
def test_every_algorithm_logs_the_spread_of_q_and_an_entropy(model_class, env_id, entropy_key):
    values = _keys_after_a_short_run(
        model_class("MlpPolicy", env_id, **small(seed=0, policy_kwargs=dict(net_arch=[8])))
    )
    assert set(values) >= Q_KEYS, sorted(values)
    assert values["train/q_min"] <= values["train/q_mean"] <= values["train/q_max"]
    assert values["train/q_std"] >= 0
    assert entropy_key in values


def test_the_buffers_log_ere_s_window_and_per_s_beta_and_largest_priority():
    values = _keys_after_a_short_run(
        MaxEntSAC(
            "MlpPolicy",
            "Pendulum-v1",
            replay_buffer_class=EREReplayBuffer,
            **small(seed=0, policy_kwargs=dict(net_arch=[8])),
        )
    )
    assert 1 <= values["train/ere_window"] <= 120
    values = _keys_after_a_short_run(
        MaxEntSAC(
            "MlpPolicy",
            "Pendulum-v1",
            replay_buffer_class=PrioritizedEREReplayBuffer,
            **small(seed=0, policy_kwargs=dict(net_arch=[8])),
        )
    )
    assert {"train/ere_window", "train/per_beta", "train/per_max_priority"} <= set(values)
    assert 0.4 <= values["train/per_beta"] <= 1.0 and values["train/per_max_priority"] >= 1.0
