"""SACD: what is particular to discrete SAC (its losses are in tests/test_losses.py; the SB3-style runs of every
discrete model in tests/test_run.py; save/load in tests/test_save_load.py)."""

import math

import numpy as np
import pytest
from helpers import small

from sb3_maxent import SACD


@pytest.mark.parametrize("model_class", [SACD])
def test_annealed_target_entropy(model_class):
    model = model_class(
        "MlpPolicy", "CartPole-v1", target_entropy_ratio="lin_0.9_0.1", seed=0, **small(buffer_size=250)
    )
    assert model.temperature.target_entropy(1.0) == pytest.approx(0.9 * math.log(2))
    model.learn(200)
    assert model.logger.name_to_value["train/target_entropy"] == pytest.approx(0.1 * math.log(2), rel=0.05)
    explicit = model_class("MlpPolicy", "CartPole-v1", target_entropy="exp_0.6_0.06", seed=0, **small(buffer_size=250))
    assert explicit.temperature.target_entropy(0.5) == pytest.approx(math.sqrt(0.6 * 0.06))


@pytest.mark.parametrize("model_class", [SACD])
@pytest.mark.parametrize("n_critics", [1, 3])
@pytest.mark.parametrize("share_features_extractor", [False, True])
def test_critics(model_class, n_critics, share_features_extractor):
    policy_kwargs = dict(net_arch=[16], n_critics=n_critics, share_features_extractor=share_features_extractor)
    model = model_class("MlpPolicy", "CartPole-v1", **small(buffer_size=250, policy_kwargs=policy_kwargs))
    model.learn(100)
    assert model.critic(model.policy.obs_to_tensor(np.zeros(4, dtype=np.float32))[0]).shape == (
        1,
        n_critics,
        2,
    )


@pytest.mark.parametrize("model_class", [SACD])
def test_hard_target_update_every_n_gradient_steps(model_class):
    model = model_class(
        "MlpPolicy",
        "CartPole-v1",
        tau=1.0,
        target_update_interval=10,
        train_freq=1,
        gradient_steps=1,
        **small(buffer_size=250),
    )
    model.learn(59)  # 9 gradient steps after learning_starts=50: no copy yet
    critic, target = model.critic.state_dict(), model.critic_target.state_dict()
    assert any(not (critic[k] == target[k]).all() for k in critic)
    model.learn(1, reset_num_timesteps=False)  # the 10th gradient step copies the critics
    critic, target = model.critic.state_dict(), model.critic_target.state_dict()
    assert all((critic[k] == target[k]).all() for k in critic)
