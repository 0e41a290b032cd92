"""Save -> load round trips (SB3's test_save_load.py): parameters, actions, temperature, replay buffer."""

import numpy as np
import pytest
import torch as th
from helpers import ALGORITHMS, small
from stable_baselines3.common.env_util import make_vec_env

from sb3_maxent import DSPG, SACD, MaxEntSAC

LEARNED_TEMPERATURE = (SACD, MaxEntSAC, DSPG)


def _params(model):
    return {k: v.clone() for k, v in model.policy.state_dict().items()}


@pytest.mark.parametrize(
    "model_class, env_id, ent_coef",
    [
        (model_class, env_id, ent_coef)
        for model_class, env_id in ALGORITHMS
        for ent_coef in ["auto_0.3", 0.2, "lin_0.5_0.05"]
        if model_class in LEARNED_TEMPERATURE or ent_coef != "auto_0.3"
    ],
)
def test_save_load(model_class, env_id, ent_coef, tmp_path):
    env = make_vec_env(env_id, n_envs=2, seed=0)
    model = model_class("MlpPolicy", env, ent_coef=ent_coef, seed=0, **small())
    model.learn(300)
    observations = np.stack([env.observation_space.sample() for _ in range(20)])
    actions, _ = model.predict(observations, deterministic=True)
    params = _params(model)
    alpha = model.temperature.value(model._current_progress_remaining).item()
    model.save(tmp_path / "model.zip")

    loaded = model_class.load(tmp_path / "model.zip", env=env)
    for key, value in _params(loaded).items():
        assert th.equal(value, params[key]), key
    assert np.array_equal(loaded.predict(observations, deterministic=True)[0], actions)
    assert loaded.temperature.mode == model.temperature.mode
    assert loaded.temperature.value(loaded._current_progress_remaining).item() == pytest.approx(alpha)
    assert loaded.ent_coef == ent_coef
    if model.temperature.learned:
        # the optimizer state of log(alpha) comes back too, so learning continues where it stopped
        saved_state = model.temperature.optimizer.state_dict()["state"][0]
        loaded_state = loaded.temperature.optimizer.state_dict()["state"][0]
        assert th.equal(saved_state["exp_avg"], loaded_state["exp_avg"])
        assert loaded.temperature.log_ent_coef.requires_grad
        assert loaded.temperature.optimizer.param_groups[0]["params"][0] is loaded.temperature.log_ent_coef
    for saved_optimizer, restored_optimizer in zip(model._optimizers(), loaded._optimizers(), strict=True):
        saved, restored = saved_optimizer.state_dict()["state"], restored_optimizer.state_dict()["state"]
        assert saved and all(th.equal(saved[k]["exp_avg"], restored[k]["exp_avg"]) for k in saved)

    # learning continues after load, and changes the parameters
    n_updates = loaded._n_updates
    loaded.learn(200, reset_num_timesteps=False)
    assert loaded._n_updates > n_updates
    assert any(not th.equal(v, params[k]) for k, v in _params(loaded).items())
    if loaded.temperature.learned:
        assert loaded.temperature.value(1.0).item() != pytest.approx(alpha)


@pytest.mark.parametrize("model_class, env_id", ALGORITHMS)
def test_replay_buffer_round_trip(model_class, env_id, tmp_path):
    model = model_class("MlpPolicy", env_id, seed=0, **small())
    model.learn(300)
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    buffer = model.replay_buffer
    fresh = model_class("MlpPolicy", env_id, seed=1, **small())
    fresh.load_replay_buffer(tmp_path / "buffer.pkl")
    loaded = fresh.replay_buffer
    assert loaded.pos == buffer.pos and loaded.full == buffer.full
    for name in ("observations", "actions", "rewards", "dones", "timeouts"):
        assert np.array_equal(getattr(loaded, name), getattr(buffer, name)), name
    fresh.learn(100, reset_num_timesteps=False)
    assert fresh.replay_buffer.size() == min(buffer.size() + 100, 500)


@pytest.mark.parametrize("model_class, env_id", ALGORITHMS)
def test_policy_save_load_alone(model_class, env_id, tmp_path):
    model = model_class("MlpPolicy", env_id, seed=0, **small())
    model.learn(100)
    model.policy.save(tmp_path / "policy.pth")
    policy = type(model.policy).load(tmp_path / "policy.pth")
    observations = np.stack([model.observation_space.sample() for _ in range(10)])
    assert np.array_equal(
        policy.predict(observations, deterministic=True)[0],
        model.predict(observations, deterministic=True)[0],
    )


@pytest.mark.parametrize("model_class, env_id", ALGORITHMS)
def test_same_seed_same_run(model_class, env_id):
    def run(seed):
        model = model_class("MlpPolicy", env_id, seed=seed, **small())
        model.learn(300)
        buffer = model.replay_buffer
        return buffer.actions[: buffer.pos].sum(), buffer.rewards[: buffer.pos].sum(), _params(model)

    actions_a, rewards_a, params_a = run(3)
    actions_b, rewards_b, params_b = run(3)
    _, _, params_c = run(4)
    assert actions_a == actions_b and rewards_a == rewards_b
    assert all(th.equal(params_a[k], params_b[k]) for k in params_a)
    assert any(not th.equal(params_a[k], params_c[k]) for k in params_a)


def test_sacd_deterministic_predict_is_argmax():
    model = SACD("MlpPolicy", "CartPole-v1", seed=0, **small())
    observations = np.stack([model.observation_space.sample() for _ in range(50)])
    obs_tensor, _ = model.policy.obs_to_tensor(observations)
    with th.no_grad():
        greedy = model.actor.logits(obs_tensor).argmax(dim=-1).numpy()
    assert np.array_equal(model.predict(observations, deterministic=True)[0], greedy)
