"""MaxEntSAC with gSDE (the zoo's PyBullet entries): SB3's SAC's updates and stored actions, with collection sampled
from the actor directly instead of through SB3's ``predict``."""

import numpy as np
import pytest
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.env_util import make_vec_env

from sb3_maxent import MaxEntSAC

th.set_num_threads(1)

GSDE = dict(
    buffer_size=500,
    learning_starts=100,
    batch_size=32,
    train_freq=8,
    gradient_steps=8,
    use_sde=True,
    policy_kwargs=dict(net_arch=[32], log_std_init=-3, use_expln=True),
)


@pytest.mark.parametrize("sde_sample_freq", [-1, 4])
@pytest.mark.parametrize("n_envs", [1, 2])
def test_gsde_collection_and_updates_are_sb3s(n_envs, sde_sample_freq, monkeypatch):
    """Same seed: the stored actions and every parameter agree with SB3's to 1e-5 after the gradient steps (the
    networks agree to float rounding, so later actions do too), and after the warm-up MaxEntSAC never calls
    ``predict``."""

    def train(algo):
        env = make_vec_env("Pendulum-v1", n_envs=n_envs, seed=3)
        model = algo("MlpPolicy", env, seed=3, sde_sample_freq=sde_sample_freq, **GSDE)
        if algo is MaxEntSAC:
            predict = model.predict

            def no_predict_after_warmup(*args, **kwargs):
                assert model.num_timesteps < model.learning_starts, "collection went through predict"
                return predict(*args, **kwargs)

            monkeypatch.setattr(model, "predict", no_predict_after_warmup)
        model.learn(200)
        return model

    sb3, ours = train(SAC), train(MaxEntSAC)
    assert ours._n_updates == sb3._n_updates > 0
    rows = sb3.replay_buffer.pos
    assert np.allclose(ours.replay_buffer.actions[:rows], sb3.replay_buffer.actions[:rows], atol=1e-5)
    assert np.allclose(ours.replay_buffer.observations[:rows], sb3.replay_buffer.observations[:rows], atol=1e-5)
    expected = MaxEntSAC("MlpPolicy", "Pendulum-v1", **GSDE).policy
    expected.load_state_dict(sb3.policy.state_dict())
    for key, value in expected.state_dict().items():
        assert th.allclose(value, ours.policy.state_dict()[key], atol=1e-5), key


@pytest.mark.parametrize("n_envs", [1, 3])
def test_gsde_collection_sample_is_predicts_bit_for_bit(n_envs):
    """On one model, with one exploration matrix: the direct sample (``latent_sde @ exploration_mat`` added to the
    mean, then tanh, as SB3's ``StateDependentNoiseDistribution.sample``) is SB3's ``predict`` bit for bit, and it
    changes with the matrix (the noise is there)."""
    env = make_vec_env("Pendulum-v1", n_envs=n_envs, seed=0)
    model = MaxEntSAC("MlpPolicy", env, seed=0, **GSDE)
    observations = env.reset()
    model.actor.reset_noise(n_envs)
    sample = model._collection_sample(observations)
    predicted, _ = model.predict(observations, deterministic=False)
    assert np.array_equal(model.policy.unscale_action(sample), predicted)
    model.actor.reset_noise(n_envs)
    assert not np.array_equal(model._collection_sample(observations), sample)
