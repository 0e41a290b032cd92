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


def test_maxent_sac_is_a_sac_with_sacs_attributes(tmp_path):
    """SB3's test_save_load_pytorch_var, and the attributes code written for SAC reads."""
    from stable_baselines3 import SAC

    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", seed=0, **SMALL)
    assert isinstance(model, SAC)
    assert model.log_ent_coef.shape == (1,) and model.log_ent_coef.requires_grad
    assert isinstance(model.ent_coef_optimizer, th.optim.Adam)
    assert model.target_entropy == -1.0 and model.target_entropy_spec == "auto"  # SAC's float; the argument kept
    model.learn(60)
    log_ent_coef_before = model.log_ent_coef.detach().clone()
    model.save(tmp_path / "model.zip")
    loaded = MaxEntSAC.load(tmp_path / "model.zip")
    assert th.allclose(log_ent_coef_before, loaded.log_ent_coef)  # SB3's test_save_load_pytorch_var
    constant = MaxEntSAC("MlpPolicy", "Pendulum-v1", ent_coef=0.1, **SMALL)
    assert constant.log_ent_coef is None and constant.ent_coef_optimizer is None
    assert th.allclose(constant.ent_coef_tensor, th.tensor([0.1]))
    annealed = MaxEntSAC("MlpPolicy", "Pendulum-v1", target_entropy="lin_-1_-3", **SMALL)
    annealed._current_progress_remaining = 0.5
    assert annealed.target_entropy == pytest.approx(-2.0) and annealed.target_entropy_spec == "lin_-1_-3"


def test_sb3_sac_and_maxent_sac_read_each_others_files(tmp_path):
    import gymnasium as gym
    from stable_baselines3 import SAC

    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", seed=0, **SMALL)
    model.learn(60)
    model.save(tmp_path / "maxent.zip")
    sac = SAC.load(tmp_path / "maxent.zip", env=gym.make("Pendulum-v1"))
    assert th.equal(sac.log_ent_coef.detach(), model.log_ent_coef.detach()) and sac.target_entropy == -1.0
    # a copy: SB3's SAC writes use_sde into the policy_kwargs it is given
    sac = SAC("MlpPolicy", "Pendulum-v1", target_entropy=-2.5, seed=0, **{**SMALL, "policy_kwargs": dict(net_arch=[8])})
    sac.save(tmp_path / "sac.zip")
    back = MaxEntSAC.load(tmp_path / "sac.zip")
    assert back.target_entropy == -2.5
    for key, value in sac.policy.state_dict().items():
        assert th.equal(value, back.policy.state_dict()[key]), key


def test_rl_zoo3_parallel_train_callback_trains_a_maxent_sac():
    from rl_zoo3.callbacks import ParallelTrainCallback

    import sb3_maxent.zoo  # noqa: F401 (the zoo adds the refusal of models that are not SAC to learn's checks)

    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", train_freq=(1, "episode"), seed=0, **{**SMALL, "buffer_size": 2000})
    before = {key: value.clone() for key, value in model.policy.state_dict().items()}
    callback = ParallelTrainCallback(gradient_steps=10, sleep_time=0.001)
    model.learn(800, callback=callback)
    assert callback._model._n_updates > 0
    assert any(not th.equal(value, model.policy.state_dict()[key]) for key, value in before.items())
    # a model that is not SAC is refused with the reason, before anything runs
    with pytest.raises(ValueError, match="entropy='tsallis'"):
        MaxEntSAC("MlpPolicy", "Pendulum-v1", entropy="tsallis", **SMALL).learn(10, callback=ParallelTrainCallback())
    with pytest.raises(ValueError, match="DSPG is not SAC"):
        DSPG("MlpPolicy", "Pendulum-v1", **SMALL).learn(10, callback=[ParallelTrainCallback()])


# --- SB3's own save/load tests on the package's classes (issue 52, item 4) --------------------------------------


@pytest.mark.parametrize("n_envs", [1, 2])
@pytest.mark.parametrize("truncate_last_trajectory", [False, True])
@pytest.mark.parametrize("model_class, env_id", MODELS)
def test_sb3_her_save_load_replay_buffer(model_class, env_id, n_envs, truncate_last_trajectory, tmp_path):
    """SB3's ``test_her.py::test_save_load_replay_buffer``: the attribute is deleted before the load."""
    from copy import deepcopy

    import numpy as np
    from stable_baselines3.common.env_util import make_vec_env

    continuous = model_class not in DISCRETE
    env = make_vec_env(lambda: BitFlippingEnv(n_bits=4, continuous=continuous), n_envs)
    model = model_class(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=2, goal_selection_strategy="future"),
        gradient_steps=n_envs,
        train_freq=4,
        buffer_size=2000,
        learning_starts=50,
        batch_size=16,
        policy_kwargs=dict(net_arch=[16]),
        seed=0,
    )
    model.learn(200)
    old = deepcopy(model.replay_buffer)
    model.save_replay_buffer(tmp_path / "replay_buffer.pkl")
    del model.replay_buffer
    with pytest.raises(AttributeError):
        model.replay_buffer  # noqa: B018
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # SB3: "the last trajectory will be truncated"
        model.load_replay_buffer(tmp_path / "replay_buffer.pkl", truncate_last_traj=truncate_last_trajectory)
    buffer, pos = model.replay_buffer, model.replay_buffer.pos
    for key in ["observation", "desired_goal", "achieved_goal"]:
        assert np.allclose(old.observations[key][:pos], buffer.observations[key][:pos])
        assert np.allclose(old.next_observations[key][:pos], buffer.next_observations[key][:pos])
    assert np.allclose(old.actions[:pos], buffer.actions[:pos])
    assert np.allclose(old.rewards[:pos], buffer.rewards[:pos])
    assert np.allclose(old.dones[: pos - 1], buffer.dones[: pos - 1])
    model.learn(50, reset_num_timesteps=False)  # training goes on from the loaded buffer


def test_a_refused_buffer_leaves_a_deleted_attribute_deleted(tmp_path):
    model = SACD("MlpPolicy", "CartPole-v1", **SMALL)
    (tmp_path / "bad.pkl").write_bytes(b"not a pickle")
    del model.replay_buffer
    with pytest.raises(ModelLoadError):
        model.load_replay_buffer(tmp_path / "bad.pkl")
    assert "replay_buffer" not in model.__dict__


@pytest.mark.parametrize("model_class, env_id", MODELS)
def test_sb3_set_parameters_exact_match_with_a_missing_tensor_raises_runtime_error(model_class, env_id):
    """SB3's ``test_save_load.py::test_save_load``: a missing tensor under ``exact_match=True`` is PyTorch's
    ``RuntimeError`` there; here ``ModelLoadError``, which is one, and the model keeps its parameters."""
    model = model_class("MlpPolicy", env_id, **SMALL)
    params = model.get_parameters()
    before = {name: {k: v.clone() for k, v in state.items() if hasattr(v, "clone")} for name, state in params.items()}
    first = next(key for key in params["policy"] if key.endswith("weight"))
    del params["policy"][first]
    with pytest.raises(RuntimeError):
        model.set_parameters(params, exact_match=True)
    for key, value in model.policy.state_dict().items():
        assert th.equal(value, before["policy"][key])
    assert issubclass(ModelLoadError, RuntimeError)


def _fake_image_env(discrete: bool):
    from stable_baselines3.common.envs import FakeImageEnv

    return FakeImageEnv(screen_height=40, screen_width=40, n_channels=2, discrete=discrete)


@pytest.mark.parametrize("policy_str", ["MlpPolicy", "CnnPolicy"])
@pytest.mark.parametrize("model_class, env_id", [(SACD, "CartPole-v1"), (SQL, "Pendulum-v1")])
def test_sb3_save_load_policy_with_its_actor(model_class, env_id, policy_str, tmp_path):
    """SB3's ``test_save_load.py::test_save_load_policy``, with the actor saved alone (it holds a ``set`` and, for
    ``CnnPolicy``, a ``NatureCNN`` instance), for the two classes whose policies have an actor of their own."""
    import numpy as np

    kwargs = dict(policy_kwargs=dict(net_arch=[16]), learning_rate=1e-3, buffer_size=250, learning_starts=100)
    if policy_str == "MlpPolicy":
        env = env_id
    else:
        kwargs["policy_kwargs"] = dict(features_extractor_kwargs=dict(features_dim=16))
        env = _fake_image_env(discrete=model_class is SACD)
    model = model_class(policy_str, env, train_freq=2, batch_size=16, **kwargs)
    model.learn(128)
    venv = model.get_env()
    venv.reset()
    observations = np.concatenate([venv.step([venv.action_space.sample()])[0] for _ in range(10)], axis=0)
    policy, actor = model.policy, model.policy.actor
    policy.load_state_dict({name: th.rand_like(p) for name, p in policy.state_dict().items()})
    params = policy.state_dict()
    actions, _ = policy.predict(observations, deterministic=True)
    actor_actions, _ = actor.predict(observations, deterministic=True)
    policy.save(tmp_path / "policy.pkl")
    actor.save(tmp_path / "actor.pkl")
    policy_class, actor_class = type(policy), type(actor)
    del policy, actor
    policy = policy_class.load(tmp_path / "policy.pkl")
    actor = actor_class.load(tmp_path / "actor.pkl")
    for key, value in params.items():
        assert th.allclose(value, policy.state_dict()[key])
    assert np.allclose(actions, policy.predict(observations, deterministic=True)[0], 1e-4)
    assert np.allclose(actor_actions, actor.predict(observations, deterministic=True)[0], 1e-4)


class _MyExtractor(th.nn.Module):
    """A user's features extractor class (a subclass of SB3's, defined by the user's code)."""


def test_a_users_features_extractor_class_loads_once_registered(tmp_path):
    from stable_baselines3.common.torch_layers import FlattenExtractor

    from sb3_maxent.common.serialization import add_safe_globals, clear_safe_globals

    class MyExtractor(FlattenExtractor):
        pass

    MyExtractor.__qualname__ = "MyExtractor"
    globals()["MyExtractor"] = MyExtractor  # importable by name, as a user's own class is
    MyExtractor.__module__ = __name__
    model = MaxEntSAC(
        "MlpPolicy",
        "Pendulum-v1",
        policy_kwargs=dict(features_extractor_class=MyExtractor),
        **{k: v for k, v in SMALL.items() if k != "policy_kwargs"},
    )
    model.save(tmp_path / "m.zip")
    with pytest.raises(ModelLoadError, match="add_safe_globals"):
        MaxEntSAC.load(tmp_path / "m.zip")
    add_safe_globals([MyExtractor])
    try:
        loaded = MaxEntSAC.load(tmp_path / "m.zip")
    finally:
        clear_safe_globals()
    assert loaded.policy_kwargs["features_extractor_class"] is MyExtractor
    # or, as in SB3, by replacing the entry
    replaced = MaxEntSAC.load(
        tmp_path / "m.zip", custom_objects={"policy_kwargs": dict(features_extractor_class=MyExtractor)}
    )
    assert isinstance(replaced.actor.features_extractor, MyExtractor)
