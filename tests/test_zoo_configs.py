"""Every entry of every zoo_configs/*.yml builds a model of its algorithm (catches typos in the files)."""

import gymnasium as gym
import pybullet_envs_gymnasium  # noqa: F401 (registers the PyBullet envs)
import pytest
import yaml
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_maxent.cli import ALGOS, _algo_class
from sb3_maxent.zoo.hyperparams import CONFIG_DIR, load_hyperparams

ENTRIES = [
    (algo, env_id)
    for algo in ALGOS
    for env_id in yaml.safe_load((CONFIG_DIR / f"{algo}.yml").read_text())
    if env_id != "default"
]


def test_every_algorithm_has_a_config_file():
    assert {path.stem for path in CONFIG_DIR.glob("*.yml")} == set(ALGOS)


@pytest.mark.parametrize("algo, env_id", ENTRIES)
def test_config_entry_builds_a_model(algo, env_id):
    assert gym.spec(env_id) is not None
    hyperparams = load_hyperparams(algo, env_id)
    assert hyperparams.pop("n_timesteps") > 0
    policy = hyperparams.pop("policy")
    env = make_vec_env(env_id, n_envs=int(hyperparams.pop("n_envs", 1)))
    normalize = hyperparams.pop("normalize", False)
    if normalize:
        env = VecNormalize(env, **(normalize if isinstance(normalize, dict) else {}))
    hyperparams["buffer_size"] = 1000  # the files' sizes would only cost memory here
    model = _algo_class(algo)(policy, env, **hyperparams)
    assert model.policy is not None
    env.close()
