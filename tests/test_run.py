"""Short runs of every model with each policy type, temperature mode and loop option (SB3's test_run.py)."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from helpers import small
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import FakeImageEnv, SimpleMultiObsEnv

from sb3_maxent import DSPG, SACD, SQL, EREReplayBuffer, MaxEntSAC, SoftDQN

# The package's algorithms for discrete action spaces (the policy and temperature tests below).
MODEL_LIST = [SACD, SoftDQN]
# Every zoo key's algorithm with a small env of its action space (the loop, env and callback tests below);
# sac_ere is MaxEntSAC with ERE replay.
ALL_MODELS = [
    pytest.param(SACD, "CartPole-v1", {}, id="sacd"),
    pytest.param(SoftDQN, "CartPole-v1", {}, id="soft_dqn"),
    pytest.param(MaxEntSAC, "Pendulum-v1", {}, id="maxent_sac"),
    pytest.param(MaxEntSAC, "Pendulum-v1", dict(replay_buffer_class=EREReplayBuffer), id="sac_ere"),
    pytest.param(DSPG, "Pendulum-v1", {}, id="dspg"),
    pytest.param(SQL, "Pendulum-v1", {}, id="sql"),
]
LEARNED_TEMPERATURE = [SACD]  # SoftDQN refuses ent_coef="auto" (tests/test_soft_dqn.py)


TEMPERATURE_MODES = [
    (0.1, 0.1, 0.1),
    ("0.05", 0.05, 0.05),
    ("auto", 0.5, 1.5),
    ("auto_0.1", 0.05, 0.15),
    ("lin_0.5_0.005", 0.005, 0.5),
    ("exp_0.5_0.005_0.5", 0.005, 0.5),
]


@pytest.mark.parametrize(
    "model_class, ent_coef, low, high",
    [
        (model_class, *mode)
        for model_class in MODEL_LIST
        for mode in TEMPERATURE_MODES
        if model_class in LEARNED_TEMPERATURE or not str(mode[0]).startswith("auto")
    ],
)
def test_temperature_modes(model_class, ent_coef, low, high):
    model = model_class("MlpPolicy", "CartPole-v1", ent_coef=ent_coef, seed=0, **small(buffer_size=250))
    model.learn(200)
    # train() runs last in each iteration of learn(), so its values are still in the logger
    values = model.logger.name_to_value
    assert low - 1e-6 <= values["train/ent_coef"] <= high + 1e-6
    assert {"train/ent_coef", "train/entropy", "train/n_updates"} <= set(values)
    # a target entropy is logged only where alpha can be learned (SoftDQN's never is)
    assert ("train/target_entropy" in values) == model_class.LEARNABLE_TEMPERATURE
    assert ("train/ent_coef_loss" in values) == str(ent_coef).startswith("auto")
    assert 0.0 <= values["train/entropy"] <= math.log(2) + 1e-6


@pytest.mark.parametrize("model_class", MODEL_LIST)
def test_annealed_alpha_reaches_end_value(model_class):
    model = model_class("MlpPolicy", "CartPole-v1", ent_coef="lin_0.5_0.1_0.5", seed=0, **small(buffer_size=250))
    model.learn(400)
    assert model.temperature.value(model._current_progress_remaining).item() == pytest.approx(0.1)
    assert model.logger.name_to_value["train/ent_coef"] == pytest.approx(0.1)


@pytest.mark.parametrize("model_class", MODEL_LIST)
@pytest.mark.parametrize(
    "policy, env_fn, policy_kwargs",
    [
        ("MlpPolicy", lambda: gym.make("CartPole-v1"), dict(net_arch=[16])),
        (
            "CnnPolicy",
            lambda: FakeImageEnv(screen_height=40, screen_width=40, n_channels=1, discrete=True),
            dict(net_arch=[16], features_extractor_kwargs=dict(features_dim=32)),
        ),
        (
            "MultiInputPolicy",
            lambda: SimpleMultiObsEnv(random_start=True, discrete_actions=True),
            dict(net_arch=[16], features_extractor_kwargs=dict(cnn_output_dim=16)),
        ),
    ],
)
def test_policies(model_class, policy, env_fn, policy_kwargs):
    model = model_class(policy, env_fn(), **small(buffer_size=250, policy_kwargs=policy_kwargs))
    model.learn(120)
    obs, _ = env_fn().reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert model.action_space.contains(int(action))


@pytest.mark.parametrize("model_class, env_id, extra", ALL_MODELS)
@pytest.mark.parametrize(
    "options",
    [
        dict(train_freq=(1, "episode"), gradient_steps=-1),
        dict(train_freq=4, gradient_steps=2),
        dict(n_steps=3),
        dict(optimize_memory_usage=True, replay_buffer_kwargs=dict(handle_timeout_termination=False)),
    ],
)
def test_loop_options(model_class, env_id, extra, options):
    if extra and ("n_steps" in options or "replay_buffer_kwargs" in options):
        pytest.skip("ERE replay refuses n_steps and takes its own buffer kwargs (tests/test_buffers.py)")
    model = model_class("MlpPolicy", env_id, **small(buffer_size=250, **extra, **options))
    model.learn(200)
    assert model._n_updates > 0


@pytest.mark.parametrize("model_class, env_id, extra", ALL_MODELS)
def test_vectorized_envs(model_class, env_id, extra):
    env = make_vec_env(env_id, n_envs=4, seed=0)
    model = model_class("MlpPolicy", env, **small(buffer_size=250), **extra)
    model.learn(200)
    assert model.num_timesteps >= 200
    assert model.replay_buffer.size() * 4 >= 200
    actions, _ = model.predict(env.reset(), deterministic=True)
    assert actions.shape == (4, *model.action_space.shape)


@pytest.mark.parametrize("model_class, env_id, extra", ALL_MODELS)
def test_timeouts_are_truncations(model_class, env_id, extra):
    # a 5-step time limit, no termination: stored dones stay 1 but sampled dones (termination only) are 0
    env = gym.wrappers.TimeLimit(gym.make(env_id).unwrapped, max_episode_steps=5)
    model = model_class("MlpPolicy", env, **small(buffer_size=250, learning_starts=1000), **extra)
    model.learn(60)
    buffer = model.replay_buffer
    truncated = (buffer.timeouts[: buffer.pos] == 1).flatten()
    assert truncated.any()
    assert (buffer.dones[: buffer.pos].flatten()[truncated] == 1).all()
    assert (buffer.sample(64).dones.flatten() <= 1).all()
    sampled = buffer._get_samples(np.flatnonzero(truncated))
    assert (sampled.dones == 0).all()


@pytest.mark.parametrize("model_class", MODEL_LIST)
@pytest.mark.parametrize(
    "action_space, message",
    [
        (spaces.Box(-1, 1, (2,)), "MaxEntSAC"),
        (spaces.MultiDiscrete([2, 3]), "MultiDiscrete"),
        (spaces.MultiBinary(3), "Discrete action space"),
    ],
)
def test_unsupported_action_spaces(model_class, action_space, message):
    class Env(gym.Env):
        observation_space = spaces.Box(-1, 1, (3,))

        def __init__(self):
            self.action_space = action_space

        def reset(self, *, seed=None, options=None):
            return np.zeros(3, dtype=np.float32), {}

        def step(self, action):
            return np.zeros(3, dtype=np.float32), 0.0, True, False, {}

    with pytest.raises(ValueError, match=message):
        model_class("MlpPolicy", Env())


@pytest.mark.parametrize(
    "model_class, kwargs, message",
    [
        *[
            (model_class, kwargs, message)
            for model_class in MODEL_LIST
            for kwargs, message in [
                (dict(ent_coef="lin_0.5"), "lin_<start>_<end>"),
                (dict(ent_coef=-1.0), "negative"),
                (dict(target_update_interval=0), "target_update_interval"),
            ]
        ],
        (SACD, dict(ent_coef="auto_zero"), "auto_<initial value>"),
        (SACD, dict(target_entropy="high"), "target_entropy"),
        (SACD, dict(target_entropy_ratio=1.5), r"\[0, 1\]"),
    ],
)
def test_bad_arguments(model_class, kwargs, message):
    with pytest.raises(ValueError, match=message):
        model_class("MlpPolicy", "CartPole-v1", **kwargs)


@pytest.mark.parametrize("model_class, env_id, extra", ALL_MODELS)
def test_callbacks_progress_bar_and_tensorboard(model_class, env_id, extra, tmp_path):
    from stable_baselines3.common.callbacks import CheckpointCallback

    model = model_class("MlpPolicy", env_id, tensorboard_log=str(tmp_path), **small(buffer_size=250), **extra)
    model.learn(120, callback=CheckpointCallback(60, str(tmp_path / "ckpt")), progress_bar=True)
    assert len(list((tmp_path / "ckpt").glob("*.zip"))) == 2
    events = list(tmp_path.glob(f"{model_class.__name__}_1/events.out.tfevents.*"))
    assert events and events[0].stat().st_size > 0
