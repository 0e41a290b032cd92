"""Every entry of every zoo_configs/*.yml builds a model of its algorithm (catches typos in the files)."""

import argparse

import gymnasium as gym
import pybullet_envs_gymnasium  # noqa: F401 (registers the PyBullet envs)
import pytest
import yaml

from sb3_maxent.cli import ALGOS, _algo_class
from sb3_maxent.zoo.exp_manager import MaxEntExperimentManager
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
def test_config_entry_builds_a_model(algo, env_id, tmp_path):
    """Built the way ``sb3-maxent train`` builds it (rl_zoo3's ExperimentManager: wrappers, frame stacking,
    VecNormalize), with a small buffer (the files' sizes would only cost memory here)."""
    assert gym.spec(env_id).id == env_id  # gym.spec raises for an unknown id
    assert load_hyperparams(algo, env_id)["n_timesteps"] > 0
    manager = MaxEntExperimentManager(
        argparse.Namespace(), algo, env_id, str(tmp_path), hyperparams={"buffer_size": 1000}, seed=0, verbose=0
    )
    model, _ = manager.setup_experiment()
    assert isinstance(model, _algo_class(algo))
    model.get_env().close()
