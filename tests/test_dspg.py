"""DSPG: the soft policy gradient loss by hand and in expectation, the target policy, clipping, refusals."""

import math

import numpy as np
import pytest
import torch as th
from helpers import small

from sb3_maxent import DSPG
from sb3_maxent.common.losses import leave_one_out_baseline, soft_policy_gradient_loss


def test_soft_policy_gradient_loss_by_hand():
    # M = 1 sample, B = 2 states, N = 2 critics, alpha = 0.5
    log_prob = th.tensor([[-1.0, -2.0]], requires_grad=True)
    q_values = th.tensor([[[3.0, 2.0], [1.0, 5.0]]])
    # min Q = [2, 1]; weights = min Q - alpha log pi - alpha = [2 + 0.5 - 0.5, 1 + 1 - 0.5] = [2, 1.5]
    # L = -mean(w * log pi) = -mean([-2, -3]) = 2.5; dL/dlog pi = -w / 2 = [-1, -0.75]
    loss = soft_policy_gradient_loss(log_prob, q_values, 0.5)
    assert loss.item() == pytest.approx(2.5)
    loss.backward()
    assert th.allclose(log_prob.grad, th.tensor([[-1.0, -0.75]]))


def test_summed_objective_and_baseline_by_hand():
    # the case above: weights [2, 1.5]; summed L = -(2 * -1 + 1.5 * -2) = 5, dL/dlog pi = -w = [-2, -1.5]
    log_prob = th.tensor([[-1.0, -2.0]], requires_grad=True)
    q_values = th.tensor([[[3.0, 2.0], [1.0, 5.0]]])
    loss = soft_policy_gradient_loss(log_prob, q_values, 0.5, reduction="sum")
    assert loss.item() == pytest.approx(5.0)
    loss.backward()
    assert th.allclose(log_prob.grad, th.tensor([[-2.0, -1.5]]))
    # M = 2 samples of one state, alpha = 0: weights min Q = [4, 2]; each less the other's: [4 - 2, 2 - 4] = [2, -2]
    log_prob = th.tensor([[-1.0], [-3.0]], requires_grad=True)
    q_values = th.tensor([[[4.0]], [[2.0]]])
    loss = soft_policy_gradient_loss(log_prob, q_values, 0.0, baseline=True)
    assert loss.item() == pytest.approx(-(2.0 * -1.0 + -2.0 * -3.0) / 2)  # -mean([-2, 6]) = -2
    loss.backward()
    assert th.allclose(log_prob.grad, th.tensor([[-1.0], [1.0]]))
    with pytest.raises(ValueError, match="reduction"):
        soft_policy_gradient_loss(log_prob, q_values, 0.0, reduction="max")


def test_leave_one_out_baseline_by_hand():
    # M = 3 samples of B = 2 states. State 0: weights [4, 2, 0]; the others' means [1, 2, 3] -> [3, 0, -3].
    # State 1: [1, 1, 4]; the others' means [2.5, 2.5, 1] -> [-1.5, -1.5, 3].
    weights = th.tensor([[4.0, 1.0], [2.0, 1.0], [0.0, 4.0]])
    assert th.allclose(leave_one_out_baseline(weights), th.tensor([[3.0, -1.5], [0.0, -1.5], [-3.0, 3.0]]))
    # M = 2: each weight less the other one
    assert th.equal(leave_one_out_baseline(th.tensor([[5.0], [2.0]])), th.tensor([[3.0], [-3.0]]))
    with pytest.raises(ValueError, match="M >= 2"):
        leave_one_out_baseline(th.ones(1, 4))
    with pytest.raises(ValueError, match="expected \\(M, B\\)"):
        leave_one_out_baseline(th.ones(3))


def test_the_baseline_keeps_the_expected_gradient():
    """A Gaussian bandit: pi = N(mu, sigma^2), Q(a) = -(a - 1)^2, M = 2 samples for each of 200k states (one batch).
    The baseline must change the gradient's variance, not its expectation: averaged over the states, the gradient
    with ``baseline=True`` over the gradient without is 1 (to 5%) for mu and for log sigma. (A baseline that
    includes the sample's own weight gives (M - 1) / M = 0.5 here.)"""
    th.manual_seed(0)
    mu = th.tensor(0.0, requires_grad=True)
    log_sigma = th.tensor(0.0, requires_grad=True)
    n_samples, n_states, alpha = 2, 200_000, 0.5
    distribution = th.distributions.Normal(mu, log_sigma.exp())
    actions = distribution.sample((n_samples, n_states))  # no gradient through the actions
    log_prob = distribution.log_prob(actions)  # (M, B)
    q_values = (-((actions - 1.0) ** 2)).unsqueeze(-1)  # (M, B, 1)
    gradients = {}
    for baseline in (False, True):
        loss = soft_policy_gradient_loss(log_prob, q_values, alpha, baseline=baseline)
        gradients[baseline] = th.stack(th.autograd.grad(loss, (mu, log_sigma), retain_graph=True))
    ratio = gradients[True] / gradients[False]
    assert ratio.tolist() == pytest.approx([1.0, 1.0], abs=0.05)
    # and both are minus the objective's gradient: dJ/dmu = -2 (mu - 1) = 2, dJ/dlog sigma = -2 sigma^2 + alpha
    assert (-gradients[False]).tolist() == pytest.approx([2.0, -1.5], abs=0.05)


def test_dspg_clips_the_summed_objective_like_the_authors():
    """The authors clip the gradient of the objective summed over M*B samples: M*B times the mean's norm."""
    grad_norms = {}
    for clip_objective in ("sum", "mean"):
        model = DSPG("MlpPolicy", "Pendulum-v1", seed=0, n_action_samples=4, clip_objective=clip_objective, **small())
        model.learn(model.learning_starts + 1)
        grad_norms[clip_objective] = model.logger.name_to_value["train/grad_norm"]
    # one gradient step from the same seed and data: the norms before clipping differ by M * B = 4 * 16
    assert grad_norms["sum"] == pytest.approx(64 * grad_norms["mean"], rel=1e-3)
    assert DSPG("MlpPolicy", "Pendulum-v1", **small()).clip_objective == "sum"


def test_soft_policy_gradient_is_the_gradient_of_the_objective():
    """For pi = N(mu, sigma^2) and Q(a) = -a^2: J = -(mu^2 + sigma^2) + alpha (log sigma + log(2 pi e) / 2),
    so dJ/dmu = -2 mu and dJ/dlog sigma = -2 sigma^2 + alpha. Minus the loss's gradient over 400k samples
    matches to 2% of the gradient's scale."""
    th.manual_seed(0)
    mu = th.tensor(0.7, requires_grad=True)
    log_sigma = th.tensor(math.log(0.5), requires_grad=True)
    alpha, n = 0.3, 400_000
    distribution = th.distributions.Normal(mu, log_sigma.exp())
    actions = distribution.sample((n,))  # no gradient through the actions
    log_prob = distribution.log_prob(actions).reshape(n, 1)  # (M, B) with B = 1
    q_values = (-(actions**2)).reshape(n, 1, 1)
    soft_policy_gradient_loss(log_prob, q_values, alpha).backward()
    sigma = 0.5
    assert -mu.grad.item() == pytest.approx(-2 * 0.7, abs=0.02 * 1.4)
    assert -log_sigma.grad.item() == pytest.approx(-2 * sigma**2 + alpha, abs=0.02 * 1.4)


def test_soft_policy_gradient_loss_checks_shapes():
    with pytest.raises(ValueError, match="must be"):
        soft_policy_gradient_loss(th.zeros(3), th.zeros(3, 1, 2), 0.1)
    with pytest.raises(ValueError, match="must be"):
        soft_policy_gradient_loss(th.zeros(2, 3), th.zeros(3, 2, 1), 0.1)


def test_dspg_trains_target_policy_and_clips():
    model = DSPG("MlpPolicy", "Pendulum-v1", seed=0, max_grad_norm=1e-3, n_action_samples=4, **small())
    initial = {key: value.clone() for key, value in model.actor_target.state_dict().items()}
    assert all(th.equal(value, model.actor.state_dict()[key]) for key, value in initial.items())
    model.learn(200)
    target, actor = model.actor_target.state_dict(), model.actor.state_dict()
    moved = [key for key in initial if not th.equal(initial[key], target[key])]
    assert moved, "the target policy was never updated"
    assert any(not th.equal(target[key], actor[key]) for key in target), "the target policy is a copy, not an average"
    logs = model.logger.name_to_value
    assert np.isfinite(logs["train/actor_loss"]) and np.isfinite(logs["train/critic_loss"])
    assert logs["train/grad_norm"] > 1e-3  # the norm before clipping is logged
    # the gradient the last actor step applied (still in .grad) was clipped to max_grad_norm
    grads = [param.grad for param in model.actor.parameters() if param.grad is not None]
    assert grads and th.linalg.vector_norm(th.stack([th.linalg.vector_norm(g) for g in grads])) <= 1e-3 * 1.0001
    replay_data = model.replay_buffer.sample(16)
    actions, log_prob = model._sampled_log_prob(model.actor, replay_data.observations)
    assert actions.shape == (64, 1) and log_prob.shape == (4, 16) and not actions.requires_grad


def test_dspg_save_load_keeps_the_target_policy(tmp_path):
    model = DSPG("MlpPolicy", "Pendulum-v1", seed=1, n_action_samples=2, **small())
    model.learn(120)
    model.save(tmp_path / "dspg.zip")
    loaded = DSPG.load(tmp_path / "dspg.zip")
    assert loaded.n_action_samples == 2 and loaded.max_grad_norm == 3.0
    for key, value in model.actor_target.state_dict().items():
        assert th.equal(value, loaded.actor_target.state_dict()[key]), key
    obs = np.zeros((1, 3), dtype=np.float32)
    assert np.allclose(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


def test_dspg_stores_n_action_samples_under_its_own_name_and_reads_older_files(tmp_path):
    model = DSPG("MlpPolicy", "Pendulum-v1", seed=1, n_action_samples=3, **small())
    assert model.n_action_samples == 3 and model.n_entropy_samples == 1  # MaxEntSAC's own knob is not used
    model.save(tmp_path / "new.zip")
    assert DSPG.load(tmp_path / "new.zip").n_action_samples == 3
    # a file written before 0.1.0 held the samples per state as n_entropy_samples and no n_action_samples
    del model.n_action_samples
    model.n_entropy_samples = 3
    model.save(tmp_path / "old.zip")
    loaded = DSPG.load(tmp_path / "old.zip")
    assert (loaded.n_action_samples, loaded.n_entropy_samples) == (3, 1)
    loaded.set_env(model.get_env())
    loaded.learn(120)  # the shapes of the sampled actions follow n_action_samples


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(entropy="tsallis"), "entropy='tsallis'"),
        (dict(n_policies=2), "n_policies=2"),
        (dict(use_sde=True), "use_sde=True"),
        (dict(exploration="oac"), "exploration='oac'"),
        (dict(max_grad_norm=0.0), "max_grad_norm"),
        (dict(n_action_samples=0), "n_action_samples"),
        (dict(n_action_samples=1, baseline=True), "baseline=True needs n_action_samples >= 2"),
        (dict(n_entropy_samples=4), "n_action_samples"),
        (dict(clip_objective="max"), "clip_objective"),
    ],
)
def test_dspg_refuses_what_it_does_not_support(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DSPG("MlpPolicy", "Pendulum-v1", **kwargs)


def test_dspg_refuses_discrete_actions():
    with pytest.raises(ValueError, match="Box"):
        DSPG("MlpPolicy", "CartPole-v1")


def test_dspg_vectorized_envs_seeding_and_progress_bar():
    from stable_baselines3.common.env_util import make_vec_env

    def run(seed):
        env = make_vec_env("Pendulum-v1", n_envs=2, seed=seed)
        model = DSPG("MlpPolicy", env, seed=seed, n_action_samples=2, **small())
        model.learn(100, progress_bar=True)
        return model, env

    first, env = run(4)
    second, _ = run(4)
    assert first.num_timesteps >= 100 and first._n_updates > 0
    for key, value in first.policy.state_dict().items():
        assert th.equal(value, second.policy.state_dict()[key]), key
    actions, _ = first.predict(env.reset(), deterministic=True)
    assert actions.shape == (2, 1)


def test_dspg_refuses_a_policy_without_target_policy():
    from sb3_maxent.maxent_sac.policies import MaxEntSACPolicy

    with pytest.raises(ValueError, match="DSPGPolicy"):
        DSPG(MaxEntSACPolicy, "Pendulum-v1")


@pytest.mark.parametrize("baseline, choices", [(True, {2, 4, 10}), (False, {1, 4, 10})])
def test_the_tuners_dspg_space_has_no_single_sample_with_the_baseline(baseline, choices):
    """``sb3-maxent tune`` records the tuned entry in the study (``base_hyperparams``); with ``baseline: true`` the
    DSPG sampler never draws n_action_samples = 1, which DSPG refuses (it drew it in about a third of the trials)."""
    import json

    import optuna

    from sb3_maxent.zoo.samplers import sample_dspg_params

    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0), direction="maximize")
    study.set_user_attr("base_hyperparams", json.dumps({"baseline": baseline, "n_timesteps": 1000}))
    drawn = set()
    for _ in range(30):
        trial = study.ask()
        drawn.add(sample_dspg_params(trial, 1, 1, {})["n_action_samples"])
        study.tell(trial, 0.0)
    assert drawn == choices
