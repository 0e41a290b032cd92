"""MaxEntSAC: the same updates as SB3's SAC, the shared temperature modes, spaces, policies."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import FakeImageEnv, SimpleMultiObsEnv

from sb3_maxent import DSPG, SQL, MaxEntSAC

SMALL = dict(buffer_size=500, learning_starts=100, batch_size=32, policy_kwargs=dict(net_arch=[32]))


FAST_PATHS = {
    "plain": dict(batched_critics=False, fused_optimizer=False),
    "fused_adam": dict(batched_critics=False),
    "batched_critics": dict(fused_optimizer=False),
    "defaults": {},
}


@pytest.mark.parametrize("fast_paths", sorted(FAST_PATHS))
@pytest.mark.parametrize("ent_coef", ["auto", 0.1])
@pytest.mark.parametrize("n_envs", [1, 2])
def test_same_updates_as_sb3_sac(ent_coef, n_envs, fast_paths):
    """Same seed, same hyperparameters: after 300 gradient steps every parameter agrees to float tolerance, with
    and without the speed paths (batched critics, fused Adam; the frozen critics of the actor loss, the foreach
    target update and the direct collection sampling are always on): the same maths and the same random draws."""
    policy_kwargs = dict(SMALL["policy_kwargs"], **FAST_PATHS[fast_paths])

    def train(algo, **kwargs):
        env = make_vec_env("Pendulum-v1", n_envs=n_envs, seed=3)
        model = algo("MlpPolicy", env, ent_coef=ent_coef, seed=3, **dict(SMALL, **kwargs))
        model.learn(400)
        return model

    sb3, ours = train(SAC), train(MaxEntSAC, policy_kwargs=policy_kwargs)
    assert ours._n_updates == sb3._n_updates > 0
    # SB3's parameters in our layout: the batched critic loads SB3's state dict (qf<i>.<j>.weight keys)
    expected = MaxEntSAC("MlpPolicy", "Pendulum-v1", **dict(SMALL, policy_kwargs=policy_kwargs)).policy
    expected.load_state_dict(sb3.policy.state_dict())
    for key, value in expected.state_dict().items():
        assert th.allclose(value, ours.policy.state_dict()[key], atol=1e-5), key
    if ent_coef == "auto":
        assert ours.temperature.log_ent_coef.item() == pytest.approx(sb3.log_ent_coef.item(), abs=1e-5)


@pytest.mark.parametrize(
    "ent_coef, low, high",
    [(0.1, 0.1, 0.1), ("auto_0.1", 0.05, 0.15), ("lin_0.5_0.005", 0.005, 0.5), ("exp_0.5_0.005", 0.005, 0.5)],
)
def test_temperature_modes_and_logs(ent_coef, low, high):
    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", ent_coef=ent_coef, target_entropy="lin_-1_-2", seed=0, **SMALL)
    model.learn(200)
    values = model.logger.name_to_value
    assert low - 1e-6 <= values["train/ent_coef"] <= high + 1e-6
    assert -2.0 <= values["train/target_entropy"] <= -1.0
    assert np.isfinite(values["train/entropy"])
    assert ("train/ent_coef_loss" in values) == str(ent_coef).startswith("auto")


def test_default_target_entropy_is_minus_action_dim():
    model = MaxEntSAC("MlpPolicy", "MountainCarContinuous-v0", **SMALL)
    assert model.temperature.target_entropy(1.0) == -1.0


@pytest.mark.parametrize(
    "env_fn, policy, policy_kwargs",
    [
        (
            lambda: FakeImageEnv(screen_height=40, screen_width=40, n_channels=1, discrete=False),
            "CnnPolicy",
            dict(net_arch=[16]),
        ),
        (lambda: SimpleMultiObsEnv(random_start=True, discrete_actions=False), "MultiInputPolicy", dict(net_arch=[16])),
    ],
)
def test_policies(env_fn, policy, policy_kwargs):
    model = MaxEntSAC(policy, env_fn(), **dict(SMALL, buffer_size=200, learning_starts=50, policy_kwargs=policy_kwargs))
    model.learn(80)
    assert model._n_updates > 0


def test_gsde():
    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", use_sde=True, sde_sample_freq=4, **SMALL)
    model.learn(200)
    assert model._n_updates > 0


class _Env(gym.Env):
    observation_space = spaces.Box(-1, 1, (3,))

    def __init__(self, action_space):
        self.action_space = action_space

    def reset(self, *, seed=None, options=None):
        return np.zeros(3, dtype=np.float32), {}

    def step(self, action):
        return np.zeros(3, dtype=np.float32), 0.0, True, False, {}


@pytest.mark.parametrize(
    "action_space, message",
    [
        (spaces.Discrete(3), "SACD"),
        (spaces.Box(-np.inf, np.inf, (2,)), "unbounded"),
        (spaces.MultiDiscrete([2, 2]), "Box action space"),
    ],
)
def test_unsupported_action_spaces(action_space, message):
    with pytest.raises(ValueError, match=message):
        MaxEntSAC("MlpPolicy", _Env(action_space))


def test_callers_policy_kwargs_are_not_modified():
    policy_kwargs = dict(net_arch=[8])
    MaxEntSAC("MlpPolicy", "Pendulum-v1", policy_kwargs=policy_kwargs)
    assert policy_kwargs == dict(net_arch=[8])


class _ShapedActionEnv(gym.Env):
    """Box actions of any shape; step() checks it receives the space's shape (SB3's test_spaces shapes)."""

    observation_space = spaces.Box(-1.0, 1.0, (3,))

    def __init__(self, shape):
        self.action_space = spaces.Box(-1.0, 1.0, shape)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(3, dtype=np.float32), {}

    def step(self, action):
        assert action.shape == self.action_space.shape, action.shape
        return np.zeros(3, dtype=np.float32), float(-np.sum(action**2)), False, False, {}


@pytest.mark.parametrize("shape", [(1,), (2,), (2, 2), (3, 1, 2)])
@pytest.mark.parametrize(
    "algo, kwargs",
    [(MaxEntSAC, {}), (MaxEntSAC, {"exploration": "oac"}), (MaxEntSAC, {"use_sde": True}), (DSPG, {}), (SQL, {})],
)
def test_every_box_shape_collects_and_predicts(algo, kwargs, shape):
    model = algo(
        "MlpPolicy", _ShapedActionEnv(shape), learning_starts=10, buffer_size=100, batch_size=8,
        policy_kwargs=dict(net_arch=[8]), seed=0, **kwargs,
    )  # fmt: skip
    model.learn(30)  # past learning_starts: the direct sampling path collects
    action, _ = model.predict(np.zeros(3, dtype=np.float32))
    assert action.shape == shape
    actions, _ = model.predict(np.zeros((4, 3), dtype=np.float32))
    assert actions.shape == (4, *shape)
