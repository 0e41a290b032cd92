"""SQL: the SVGD kernel and direction, the importance-sampled soft value, the algorithm's surface."""

import math

import numpy as np
import pytest
import torch as th
from helpers import small
from stable_baselines3.common.env_util import make_vec_env

from sb3_maxent import SQL
from sb3_maxent.common.losses import importance_sampled_soft_value
from sb3_maxent.sql import sql as sql_module
from sb3_maxent.sql.sql import svgd_particle_split
from sb3_maxent.sql.svgd import MIN_BANDWIDTH, median_bandwidth, rbf_kernel, svgd_direction


def test_rbf_kernel_by_hand():
    xs = th.tensor([[[0.0, 0.0], [1.0, 0.0]]])  # B=1, Kx=2, D=2
    ys = th.tensor([[[0.0, 1.0]]])  # Ky=1
    kernel, grad = rbf_kernel(xs, ys, bandwidth=2.0)
    # ||x0 - y||^2 = 1, ||x1 - y||^2 = 2: k = exp(-1/2), exp(-1); grad_x k = -2 (x - y) / h k = -(x - y) k
    assert th.allclose(kernel, th.tensor([[[math.exp(-0.5)], [math.exp(-1.0)]]]))
    expected = th.tensor([[[[0.0, 1.0]], [[-1.0, 1.0]]]]) * kernel.unsqueeze(-1)
    assert th.allclose(grad, expected)


def test_rbf_kernel_gradient_matches_finite_differences():
    gen = th.Generator().manual_seed(0)
    xs = th.randn(3, 4, 2, generator=gen, dtype=th.float64)
    ys = th.randn(3, 5, 2, generator=gen, dtype=th.float64)
    h = th.tensor([0.7, 1.3, 2.0], dtype=th.float64).view(3, 1, 1)
    _, grad = rbf_kernel(xs, ys, bandwidth=h)
    eps = 1e-6
    for dim in range(2):
        shift = th.zeros_like(xs)
        shift[..., dim] = eps
        numeric = (rbf_kernel(xs + shift, ys, h)[0] - rbf_kernel(xs - shift, ys, h)[0]) / (2 * eps)
        assert th.allclose(grad[..., dim], numeric, atol=1e-8)


def test_median_bandwidth():
    sq = th.tensor([[[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]])  # median of 6 values (torch takes the lower): 3
    assert median_bandwidth(sq, 3).item() == pytest.approx(3.0 / math.log(3))
    assert median_bandwidth(th.zeros(1, 2, 2), 2).item() == pytest.approx(MIN_BANDWIDTH)  # coinciding particles
    with pytest.raises(ValueError, match="at least 2"):
        median_bandwidth(sq, 1)


def test_svgd_direction_equals_the_double_loop():
    gen = th.Generator().manual_seed(1)
    fixed, score = th.randn(2, 3, 2, generator=gen), th.randn(2, 3, 2, generator=gen)
    updated = th.randn(2, 4, 2, generator=gen)
    direction = svgd_direction(fixed, score, updated, bandwidth=1.5)
    for b in range(2):
        for i in range(4):
            total = th.zeros(2)
            for j in range(3):
                diff = fixed[b, j] - updated[b, i]
                k = th.exp(-diff.pow(2).sum() / 1.5)
                total += k * score[b, j] - 2 * diff / 1.5 * k
            assert th.allclose(direction[b, i], total / 3, atol=1e-6)
    with pytest.raises(ValueError, match="must be"):
        svgd_direction(fixed, score[:, :2], updated)


def test_svgd_moves_particles_to_the_target():
    """Plain SVGD (the direction applied to the particles) turns N(3, 0.5^2) particles into N(0, 1) ones."""
    gen = th.Generator().manual_seed(2)
    particles = 3.0 + 0.5 * th.randn(1, 200, 1, generator=gen, dtype=th.float64)
    for _ in range(500):
        particles = particles + 0.1 * svgd_direction(particles, -particles, particles)  # grad log N(0, 1) = -x
    assert abs(particles.mean().item()) < 0.1
    assert particles.std().item() == pytest.approx(1.0, abs=0.15)


def test_importance_sampled_soft_value():
    # constant Q = c: V = alpha log (2^D exp(c / alpha)) = c + alpha D log 2, exactly, for any samples
    q = th.full((7, 3), 2.0)
    value = importance_sampled_soft_value(q, 0.5, log_proposal=-2 * math.log(2.0))
    assert value.shape == (3, 1)
    assert th.allclose(value, th.full((3, 1), 2.0 + 0.5 * 2 * math.log(2.0)))
    # Q(a) = -a^2 on [-1, 1], alpha = 1: V = log int exp(-a^2) da = log(sqrt(pi) erf(1))
    gen = th.Generator().manual_seed(3)
    actions = th.rand(200_000, 1, generator=gen, dtype=th.float64) * 2 - 1
    value = importance_sampled_soft_value(-(actions**2), 1.0, log_proposal=-math.log(2.0))
    assert value.item() == pytest.approx(math.log(math.sqrt(math.pi) * math.erf(1.0)), abs=2e-3)
    # no overflow for a large Q / alpha
    assert th.isfinite(importance_sampled_soft_value(th.full((4, 2), 1e4), 1e-3, 0.0)).all()


def test_sql_trains_saves_loads_and_predicts(tmp_path):
    env = make_vec_env("Pendulum-v1", n_envs=2, seed=0)
    model = SQL("MlpPolicy", env, seed=0, n_svgd_particles=6, n_value_particles=4, **small())
    before = {key: value.clone() for key, value in model.policy.state_dict().items()}
    model.learn(200, progress_bar=True)
    after = model.policy.state_dict()
    assert any(not th.equal(before[key], after[key]) for key in before if key.startswith("actor."))
    assert any(not th.equal(before[key], after[key]) for key in before if key.startswith("critic."))
    logs = model.logger.name_to_value
    assert np.isfinite(logs["train/critic_loss"]) and np.isfinite(logs["train/actor_loss"])
    assert "train/entropy" not in logs  # the sampler has no density
    observations = np.stack([model.observation_space.sample() for _ in range(5)])
    deterministic, _ = model.predict(observations, deterministic=True)
    assert np.array_equal(deterministic, model.predict(observations, deterministic=True)[0])
    assert not np.array_equal(deterministic, model.predict(observations, deterministic=False)[0])
    assert np.all(np.abs(deterministic) <= 2.0)  # Pendulum's torque bounds
    model.save(tmp_path / "sql.zip")
    loaded = SQL.load(tmp_path / "sql.zip", env=env)
    assert loaded.n_svgd_particles == 6 and loaded.n_value_particles == 4
    assert np.array_equal(deterministic, loaded.predict(observations, deterministic=True)[0])
    loaded.learn(50, reset_num_timesteps=False)


def test_sql_same_seed_same_run():
    def run(seed):
        model = SQL("MlpPolicy", "Pendulum-v1", seed=seed, n_svgd_particles=4, n_value_particles=4, **small())
        model.learn(120)
        return {key: value.clone() for key, value in model.policy.state_dict().items()}

    first, second, other = run(5), run(5), run(6)
    assert all(th.equal(value, second[key]) for key, value in first.items())
    assert any(not th.equal(value, other[key]) for key, value in first.items())


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(ent_coef="auto"), "no density"),
        (dict(ent_coef="auto_0.1"), "no density"),
        (dict(n_svgd_particles=2), "at least 2 fixed"),
        (dict(kernel_update_ratio=0.99), "at least 2 fixed"),
        (dict(kernel_update_ratio=0.05), "0 updated"),
        (dict(n_value_particles=0), "n_value_particles"),
    ],
)
def test_sql_refuses_bad_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SQL("MlpPolicy", "Pendulum-v1", **kwargs)


def test_kernel_update_ratio_is_the_fraction_updated():
    """The authors' meaning (softqlearning, algorithms/sql.py): int(K * ratio) particles move, the rest are fixed."""
    assert svgd_particle_split(16, 0.5) == (8, 8)
    assert svgd_particle_split(16, 0.25) == (12, 4)
    assert svgd_particle_split(10, 0.75) == (3, 7)
    model = SQL("MlpPolicy", "Pendulum-v1", n_svgd_particles=16, kernel_update_ratio=0.25, **small())
    seen = {}
    original = sql_module.svgd_direction

    def spy(fixed, grad_log_p, updated):
        seen["fixed"], seen["updated"] = fixed.shape[1], updated.shape[1]
        return original(fixed, grad_log_p, updated)

    sql_module.svgd_direction = spy
    try:
        model.learn(model.learning_starts + 2)
    finally:
        sql_module.svgd_direction = original
    assert seen == {"fixed": 12, "updated": 4}


def test_sql_refuses_discrete_actions():
    with pytest.raises(ValueError, match="Box"):
        SQL("MlpPolicy", "CartPole-v1")


def test_sql_annealed_temperature():
    model = SQL("MlpPolicy", "Pendulum-v1", ent_coef="lin_0.5_0.1", n_svgd_particles=4, n_value_particles=4, **small())
    model.learn(150)
    assert 0.1 <= model.logger.name_to_value["train/ent_coef"] <= 0.5
