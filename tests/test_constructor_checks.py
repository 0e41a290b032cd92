"""Checks that hold on every way a model is made: the constructor (with or without ``_init_setup_model``) and
``load``, whose file's values never reach ``__init__``; and what a file may not set."""

import json
import zipfile

import numpy as np
import pytest
import torch as th
from helpers import small

from sb3_maxent import SACD, MaxEntSAC
from sb3_maxent.common.serialization import ModelLoadError

th.set_num_threads(1)


def rewrite_data(path, **changes):
    """The saved model at ``path`` with entries of its ``data`` JSON replaced (what a crafted file holds)."""
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(members["data"])
    data.update(changes)
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)


@pytest.mark.parametrize("algo, env_id", [(MaxEntSAC, "Pendulum-v1"), (SACD, "CartPole-v1")])
def test_target_entropy_none_is_refused_even_with_a_constant_alpha(algo, env_id):
    with pytest.raises(TypeError, match="target_entropy"):
        algo("MlpPolicy", env_id, ent_coef=0.1, target_entropy=None, **small())


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(entropy="bogus"), "entropy"),
        (dict(target_entropy="garbage"), "target_entropy"),
        (dict(entropy="renyi", order=2.0, n_entropy_samples=1), "n_entropy_samples >= 2"),
    ],
)
def test_bad_options_fail_in_the_constructor_before_setup(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MaxEntSAC("MlpPolicy", "Pendulum-v1", _init_setup_model=False, **small(**kwargs))


def test_a_file_cannot_combine_oac_with_an_ensemble(tmp_path):
    """``load`` builds the model with the defaults and then sets the file's values: the check runs on those too."""
    MaxEntSAC("MlpPolicy", "Pendulum-v1", n_policies=2, **small()).save(tmp_path / "model.zip")
    rewrite_data(tmp_path / "model.zip", exploration="oac")
    with pytest.raises(ModelLoadError, match="does not combine with n_policies > 1"):
        MaxEntSAC.load(tmp_path / "model.zip")


@pytest.mark.parametrize("constant", ["TARGET_UPDATE_UNIT", "LEARNABLE_TEMPERATURE", "ADDED_POLICY_KWARGS"])
def test_a_file_cannot_set_a_class_constant(tmp_path, constant):
    MaxEntSAC("MlpPolicy", "Pendulum-v1", **small()).save(tmp_path / "model.zip")
    rewrite_data(tmp_path / "model.zip", **{constant: "env_step"})
    with pytest.raises(ModelLoadError, match=f"{constant} is a constant of MaxEntSAC"):
        MaxEntSAC.load(tmp_path / "model.zip")


@pytest.mark.parametrize("target", [0.3, "lin_0.6_0.1"])
def test_the_constructors_target_entropy_is_saved_under_its_name(tmp_path, target):
    """SACD's file holds the constructor's value as ``target_entropy`` too, where files of earlier builds hold it
    (and the builds that wrote them read it), and a load gives the same target."""
    model = SACD("MlpPolicy", "CartPole-v1", target_entropy=target, **small())
    model.save(tmp_path / "model.zip")
    with zipfile.ZipFile(tmp_path / "model.zip") as archive:
        assert json.loads(archive.read("data"))["target_entropy"] == target
    loaded = SACD.load(tmp_path / "model.zip")
    assert loaded.target_entropy_spec == target
    assert loaded.target_entropy == pytest.approx(model.target_entropy)


@pytest.mark.parametrize("use_sde", [False, True])
def test_a_diverged_actor_fails_collection_as_sb3s_predict_does(use_sde):
    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", use_sde=use_sde, **small())
    with th.no_grad():
        for parameter in model.actor.mu.parameters():  # with gSDE, mu is followed by a clip
            parameter.fill_(float("nan"))
    with pytest.raises(ValueError, match="NaN or infinite"):
        model._collection_sample(np.zeros((1, 3), dtype=np.float32))
