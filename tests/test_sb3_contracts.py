"""SB3's contracts, as SB3's own tests check them, on the package's classes (issue 19).

- ``set_parameters`` with bad names raises ``ValueError`` (SB3's ``test_save_load``), and ``ModelLoadError``;
- a saved ``HerReplayBuffer`` loads again, for every class;
- ``policy_kwargs`` given to the constructor and to ``load`` are not reported as different;
- a model trained with n-step returns reloads without SB3's false "n_steps is ignored" warning.
"""

import warnings

import pytest
import torch as th
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.envs import BitFlippingEnv

from sb3_maxent import DSPG, SACD, SQL, MaxEntSAC, SoftDQN
from sb3_maxent.common.serialization import ModelLoadError

th.set_num_threads(1)
SMALL = dict(buffer_size=200, learning_starts=20, batch_size=8, policy_kwargs=dict(net_arch=[8]))
MODELS = [(SACD, "CartPole-v1"), (SoftDQN, "CartPole-v1"), (MaxEntSAC, "Pendulum-v1"), (DSPG, "Pendulum-v1")]
MODELS.append((SQL, "Pendulum-v1"))
DISCRETE = (SACD, SoftDQN)


@pytest.mark.parametrize("model_class, env_id", MODELS)
def test_set_parameters_with_bad_names_raises_value_error(model_class, env_id):
    model = model_class("MlpPolicy", env_id, **SMALL)
    params = model.get_parameters()
    params["not_a_part"] = {}
    for expected in (ValueError, ModelLoadError):
        with pytest.raises(expected):
            model.set_parameters(params, exact_match=True)
    assert issubclass(ModelLoadError, ValueError)


@pytest.mark.parametrize("model_class, env_id", MODELS)
def test_her_replay_buffer_saves_and_loads(model_class, env_id, tmp_path):
    env = BitFlippingEnv(n_bits=4, continuous=model_class not in DISCRETE, max_steps=4)
    model = model_class(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=2, goal_selection_strategy="future"),
        **SMALL,
    )
    model.learn(40)
    size = model.replay_buffer.size()
    model.save_replay_buffer(tmp_path / "her.pkl")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # SB3: "the last trajectory will be truncated"
        model.load_replay_buffer(tmp_path / "her.pkl")
    assert isinstance(model.replay_buffer, HerReplayBuffer) and model.replay_buffer.size() == size
    model.learn(20, reset_num_timesteps=False)  # samples from the reloaded buffer


@pytest.mark.parametrize("model_class, env_id", MODELS)
def test_policy_kwargs_given_to_the_constructor_and_load_match(model_class, env_id, tmp_path):
    policy_kwargs = dict(net_arch=[16])
    model = model_class("MlpPolicy", env_id, policy_kwargs=policy_kwargs, buffer_size=100)
    assert policy_kwargs == dict(net_arch=[16])  # the caller's dict is left as it was
    model.save(tmp_path / "model.zip")
    model_class.load(tmp_path / "model.zip", policy_kwargs=policy_kwargs)  # no "do not equal" error
    with pytest.raises(ValueError, match="policy kwargs"):
        model_class.load(tmp_path / "model.zip", policy_kwargs=dict(net_arch=[32]))  # a real difference


@pytest.mark.parametrize("model_class, env_id", [(SACD, "CartPole-v1"), (MaxEntSAC, "Pendulum-v1")])
def test_an_n_step_model_reloads_without_a_false_warning(model_class, env_id, tmp_path):
    model = model_class("MlpPolicy", env_id, n_steps=3, buffer_size=100)
    model.save(tmp_path / "model.zip")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        loaded = model_class.load(tmp_path / "model.zip")
    assert not [w for w in caught if "is ignored" in str(w.message)], [str(w.message) for w in caught]
    assert loaded.replay_buffer_kwargs["n_steps"] == 3
    # a custom buffer with n_steps > 1 still gets SB3's warning: there n_steps really is ignored
    from stable_baselines3.common.buffers import ReplayBuffer

    with pytest.warns(UserWarning, match="is ignored"):
        model_class("MlpPolicy", env_id, n_steps=3, buffer_size=100, replay_buffer_class=ReplayBuffer)
