"""Every path a file or a string takes into the package, tried as an attacker would: nothing runs, one-line errors.

Each code-execution test uses a marker file that the payload would create; exactly 0 are created. The counts of
attempts by category are printed by ``test_attempts_counted`` (docs/guide/security.md gives them).
"""

import json
import os
import pickle
import subprocess
import sys

import optuna
import pytest
import torch as th

from sb3_maxent import DSPG, SACD, SQL, MaxEntSAC, SoftDQN
from sb3_maxent.cli import main
from sb3_maxent.common.serialization import ModelLoadError
from sb3_maxent.zoo.hyperparams import EVALUATED_KEYS

th.set_num_threads(1)
SMALL = dict(buffer_size=200, learning_starts=20, batch_size=8, policy_kwargs=dict(net_arch=[8]))
POLICY_MODELS = [(SACD, "CartPole-v1"), (MaxEntSAC, "Pendulum-v1"), (SoftDQN, "CartPole-v1"), (DSPG, "Pendulum-v1")]
POLICY_MODELS.append((SQL, "Pendulum-v1"))
ATTEMPTS: dict[str, int] = {}


def _count(category: str) -> None:
    ATTEMPTS[category] = ATTEMPTS.get(category, 0) + 1


class Payload:
    """Unpickling this creates ``marker``: harmless, and visible if the loader ran code from the file."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _code(marker) -> str:
    """Python that creates ``marker`` when evaluated."""
    return f"open({str(marker)!r}, 'w')"


def _train(args, cwd=None):
    """``sb3-maxent train`` in a subprocess (rl_zoo3's code runs as it would for a user)."""
    return subprocess.run(
        [sys.executable, "-m", "sb3_maxent.cli", "train", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
    )


def _one_line_exit_2(result, *needles):
    assert result.returncode == 2, result.stderr[-2000:]
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    for needle in needles:
        assert needle in result.stderr


# --- 1. quoted code strings in every key rl_zoo3 evaluates ---------------------------------------------------
@pytest.mark.parametrize("key", sorted(EVALUATED_KEYS))
def test_quoted_code_in_a_config_value_is_refused_naming_the_key(key, tmp_path):
    marker = tmp_path / "marker"
    conf = tmp_path / "conf.yml"
    # the YAML string is a Python string literal: parse_literal reads it as text, which rl_zoo3 would eval
    conf.write_text(f"CartPole-v1:\n  n_timesteps: 100\n  {key}: {json.dumps(repr(_code(marker)))}\n")
    args = ["--algo", "sacd", "--env", "CartPole-v1", "--conf-file", str(conf), "-f", str(tmp_path / "logs")]
    _one_line_exit_2(_train(args), key)
    assert not marker.exists()
    assert not (tmp_path / "logs" / "sacd").exists() or not list((tmp_path / "logs" / "sacd").rglob("*.zip"))
    _count("config keys x YAML file")


@pytest.mark.parametrize("key", sorted(EVALUATED_KEYS))
def test_quoted_code_in_hyperparams_is_refused_naming_the_key(key, tmp_path):
    marker = tmp_path / "marker"
    for value in (repr(_code(marker)), repr(repr(_code(marker)))):  # one and two more levels of quoting
        args = ["--algo", "sacd", "--env", "CartPole-v1", "-n", "100", "-f", str(tmp_path), "--hyperparams"]
        result = main(["train", *args, f"{key}:{value}"])
        assert result == 2
        assert not marker.exists()
        _count("config keys x --hyperparams")


def test_tune_refuses_quoted_code_too(tmp_path):
    marker = tmp_path / "marker"
    args = ["tune", "--algo", "sacd", "--env", "CartPole-v1", "-n", "100", "-f", str(tmp_path), "--n-trials", "1"]
    assert main([*args, "--hyperparams", f"policy_kwargs:{_code(marker)!r}"]) == 2
    assert not marker.exists()
    _count("config keys x tune")


def test_wrapper_modules_are_matched_at_a_module_boundary(tmp_path):
    from sb3_maxent.zoo.hyperparams import ConfigError, convert_hyperparams

    with pytest.raises(ConfigError, match="not allowed"):
        convert_hyperparams({"env_wrapper": "gymnasium.wrappers_evil.Wrapper"})
    convert_hyperparams({"env_wrapper": "gymnasium.wrappers.TimeLimit"})
    _count("imported keys")


# --- 2. vecnormalize.pkl: only when the config normalizes and -i names the agent, and only safely -----------
def test_train_never_opens_a_statistics_file_the_config_did_not_ask_for(tmp_path):
    marker = tmp_path / "marker"
    (tmp_path / "CartPole-v1").mkdir()
    (tmp_path / "CartPole-v1" / "vecnormalize.pkl").write_bytes(pickle.dumps(Payload(marker)))
    args = ["--algo", "sacd", "--env", "CartPole-v1", "-n", "100", "--eval-episodes", "1", "-f", "logs"]
    result = _train([*args, "--hyperparams", "learning_starts:50", "policy_kwargs:dict(net_arch=[8])"], cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    assert not marker.exists()
    _count("VecNormalize x train")


def test_a_tampered_statistics_file_beside_a_trained_agent_is_refused(tmp_path):
    marker = tmp_path / "marker"
    run = tmp_path / "run"
    (run / "CartPole-v1").mkdir(parents=True)
    SACD("MlpPolicy", "CartPole-v1", **SMALL).save(run / "CartPole-v1.zip")
    (run / "CartPole-v1" / "vecnormalize.pkl").write_bytes(pickle.dumps(Payload(marker)))
    args = ["--algo", "sacd", "--env", "CartPole-v1", "-n", "100", "-f", str(tmp_path / "logs")]
    args += ["-i", str(run / "CartPole-v1.zip"), "--hyperparams", "normalize:True", "policy_kwargs:dict(net_arch=[8])"]
    _one_line_exit_2(_train(args), "vecnormalize.pkl")
    assert not marker.exists()
    # without normalize in the config, the file beside the agent is not opened at all
    args = [*args[: args.index("--hyperparams")], "--hyperparams", "policy_kwargs:dict(net_arch=[8])"]
    result = _train([*args, "--eval-episodes", "1"])
    assert result.returncode == 0, result.stderr[-2000:]
    assert not marker.exists()
    _count("VecNormalize x train -i")
    _count("VecNormalize x train -i")


# --- 3. export validates what it writes ----------------------------------------------------------------------
def _study_with(tmp_path, user_attrs):
    storage = f"sqlite:///{tmp_path / 'sacd' / 'optuna.db'}"
    (tmp_path / "sacd").mkdir(parents=True, exist_ok=True)
    study = optuna.create_study(storage=storage, study_name="sacd-CartPole-v1", direction="maximize")
    from sb3_maxent.zoo.samplers import sample_sacd_params

    trial = study.ask()
    sample_sacd_params(trial, 2, 1, {})
    study.tell(trial, 1.0)
    for key, value in user_attrs.items():
        study.set_user_attr(key, value)
    return storage


@pytest.mark.parametrize("key", ["normalize", "monitor_kwargs", "replay_buffer_kwargs", "policy_kwargs"])
def test_export_refuses_a_code_string_in_the_studys_entry(key, tmp_path):
    marker = tmp_path / "marker"
    base = {"n_timesteps": 100, "policy": "MlpPolicy", key: repr(_code(marker))}
    _study_with(tmp_path, {"algo": "sacd", "env_id": "CartPole-v1", "base_hyperparams": json.dumps(base)})
    out = tmp_path / "tuned.yml"
    assert main(["export", "--algo", "sacd", "--env", "CartPole-v1", "-f", str(tmp_path), "-o", str(out)]) == 2
    assert not out.exists() and not marker.exists()
    _count("export x config keys")


@pytest.mark.parametrize("algo", ["os.system", "no_such_algo", None])
def test_export_of_a_tampered_algo_is_an_exit_2(algo, tmp_path, capsys):
    attrs = {"env_id": "CartPole-v1", "base_hyperparams": json.dumps({"n_timesteps": 100})}
    if algo is not None:
        attrs["algo"] = algo
    _study_with(tmp_path, attrs)
    assert main(["export", "--algo", "sacd", "--env", "CartPole-v1", "-f", str(tmp_path), "-o", "t.yml"]) == 2
    assert "records algo" in capsys.readouterr().err
    _count("export x tampered attributes")


# --- 4. a policy saved alone ---------------------------------------------------------------------------------
@pytest.mark.parametrize("model_class, env_id", POLICY_MODELS)
def test_policy_saved_alone_loads_safely_and_payloads_are_refused(model_class, env_id, tmp_path):
    model = model_class("MlpPolicy", env_id, seed=0, **SMALL)
    policy_class = type(model.policy)
    model.policy.save(tmp_path / "policy.pth")
    loaded = policy_class.load(tmp_path / "policy.pth")
    for key, value in model.policy.state_dict().items():
        assert th.equal(value, loaded.state_dict()[key]), key
    marker = tmp_path / "marker"
    saved = th.load(tmp_path / "policy.pth", weights_only=False)  # our own file: trusted
    for where in ("data", "state_dict", "top"):
        bad = dict(saved)
        if where == "top":
            bad["extra"] = Payload(marker)
        else:
            bad[where] = {**saved[where], "extra": Payload(marker)}
        th.save(bad, tmp_path / "bad.pth")
        with pytest.raises(ModelLoadError, match="allow-list"):
            policy_class.load(tmp_path / "bad.pth")
        assert not marker.exists()
        _count("policy saved alone x payload places x algorithms")
    # the getattr SB3 stores is the only one allowed
    th.save({**saved, "data": {**saved["data"], "lr_schedule": os.system}}, tmp_path / "bad.pth")
    with pytest.raises(ModelLoadError):
        policy_class.load(tmp_path / "bad.pth")
    (tmp_path / "junk.pth").write_bytes(b"not a torch file")
    with pytest.raises(ModelLoadError):
        policy_class.load(tmp_path / "junk.pth")
    # trusted=True is SB3's plain loader, for one's own files
    assert isinstance(policy_class.load(tmp_path / "policy.pth", trusted=True), policy_class)


def test_attempts_counted(capsys):
    """The number of attempts per category (printed to the test output, quoted on the security page)."""
    with capsys.disabled():
        total = sum(ATTEMPTS.values())
        print(f"\nsecurity attempts: {total} in all; " + ", ".join(f"{k}: {v}" for k, v in sorted(ATTEMPTS.items())))
