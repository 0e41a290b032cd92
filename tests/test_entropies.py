"""Entropy measures against closed forms, their limits and numerics, and their use by SACD and MaxEntSAC."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from helpers import small

from sb3_maxent import SACD, MaxEntSAC
from sb3_maxent.common.entropies import (
    EntropyMeasure,
    gaussian_entropy,
    make_entropy_measure,
    renyi_categorical,
    renyi_sampled,
    shannon_categorical,
    tsallis_categorical,
    tsallis_clamped_fraction,
    tsallis_sampled,
)
from sb3_maxent.maxent_sac.maxent_sac import squashed_log_prob_per_dimension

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


@pytest.mark.parametrize(
    "kwargs", [dict(entropy="tsallis", entropic_index=2.0), dict(entropy="renyi", order=0.5), dict(entropy="renyi")]
)
def test_sacd_with_each_measure(kwargs):
    model = SACD("MlpPolicy", "CartPole-v1", seed=0, **small(buffer_size=300), **kwargs)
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
    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", seed=0, **small(buffer_size=300), **kwargs)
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


def test_tsallis_of_a_17_dimensional_gaussian_is_summed_over_dimensions():
    """The authors' TAC code takes ln_q of each dimension's density and sums (not ln_q of the joint density).

    N(0, 0.05^2 I_17), q = 2: per dimension S_2 = 1 - 1 / (2 sqrt(pi) 0.05) = -4.6419, so S = 17 * -4.6419 =
    -78.912. The joint's q-log would give about -5.9e12, with gradients near 1e17."""
    std, dim, q = 0.05, 17, 2.0
    per_dim_value = 1.0 - 1.0 / (2.0 * math.sqrt(math.pi) * std)
    assert gaussian_entropy(std, dim, EntropyMeasure("tsallis", q)) == pytest.approx(dim * per_dim_value)
    assert dim * per_dim_value == pytest.approx(-78.912, abs=1e-3)
    generator = th.Generator().manual_seed(0)
    log_std = th.full((dim,), math.log(std), dtype=th.float64, requires_grad=True)
    x = th.randn(20_000, 1, dim, generator=generator, dtype=th.float64) * log_std.exp()  # (M, B=1, D)
    log_density = -0.5 * (x / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
    estimate = tsallis_sampled(log_density, q)
    assert estimate.item() == pytest.approx(dim * per_dim_value, rel=0.02)
    assert float(tsallis_clamped_fraction(log_density.detach(), q)) == 0.0  # no term at a bound
    estimate.sum().backward()
    # d S / d log sigma_d = sigma d/dsigma (1 - 1 / (2 sqrt(pi) sigma)) = 1 / (2 sqrt(pi) sigma) = 5.642 per dim
    assert th.isfinite(log_std.grad).all()
    assert log_std.grad.numpy() == pytest.approx(np.full(dim, 1.0 / (2 * math.sqrt(math.pi) * std)), rel=0.05)


def test_tsallis_bounds_are_the_authors_and_are_counted():
    # log-densities: inside, below the floor log(1e-6), above the q = 2 cap 8 log 10 = 18.42
    log_density = th.tensor([[[0.0, -20.0, 25.0, 18.0]]])
    assert float(tsallis_clamped_fraction(log_density, 2.0)) == pytest.approx(0.5)
    terms = [math.expm1(0.0), math.expm1(math.log(1e-6)), math.expm1(8 * math.log(10)), math.expm1(18.0)]
    assert tsallis_sampled(log_density, 2.0).item() == pytest.approx(-sum(terms), rel=1e-5)
    assert float(tsallis_clamped_fraction(log_density, 1.5)) == pytest.approx(0.25)  # only the floor below q = 2


def test_squashed_log_prob_per_dimension_sums_to_sb3s():
    model = MaxEntSAC("MlpPolicy", OneStepBox(5), seed=0, **small(buffer_size=300))
    observations = th.ones(8, 1)
    actions, log_prob = model.actor.action_log_prob(observations)
    per_dim = squashed_log_prob_per_dimension(model.actor, actions)
    assert per_dim.shape == (8, 5)
    assert th.allclose(per_dim.sum(dim=-1), log_prob, atol=1e-5)


class OneStepBox(gym.Env):
    """One state, D-dimensional actions, reward -||a - a*||^2 with a* = (0.5, -0.5, 0.5, ...), one step long."""

    observation_space = spaces.Box(0.0, 1.0, (1,))

    def __init__(self, dim: int = 17):
        self.action_space = spaces.Box(-1.0, 1.0, (dim,))
        self.best = np.where(np.arange(dim) % 2 == 0, 0.5, -0.5).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.ones(1, dtype=np.float32), {}

    def step(self, action):
        return np.ones(1, dtype=np.float32), -float(np.sum((action - self.best) ** 2)), True, False, {}


def test_maxent_sac_tsallis_finds_the_optimum_of_a_17_dimensional_bandit():
    """q = 2, alpha 0.01. Per dimension, max E[-(a - a*)^2] + alpha (1 - int p^2) has sigma = (alpha / (4 sqrt(pi)))
    ^(1/3) = 0.112 (Gaussian, tanh ignored). The joint q-log of the old estimator drove sigma to 0.25-0.29 here."""
    env = OneStepBox(17)
    model = MaxEntSAC(
        "MlpPolicy",
        env,
        entropy="tsallis",
        entropic_index=2.0,
        ent_coef=0.01,
        learning_rate=3e-3,
        buffer_size=5000,
        learning_starts=200,
        batch_size=64,
        policy_kwargs=dict(net_arch=[64, 64]),
        seed=0,
    )
    model.learn(1500)
    values = model.logger.name_to_value
    assert np.isfinite(values["train/critic_loss"]) and np.isfinite(values["train/actor_loss"])
    assert values["train/entropy_clamped"] == 0.0
    action, _ = model.predict(np.ones(1, dtype=np.float32), deterministic=True)
    assert np.abs(action - env.best).max() < 0.15, action
    with th.no_grad():
        samples, _ = model.actor.action_log_prob(th.ones(4000, 1))
    optimum = (0.01 / (4 * math.sqrt(math.pi))) ** (1 / 3)
    assert optimum == pytest.approx(0.1122, abs=1e-4)
    assert np.all(np.abs(samples.std(dim=0).numpy() - optimum) < 0.04), samples.std(dim=0)


def test_tsallis_index_is_the_papers_q_in_both_forms():
    """-E[ln_q pi] with ln_q x = (x^(q-1) - 1)/(q-1) equals Tsallis's E[ln_q(1/pi)] with (x^(1-q) - 1)/(1-q), same q."""
    q, probs = 1.5, th.full((1, 3), 1.0 / 3.0, dtype=th.float64)
    tsallis_form = (probs * ((1.0 / probs) ** (1.0 - q) - 1.0) / (1.0 - q)).sum().item()
    assert tsallis_categorical(probs.log(), q).item() == pytest.approx(tsallis_form)
    assert tsallis_form == pytest.approx(0.845299, abs=1e-6)


def test_sparsemax_is_the_q2_optimum_at_r_over_2_alpha():
    """max_pi pi.r + alpha (1 - sum pi^2) is sparsemax(r / (2 alpha)): checked against a fine grid on 3 arms."""
    r, alpha = np.array([1.0, 0.5, 0.0]), 0.4

    def sparsemax(z):
        z_sorted = np.sort(z)[::-1]
        k = np.arange(1, len(z) + 1)
        support = 1 + k * z_sorted > np.cumsum(z_sorted)
        tau = (np.cumsum(z_sorted)[support][-1] - 1) / k[support][-1]
        return np.maximum(z - tau, 0)

    grid = np.stack(np.meshgrid(np.linspace(0, 1, 401), np.linspace(0, 1, 401)), -1).reshape(-1, 2)
    grid = grid[grid.sum(1) <= 1]
    policies = np.column_stack([grid, 1 - grid.sum(1)])
    objective = policies @ r + alpha * (1 - (policies**2).sum(1))
    best = policies[objective.argmax()]
    assert best == pytest.approx(sparsemax(r / (2 * alpha)), abs=5e-3)
    assert not np.allclose(best, sparsemax(r / alpha), atol=0.05)


def test_knn_entropy_of_a_gaussian_matches_its_closed_form():
    """H(N(0, s^2 I_D)) = D/2 log(2 pi e s^2): at D = 2, s = 0.5, 2.8379 - 2 log 2 = 1.4516."""
    import math

    from sb3_maxent.common.entropies import knn_entropy

    generator = th.Generator().manual_seed(0)
    samples = 0.5 * th.randn(4, 2000, 2, generator=generator, dtype=th.float64)
    expected = 0.5 * 2 * math.log(2 * math.pi * math.e * 0.25)
    estimate = knn_entropy(samples)
    assert estimate.shape == (4,)
    assert abs(float(estimate.mean()) - expected) < 0.05
    with pytest.raises(ValueError, match="1 <= k < N"):
        knn_entropy(samples[:, :1])
