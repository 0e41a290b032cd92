"""Entropy measures against closed forms, their limits and numerics, and their use by SACD and MaxEntSAC."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from sb3_maxent import SACD, MaxEntSAC
from sb3_maxent.common.entropies import (
    EntropyMeasure,
    gaussian_entropy,
    make_entropy_measure,
    renyi_categorical,
    renyi_sampled,
    shannon_categorical,
    tsallis_categorical,
    tsallis_sampled,
)

UNIFORM4 = th.log_softmax(th.zeros(1, 4, dtype=th.float64), dim=-1)
ONE_HOT = th.log_softmax(th.tensor([[0.0, -1e4, -1e4, -1e4]], dtype=th.float64), dim=-1)


@pytest.mark.parametrize("q", [0.5, 1.5, 2.0, 3.0])
def test_tsallis_closed_forms(q):
    # uniform over A: (1 - A^(1-q)) / (q - 1); one-hot: 0
    assert tsallis_categorical(UNIFORM4, q).item() == pytest.approx((1 - 4 ** (1 - q)) / (q - 1))
    assert tsallis_categorical(ONE_HOT, q).item() == pytest.approx(0.0, abs=1e-9)
    probs = th.tensor([[0.1, 0.2, 0.3, 0.4]], dtype=th.float64)
    assert tsallis_categorical(probs.log(), q).item() == pytest.approx((1 - (probs**q).sum().item()) / (q - 1))


def test_tsallis_q2_is_one_minus_sum_of_squares():
    probs = th.tensor([[0.5, 0.25, 0.25]], dtype=th.float64)
    assert tsallis_categorical(probs.log(), 2.0).item() == pytest.approx(1 - (0.25 + 2 * 0.0625))


@pytest.mark.parametrize("order", [0.5, 2.0, 5.0])
def test_renyi_closed_forms(order):
    assert renyi_categorical(UNIFORM4, order).item() == pytest.approx(math.log(4))  # every order: log A
    assert renyi_categorical(ONE_HOT, order).item() == pytest.approx(0.0, abs=1e-9)
    probs = th.tensor([[0.1, 0.2, 0.3, 0.4]], dtype=th.float64)
    expected = math.log((probs**order).sum().item()) / (1 - order)
    assert renyi_categorical(probs.log(), order).item() == pytest.approx(expected)


@pytest.mark.parametrize("limit", [1.0 + 1e-3, 1.0 - 1e-3, 1.0 + 1e-5])
def test_limits_are_shannon(limit):
    """q -> 1 and order -> 1 give Shannon, within 2e-3 nats at |parameter - 1| = 1e-3."""
    log_probs = th.log(th.tensor([[0.1, 0.2, 0.3, 0.4]], dtype=th.float64))
    shannon = shannon_categorical(log_probs).item()
    assert tsallis_categorical(log_probs, limit).item() == pytest.approx(shannon, abs=2e-3)
    assert renyi_categorical(log_probs, limit).item() == pytest.approx(shannon, abs=2e-3)


@pytest.mark.parametrize("measure", ["tsallis", "renyi"])
@pytest.mark.parametrize("parameter", [0.3, 0.999, 2.0, 4.0])
def test_finite_values_and_gradients_at_the_edges(measure, parameter):
    logits = th.tensor([[30.0, -30.0, 0.0], [1e3, -1e3, 0.0]], requires_grad=True)  # near one-hot
    log_probs = th.log_softmax(logits, dim=-1)
    entropy = make_entropy_measure(measure, entropic_index=parameter, order=parameter).categorical(log_probs)
    entropy.sum().backward()
    assert th.isfinite(entropy).all() and th.isfinite(logits.grad).all()
    samples = th.tensor([[-200.0, 50.0], [0.0, 1.0]], requires_grad=True)  # wild log-densities
    estimate = make_entropy_measure(measure, entropic_index=parameter, order=parameter).sampled(samples)
    estimate.sum().backward()
    assert th.isfinite(estimate).all() and th.isfinite(samples.grad).all()


@pytest.mark.parametrize("std", [0.3, 1.0, 2.0])
def test_gaussian_closed_forms_and_sampled_estimates(std):
    """1-D Gaussian: Rényi = 1/2 log(2 pi s^2) + log(beta) / (2 (beta - 1));
    Tsallis = (1 - (2 pi s^2)^((1-q)/2) q^(-1/2)) / (q - 1); estimates from 200k samples within 2%."""
    generator = th.Generator().manual_seed(0)
    x = th.randn(200_000, 1, generator=generator, dtype=th.float64) * std
    log_density = -0.5 * (x / std) ** 2 - math.log(std * math.sqrt(2 * math.pi))  # (M, B=1)
    renyi = 0.5 * math.log(2 * math.pi * std**2) + math.log(2.0) / 2.0
    assert gaussian_entropy(std, 1, EntropyMeasure("renyi", 2.0)) == pytest.approx(renyi)
    assert renyi_sampled(log_density, 2.0).item() == pytest.approx(renyi, rel=0.02, abs=0.01)
    tsallis = (1 - (2 * math.pi * std**2) ** (-0.25) * 1.5**-0.5) / 0.5
    assert gaussian_entropy(std, 1, EntropyMeasure("tsallis", 1.5)) == pytest.approx(tsallis)
    assert tsallis_sampled(log_density, 1.5).item() == pytest.approx(tsallis, rel=0.02, abs=0.01)
    shannon = 0.5 * math.log(2 * math.pi * math.e * std**2)
    assert gaussian_entropy(std, 1, EntropyMeasure()) == pytest.approx(shannon)


def test_bad_measures():
    with pytest.raises(ValueError, match="shannon"):
        make_entropy_measure("gini")
    with pytest.raises(ValueError, match="entropic_index"):
        make_entropy_measure("tsallis", entropic_index=-1.0)
    with pytest.raises(ValueError, match="order"):
        SACD("MlpPolicy", "CartPole-v1", entropy="renyi", order=0.0)
    with pytest.raises(ValueError, match="n_entropy_samples >= 2"):
        MaxEntSAC("MlpPolicy", "Pendulum-v1", entropy="renyi")


SMALL = dict(buffer_size=300, learning_starts=50, batch_size=16, policy_kwargs=dict(net_arch=[16]))


@pytest.mark.parametrize(
    "kwargs", [dict(entropy="tsallis", entropic_index=2.0), dict(entropy="renyi", order=0.5), dict(entropy="renyi")]
)
def test_sacd_with_each_measure(kwargs):
    model = SACD("MlpPolicy", "CartPole-v1", seed=0, **SMALL, **kwargs)
    measure = model.entropy_measure
    # auto target: ratio * the measure's value for the uniform policy
    assert model.temperature.target_entropy(1.0) == pytest.approx(0.5 * measure.max_categorical(2))
    model.learn(150)
    values = model.logger.name_to_value
    assert np.isfinite(values["train/actor_loss"]) and 0 <= values["train/entropy"] <= measure.max_categorical(2)


@pytest.mark.parametrize(
    "kwargs",
    [dict(entropy="tsallis", entropic_index=1.5), dict(entropy="renyi", order=2.0, n_entropy_samples=4)],
)
def test_maxent_sac_with_each_measure(kwargs, tmp_path):
    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", seed=0, **SMALL, **kwargs)
    std = math.sqrt(math.exp(-2) / (2 * math.pi * math.e))  # the Gaussian with Shannon entropy -1
    assert model.temperature.target_entropy(1.0) == pytest.approx(gaussian_entropy(std, 1, model.entropy_measure))
    model.learn(150)
    assert np.isfinite(model.logger.name_to_value["train/critic_loss"])
    model.save(tmp_path / "model.zip")
    loaded = MaxEntSAC.load(tmp_path / "model.zip")
    assert loaded.entropy_measure == model.entropy_measure and loaded.n_entropy_samples == model.n_entropy_samples


class OneStepBandit(gym.Env):
    """One state, three arms with fixed rewards, every episode one step long."""

    observation_space = spaces.Box(0.0, 1.0, (1,))
    action_space = spaces.Discrete(3)
    rewards = np.array([1.0, 0.5, 0.0])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.ones(1, dtype=np.float32), {}

    def step(self, action):
        return np.ones(1, dtype=np.float32), float(self.rewards[int(action)]), True, False, {}


def test_sacd_learns_the_regularised_optimum_of_a_bandit():
    """With alpha fixed, the Shannon-regularised optimum is softmax(r / alpha): total variation <= 0.05."""
    alpha = 0.5
    model = SACD(
        "MlpPolicy",
        OneStepBandit(),
        ent_coef=alpha,
        learning_rate=3e-3,
        buffer_size=5000,
        learning_starts=200,
        batch_size=64,
        policy_kwargs=dict(net_arch=[32]),
        seed=0,
    )
    model.learn(2500)
    with th.no_grad():
        probs, _ = model.actor.action_probs(th.ones(1, 1))
    optimum = th.softmax(th.tensor(OneStepBandit.rewards) / alpha, dim=0)
    assert 0.5 * (probs[0].double() - optimum).abs().sum().item() <= 0.05
