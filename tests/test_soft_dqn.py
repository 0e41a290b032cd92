"""SoftDQN: the soft target by hand, the Boltzmann policy, the temperature rules."""

import math

import numpy as np
import pytest
import torch as th
from helpers import small
from stable_baselines3.common.env_util import make_vec_env

from sb3_maxent import SoftDQN
from sb3_maxent.common.losses import huber_td_loss, soft_q_target


def test_soft_q_target_by_hand():
    # Qbar(s') = (1, 3), alpha = 0.5: V = 0.5 log(e^2 + e^6); y = r + gamma V
    next_q = th.tensor([[1.0, 3.0], [1.0, 3.0]])
    target = soft_q_target(th.tensor([[1.0], [1.0]]), th.tensor([[0.0], [1.0]]), 0.9, next_q, 0.5)
    v = 0.5 * math.log(math.exp(2) + math.exp(6))
    assert target.flatten().tolist() == pytest.approx([1.0 + 0.9 * v, 1.0])
    # a small alpha approaches max_a Q (Q-learning); no overflow at Q / alpha = 3e4
    assert soft_q_target(th.zeros(1, 1), th.zeros(1, 1), 1.0, next_q[:1], 1e-4).item() == pytest.approx(3.0)
    with pytest.raises(ValueError):
        soft_q_target(th.zeros(2, 1), th.zeros(2, 1), 0.9, th.zeros(2, 2, 1), 0.5)


def test_huber_td_loss_by_hand():
    current = th.tensor([[0.5], [3.0]], requires_grad=True)
    target = th.tensor([[0.0], [0.0]])
    loss, td = huber_td_loss(current, target)
    # smooth L1: 0.5 * 0.5^2 = 0.125 (|x| < 1); 3 - 0.5 = 2.5 -> mean 1.3125
    assert loss.item() == pytest.approx(1.3125)
    assert td.flatten().tolist() == [0.5, 3.0]
    weighted, _ = huber_td_loss(current, target, th.tensor([[2.0], [0.0]]))
    assert weighted.item() == pytest.approx(0.125)


def test_boltzmann_actions_follow_softmax_of_q():
    model = SoftDQN("MlpPolicy", "CartPole-v1", ent_coef=0.5, seed=0, **small())
    observation = np.zeros(4, dtype=np.float32)
    with th.no_grad():
        q_values = model.q_net(model.policy.obs_to_tensor(observation)[0])[0]
    expected = th.softmax(q_values / 0.5, dim=0).numpy()
    th.manual_seed(0)
    actions = np.array([model.predict(observation, deterministic=False)[0] for _ in range(4000)])
    assert np.mean(actions == 1) == pytest.approx(expected[1], abs=0.03)
    assert model.predict(observation, deterministic=True)[0] == int(q_values.argmax())


def test_policy_temperature_follows_the_annealing():
    model = SoftDQN("MlpPolicy", "CartPole-v1", ent_coef="lin_1_0.1_0.5", train_freq=1, seed=0, **small())
    assert model.policy.temperature == pytest.approx(1.0)
    model.learn(200)
    assert model.policy.temperature == pytest.approx(0.1)
    assert model.logger.name_to_value["train/ent_coef"] == pytest.approx(0.1)


@pytest.mark.parametrize("ent_coef, message", [("auto", "does not learn its temperature"), (0.0, "temperature > 0")])
def test_refused_temperatures(ent_coef, message):
    with pytest.raises(ValueError, match=message):
        SoftDQN("MlpPolicy", "CartPole-v1", ent_coef=ent_coef)


def test_policy_saved_alone_keeps_its_temperature(tmp_path):
    """alpha is part of the policy's state: a policy saved alone samples at the temperature it was trained with."""
    model = SoftDQN("MlpPolicy", "CartPole-v1", ent_coef=0.05, seed=0, **small())
    model.learn(60)
    assert model.policy.temperature == pytest.approx(0.05)
    with th.no_grad():  # Q(s, .) = (0, 0.1) everywhere: softmax at alpha 0.05 gives P(1) = 0.881, at alpha 1 0.525
        last = model.q_net.q_net[-1]
        last.weight.zero_()
        last.bias.copy_(th.tensor([0.0, 0.1]))
    observation = np.zeros(4, dtype=np.float32)

    def frequency(policy):
        th.manual_seed(0)
        return np.mean([policy.predict(observation, deterministic=False)[0] == 1 for _ in range(2000)])

    before = frequency(model.policy)
    assert before == pytest.approx(1 / (1 + math.exp(-2.0)), abs=0.03)
    model.policy.save(tmp_path / "policy.pth")
    loaded = type(model.policy).load(tmp_path / "policy.pth")
    assert loaded.temperature == pytest.approx(0.05)
    assert frequency(loaded) == pytest.approx(before, abs=0.03)
    # and a whole model round trip keeps it too
    model.save(tmp_path / "model.zip")
    assert SoftDQN.load(tmp_path / "model.zip").policy.temperature == pytest.approx(0.05)


def test_files_saved_before_alpha_was_a_buffer_load_with_a_warning(tmp_path):
    """A policy or model saved before the temperature was part of the policy's state has no "alpha": it loads with
    a UserWarning naming the missing buffer and the alpha used (a policy alone: 1.0; a model: its ent_coef's)."""
    import io
    import warnings
    import zipfile

    model = SoftDQN("MlpPolicy", "CartPole-v1", ent_coef=0.05, seed=0, **small())
    model.policy.save(tmp_path / "policy.pth")
    saved = th.load(tmp_path / "policy.pth", weights_only=False)
    del saved["state_dict"]["alpha"]
    th.save(saved, tmp_path / "old_policy.pth")
    model.save(tmp_path / "model.zip")
    with zipfile.ZipFile(tmp_path / "model.zip") as archive, zipfile.ZipFile(tmp_path / "old_model.zip", "w") as old:
        for name in archive.namelist():
            content = archive.read(name)
            if name == "policy.pth":
                state = th.load(io.BytesIO(content), weights_only=True)
                del state["alpha"]
                buffer = io.BytesIO()
                th.save(state, buffer)
                content = buffer.getvalue()
            old.writestr(name, content)

    policy_class = type(model.policy)
    with pytest.warns(UserWarning, match=r"no 'alpha' buffer .*alpha = 1 is used"):
        policy = policy_class.load(tmp_path / "old_policy.pth")
    assert policy.temperature == 1.0
    with pytest.warns(UserWarning, match=r"no 'alpha' buffer .*alpha = 0.05 is used"):
        loaded = SoftDQN.load(tmp_path / "old_model.zip")
    assert loaded.policy.temperature == pytest.approx(0.05)
    with warnings.catch_warnings():  # files with the buffer load without a word
        warnings.filterwarnings("error", message=".*'alpha' buffer")
        policy_class.load(tmp_path / "policy.pth")
        SoftDQN.load(tmp_path / "model.zip")


@pytest.mark.parametrize("n_envs", [1, 2])
def test_soft_dqn_updates_its_target_every_n_env_steps_as_dqn(n_envs, monkeypatch):
    """SB3's DQN convention: target_update_interval counts env steps (``_on_step`` calls times n_envs)."""
    env = make_vec_env("CartPole-v1", n_envs=n_envs)
    model = SoftDQN("MlpPolicy", env, tau=1.0, target_update_interval=10, train_freq=4, gradient_steps=1, **small())
    calls = []
    original = model._polyak_update_targets
    monkeypatch.setattr(model, "_polyak_update_targets", lambda: (calls.append(model.num_timesteps), original()))
    model.learn(60)
    assert calls == list(range(10, 61, 10))
