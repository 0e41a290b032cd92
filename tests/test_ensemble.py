"""Ensembles of policies (n_policies > 1): one member per episode, all members trained, save/load."""

import numpy as np
import pytest
import torch as th
from helpers import small
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_maxent import SACD, MaxEntSAC, SoftDQN

ENSEMBLES = [(SACD, "CartPole-v1"), (MaxEntSAC, "Pendulum-v1")]


class RecordMembers(BaseCallback):
    """Which member plays each env at each step, and the episode ends."""

    def __init__(self):
        super().__init__()
        self.members, self.dones = [], []

    def _on_step(self):
        # SB3 calls on_step before it stores the transition: the members are those that took this step
        self.members.append(self.model._episode_members.copy())
        self.dones.append(self.locals["dones"].copy())
        return True


def _actor_params(model):
    return [th.cat([p.detach().flatten().clone() for p in actor.parameters()]) for actor in model.actors]


@pytest.mark.parametrize("model_class, env_id", ENSEMBLES)
def test_one_member_per_episode_seeded(model_class, env_id):
    def run():
        env = make_vec_env(env_id, n_envs=2, seed=0)
        # acting only: no gradient steps needed to test the draws
        kwargs = small(buffer_size=1000, learning_starts=10_000)
        model = model_class("MlpPolicy", env, n_policies=3, seed=0, **kwargs)
        callback = RecordMembers()
        model.learn(1200 if env_id == "CartPole-v1" else 4000, callback=callback)
        return np.array(callback.members), np.array(callback.dones)

    members, dones = run()
    for t in range(1, len(members)):
        changed = members[t] != members[t - 1]
        assert not (changed & ~dones[t - 1]).any(), f"member changed mid-episode at step {t}"
    assert dones.sum() >= 8
    assert len(np.unique(members)) == 3  # every member plays some episode
    members_again, _ = run()
    assert np.array_equal(members, members_again)  # same seed, same draws


@pytest.mark.parametrize("model_class, env_id", ENSEMBLES)
def test_collection_acts_with_the_episodes_member(model_class, env_id):
    model = model_class("MlpPolicy", env_id, n_policies=3, seed=0, **small(buffer_size=1000))
    observations = np.stack([model.observation_space.sample() for _ in range(1)])
    model._episode_members = np.array([2])
    model._collecting = True
    try:
        acted, _ = model.predict(observations, deterministic=True)
    finally:
        model._collecting = False
    with th.no_grad():
        obs = model.policy.obs_to_tensor(observations)[0]
        expected = model.actors[2](obs, True).cpu().numpy()
    if model_class is MaxEntSAC:
        expected = model.policy.unscale_action(expected)
    assert np.allclose(acted, expected, atol=1e-6)


@pytest.mark.parametrize("model_class, env_id", ENSEMBLES)
def test_every_member_is_trained(model_class, env_id):
    model = model_class("MlpPolicy", env_id, n_policies=3, seed=0, **small(buffer_size=1000))
    before = _actor_params(model)
    assert all(not th.equal(before[0], other) for other in before[1:])  # independent initialisations
    model.learn(150)
    after = _actor_params(model)
    for k, (old, new) in enumerate(zip(before, after, strict=True)):
        assert not th.equal(old, new), f"member {k} was not updated"
    # each member has its own optimizer, and each took a step
    assert len({id(actor.optimizer) for actor in model.actors}) == 3
    assert all(actor.optimizer.state for actor in model.actors)


@pytest.mark.parametrize("model_class, env_id", ENSEMBLES)
def test_predict_rules(model_class, env_id):
    model = model_class("MlpPolicy", env_id, n_policies=3, seed=0, **small(buffer_size=1000))
    model.learn(150)
    observations = np.stack([model.observation_space.sample() for _ in range(64)])
    obs = model.policy.obs_to_tensor(observations)[0]
    with th.no_grad():
        proposals = [actor(obs, True) for actor in model.actors]
        scores = th.stack([model._ensemble_score(obs, a) for a in proposals])  # (K, B)
    best = scores.argmax(0).numpy()
    expected = th.stack(proposals).numpy()[best, np.arange(len(best))]
    if model_class is MaxEntSAC:
        expected = model.policy.unscale_action(expected)
    actions, _ = model.predict(observations, deterministic=True)
    assert np.allclose(actions, expected, atol=1e-6)
    # the hand computation of a score for one state: min over the critics of Q(s, a)
    with th.no_grad():
        if model_class is SACD:
            q = model.critic(obs[:1])[0, :, int(proposals[0][0])]
        else:
            q = th.cat(model.critic(obs[:1], proposals[0][:1]), dim=1)[0]
    assert scores[0, 0].item() == pytest.approx(q.min().item(), abs=1e-6)

    model.ensemble_predict = "first"
    with th.no_grad():
        first = proposals[0].numpy()
    if model_class is MaxEntSAC:
        first = model.policy.unscale_action(first)
    assert np.allclose(model.predict(observations, deterministic=True)[0], first, atol=1e-6)
    single, _ = model.predict(observations[0], deterministic=True)  # one observation, not a batch
    assert np.allclose(single, first[0], atol=1e-6)


@pytest.mark.parametrize("model_class, env_id", ENSEMBLES)
def test_save_load_keeps_all_members(model_class, env_id, tmp_path):
    model = model_class("MlpPolicy", env_id, n_policies=3, seed=0, **small(buffer_size=1000))
    model.learn(150)
    model.save(tmp_path / "ensemble.zip")
    loaded = model_class.load(tmp_path / "ensemble.zip", env=make_vec_env(env_id, n_envs=1))
    assert loaded.n_policies == 3 and len(loaded.actors) == 3
    for old, new in zip(_actor_params(model), _actor_params(loaded), strict=True):
        assert th.equal(old, new)
    for old, new in zip(model.actors, loaded.actors, strict=True):
        saved, restored = old.optimizer.state_dict()["state"], new.optimizer.state_dict()["state"]
        assert saved and all(th.equal(saved[k]["exp_avg"], restored[k]["exp_avg"]) for k in saved)
    observations = np.stack([model.observation_space.sample() for _ in range(16)])
    assert np.allclose(
        loaded.predict(observations, deterministic=True)[0], model.predict(observations, deterministic=True)[0]
    )
    # the draw generator continues where it stopped
    assert loaded._ensemble_rng.bit_generator.state == model._ensemble_rng.bit_generator.state
    loaded.learn(100, reset_num_timesteps=False)


def test_single_policy_is_unchanged():
    model = SACD("MlpPolicy", "CartPole-v1", seed=0, **small(buffer_size=1000))
    assert model.actors == [model.actor]
    assert not hasattr(model.policy, "extra_actors")
    assert "policy.extra_actors.0.optimizer" not in model._get_torch_save_params()[0]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(n_policies=0), "n_policies"),
        (dict(n_policies=2.5), "n_policies"),
        (dict(n_policies=2, ensemble_predict="mean"), "ensemble_predict"),
    ],
)
def test_bad_ensemble_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SACD("MlpPolicy", "CartPole-v1", **kwargs)


def test_ensemble_refused_where_it_does_not_apply():
    with pytest.raises(ValueError, match="exploration"):
        MaxEntSAC("MlpPolicy", "Pendulum-v1", n_policies=2, exploration="oac")
    with pytest.raises(TypeError):
        SoftDQN("MlpPolicy", "CartPole-v1", n_policies=2, ent_coef=0.1)
