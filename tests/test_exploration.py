"""Optimistic Actor-Critic exploration: the bound and the mean shift by hand, and its use in MaxEntSAC."""

import math

import numpy as np
import pytest
import torch as th
from helpers import small

from sb3_maxent import MaxEntSAC
from sb3_maxent.maxent_sac.exploration import oac_shifted_mean, q_upper_bound


def test_upper_bound_by_hand():
    # Q1 = 1, Q2 = 3: mean 2, |Q1 - Q2| / 2 = 1 -> 2 + beta
    assert q_upper_bound(th.tensor([[1.0, 3.0]]), 2.0).item() == pytest.approx(4.0)
    with pytest.raises(ValueError, match="n_critics >= 2"):
        q_upper_bound(th.tensor([[1.0]]), 1.0)


def test_shifted_mean_by_hand_and_its_kl_is_delta():
    mean, std, grad, delta = th.zeros(1, 2), th.tensor([[1.0, 2.0]]), th.tensor([[1.0, 1.0]]), 0.5
    shifted = oac_shifted_mean(mean, std, grad, delta)
    # Sigma g = (1, 4), ||g||_Sigma = sqrt(5): shift = sqrt(2 delta) (1, 4) / sqrt(5)
    expected = math.sqrt(2 * delta) * th.tensor([[1.0, 4.0]]) / math.sqrt(5)
    assert th.allclose(shifted, expected, atol=1e-5)
    # KL(N(mu_E, Sigma) || N(mu_T, Sigma)) = 1/2 (mu_E - mu_T)^T Sigma^-1 (mu_E - mu_T) = delta
    kl = 0.5 * ((shifted - mean) ** 2 / std**2).sum()
    assert kl.item() == pytest.approx(delta, rel=1e-4)
    assert th.equal(oac_shifted_mean(mean, std, grad, 0.0), mean)


def test_oac_collects_with_the_shifted_policy_and_leaves_predict_alone():
    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", exploration="oac", seed=0, **small())
    calls = []
    original = model._oac_actions

    def counting(observations):
        calls.append(observations.shape)
        return original(observations)

    model._oac_actions = counting
    model.learn(120)
    assert len(calls) == 120 - 50  # every step after the warm-up
    assert model._n_updates > 0
    # predict (evaluation) takes the policy's own mean, tanh(mu), not OAC's shifted one
    observations = np.stack([model.observation_space.sample() for _ in range(8)])
    with th.no_grad():
        mean, log_std, _ = model.actor.get_action_dist_params(th.as_tensor(observations))
    expected = model.policy.unscale_action(th.tanh(mean).numpy())
    assert np.allclose(model.predict(observations, deterministic=True)[0], expected, atol=1e-6)
    # while collection uses the shifted mean: with the same noise, OAC's action is not the policy's sample
    th.manual_seed(0)
    oac = model._oac_actions(th.as_tensor(observations))
    th.manual_seed(0)
    own = th.tanh(mean + log_std.exp() * th.randn_like(mean))
    assert not th.allclose(oac, own, atol=1e-4)


def test_oac_moves_actions_up_the_bound():
    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", exploration="oac", oac_beta_ub=0.0, oac_delta=2.0, seed=0, **small())
    observations = th.as_tensor(np.stack([model.observation_space.sample() for _ in range(256)]))
    with th.no_grad():
        mean, _, _ = model.actor.get_action_dist_params(observations)
    pre_tanh = mean.clone().requires_grad_(True)
    q_mean = th.cat(model.critic(observations, th.tanh(pre_tanh)), dim=1).mean(dim=1)
    (grad,) = th.autograd.grad(q_mean.sum(), pre_tanh)
    th.manual_seed(1)
    actions = model._oac_actions(observations)
    # on average the exploration actions sit on the side where the critics' mean increases
    assert ((th.atanh(actions.clamp(-0.999, 0.999)) - mean) * grad.sign()).mean() > 0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(exploration="ucb"), "exploration="),
        (dict(exploration="oac", use_sde=True), "use_sde"),
        (dict(exploration="oac", oac_delta=-1.0), "oac_delta"),
        (dict(exploration="oac", policy_kwargs=dict(n_critics=1)), "two critics"),
    ],
)
def test_oac_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        MaxEntSAC("MlpPolicy", "Pendulum-v1", **kwargs)
