"""Every path a file or a string takes into the package, tried as an attacker would: nothing runs, one-line errors.

Each code-execution test uses a marker file that the payload would create; exactly 0 are created. The counts of
attempts by category are printed by ``test_attempts_counted`` (docs/guide/security.md gives them).
"""

import json
import os
import pickle
import resource
import subprocess
import sys
import zipfile

import numpy as np
import optuna
import pytest
import torch as th
from helpers import ALGORITHMS, tiny

from sb3_maxent import SACD
from sb3_maxent.cli import main
from sb3_maxent.common.serialization import ModelLoadError
from sb3_maxent.zoo.hyperparams import EVALUATED_KEYS

th.set_num_threads(1)
ATTEMPTS: dict[str, int] = {}
# One pytest-xdist worker runs this whole module (pyproject.toml sets ``--dist loadgroup``), so that
# ATTEMPTS counts every attempt and test_attempts_counted, the last test here, sees them all.
pytestmark = pytest.mark.xdist_group("security")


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
    SACD("MlpPolicy", "CartPole-v1", **tiny()).save(run / "CartPole-v1.zip")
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
@pytest.mark.parametrize("model_class, env_id", ALGORITHMS)
def test_policy_saved_alone_loads_safely_and_payloads_are_refused(model_class, env_id, tmp_path):
    model = model_class("MlpPolicy", env_id, seed=0, **tiny())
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


# --- 5. zip bombs: unused members are never inflated, oversized ones are refused -----------------------------
def _copy_zip(source, target, extra_name, extra_size, compression=zipfile.ZIP_DEFLATED):
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w", compression=compression) as new:
        for name in old.namelist():
            new.writestr(name, old.read(name))
        with new.open(extra_name, "w", force_zip64=True) as member:
            chunk = b"\0" * (1 << 22)
            for _ in range(extra_size // len(chunk)):
                member.write(chunk)


def test_an_unused_huge_member_is_never_inflated(tmp_path):
    model = SACD("MlpPolicy", "CartPole-v1", **tiny())
    model.save(tmp_path / "m.zip")
    _copy_zip(tmp_path / "m.zip", tmp_path / "bomb.zip", "junk", 256 << 20)  # 256 MiB of zeros, ~250 kB on disk
    assert (tmp_path / "bomb.zip").stat().st_size < 2 << 20
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    SACD.load(tmp_path / "bomb.zip")
    grown_mib = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024  # ru_maxrss is in KiB
    assert grown_mib < 100, grown_mib
    _count("zip bombs")


def test_a_member_larger_than_the_limit_is_refused(tmp_path, monkeypatch):
    from sb3_maxent.common import serialization

    model = SACD("MlpPolicy", "CartPole-v1", **tiny())
    model.save(tmp_path / "m.zip")
    _copy_zip(tmp_path / "m.zip", tmp_path / "bomb.zip", "extra.pth", 8 << 20)
    monkeypatch.setattr(serialization, "MAX_LOAD_BYTES", 4 << 20)
    with pytest.raises(ModelLoadError, match=r"members declare .* more than MAX_LOAD_BYTES"):
        SACD.load(tmp_path / "bomb.zip")
    _count("zip bombs")


# --- 6. replay buffers whose inside does not match their outside ---------------------------------------------
def _buffer_with(model, tmp_path, change):
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    with open(tmp_path / "buffer.pkl", "rb") as file:
        buffer = pickle.load(file)  # noqa: S301 (our own file)
    change(buffer)
    with open(tmp_path / "bad.pkl", "wb") as file:
        pickle.dump(buffer, file)
    return tmp_path / "bad.pkl"


BUFFER_DAMAGE = {
    "observations of another shape": (
        lambda b: setattr(b, "observations", np.zeros((b.buffer_size, 1, 7), np.float32)),
        "observations",
    ),
    "full with 10 rows": (lambda b: (setattr(b, "full", True), setattr(b, "actions", b.actions[:10])), "actions"),
    "pos beyond the buffer": (lambda b: setattr(b, "pos", 10**6), "pos"),
    "rewards of the wrong dtype": (lambda b: setattr(b, "rewards", b.rewards.astype(np.float64)), "dtype"),
    "object array": (lambda b: setattr(b, "dones", b.dones.astype(object)), "dtype"),
}


@pytest.mark.parametrize(
    "damage",
    [
        lambda nodes: nodes.__setitem__(1, nodes[1] + 1.0),  # a root that is not its children's sum
        lambda nodes: nodes.__setitem__(-1, 1.0),  # a priority past the buffer's capacity (and a root that ignores it)
    ],
)
def test_a_prioritized_buffer_with_an_inconsistent_sum_tree_is_refused(damage, tmp_path):
    """PER samples by the tree's inner sums: a file's tree must be one that ``SumTree.set`` could have left."""
    from sb3_maxent import PrioritizedReplayBuffer

    model = SACD("MlpPolicy", "CartPole-v1", seed=0, replay_buffer_class=PrioritizedReplayBuffer, **tiny())
    model.learn(40)
    path = _buffer_with(model, tmp_path, lambda b: damage(b.tree.nodes))
    previous = model.replay_buffer
    with pytest.raises(ModelLoadError, match="sum of its two children"):
        model.load_replay_buffer(path)
    assert model.replay_buffer is previous
    model.save_replay_buffer(tmp_path / "good.pkl")
    model.load_replay_buffer(tmp_path / "good.pkl")  # the tree the buffer itself left loads
    _count("replay buffer layouts")


@pytest.mark.parametrize("damage", list(BUFFER_DAMAGE))
def test_a_buffer_that_does_not_fit_is_refused_and_the_buffer_stays(damage, tmp_path):
    model = SACD("MlpPolicy", "CartPole-v1", seed=0, **tiny())
    model.learn(40)
    change, needle = BUFFER_DAMAGE[damage]
    path = _buffer_with(model, tmp_path, change)
    previous = model.replay_buffer
    with pytest.raises(ModelLoadError, match=needle):
        model.load_replay_buffer(path)
    assert model.replay_buffer is previous
    model.learn(30)  # still trains
    _count("replay buffer layouts")


# --- 7. VecNormalize statistics of the wrong shape or sign ----------------------------------------------------
VEC_NORMALIZE_DAMAGE = {
    "mean of shape (1,)": (lambda v: setattr(v.obs_rms, "mean", np.zeros(1)), "shape"),
    "mean and var of shape (7,)": (
        lambda v: (setattr(v.obs_rms, "mean", np.zeros(7)), setattr(v.obs_rms, "var", np.ones(7))),
        "shape",
    ),
    "negative variance": (lambda v: setattr(v.obs_rms, "var", -np.ones(4)), "var >= 0"),
    "zero count": (lambda v: setattr(v.obs_rms, "count", 0.0), "count > 0"),
}


@pytest.mark.parametrize("damage", list(VEC_NORMALIZE_DAMAGE))
def test_vec_normalize_statistics_are_checked_against_the_env(damage, tmp_path):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_maxent.common.serialization import load_vec_normalize

    wrapper = VecNormalize(make_vec_env("CartPole-v1"))
    change, needle = VEC_NORMALIZE_DAMAGE[damage]
    change(wrapper)
    wrapper.save(tmp_path / "vecnormalize.pkl")
    with pytest.raises(ModelLoadError, match=needle):
        load_vec_normalize(tmp_path / "vecnormalize.pkl", make_vec_env("CartPole-v1"))
    _count("VecNormalize statistics")


# --- 8. saved hyperparameters of the wrong type ---------------------------------------------------------------
@pytest.mark.parametrize("key, value", [("gamma", "0.99"), ("tau", 2.0), ("batch_size", 0), ("buffer_size", "big")])
def test_saved_hyperparameters_are_type_checked_at_load(key, value, tmp_path):
    SACD("MlpPolicy", "CartPole-v1", **tiny()).save(tmp_path / "m.zip")
    with zipfile.ZipFile(tmp_path / "m.zip") as old, zipfile.ZipFile(tmp_path / "bad.zip", "w") as new:
        for name in old.namelist():
            content = old.read(name)
            if name == "data":
                data = json.loads(content)
                data[key] = value
                content = json.dumps(data)
            new.writestr(name, content)
    with pytest.raises(ModelLoadError, match=f"data/{key}"):
        SACD.load(tmp_path / "bad.zip")
    _count("saved hyperparameters")


# --- bad values on the command line and in YAML: exit 2, one line naming the key, nothing trained -------------
BAD_VALUES = [
    ("n_timesteps: -5", "n_timesteps"),
    ("batch_size: 0", "batch_size"),
    ("buffer_size: -1", "buffer_size"),
    ("batch_size: 64\n  buffer_size: 32", "batch_size must be <= buffer_size"),
    ('policy_kwargs: "dict(net_arch=[0])"', "net_arch"),
    ("policy_kwargs: {net_arch: [-5]}", "net_arch"),
    ("policy_kwargs: {net_arch: abc}", "net_arch"),
    ("gamma: abc", "gamma must be a number in [0, 1]"),
    ("tau: 1.5", "tau must be a number in [0, 1]"),
    ("learning_rate: -0.001", "learning_rate"),
    ("gamma: [1", "not valid YAML: line"),
    ("gamma: !!python/object/apply:os.system ['true']", "Python tags"),
]


@pytest.mark.parametrize("line, needle", BAD_VALUES)
def test_bad_yaml_values_exit_2_with_one_line(line, needle, tmp_path):
    conf = tmp_path / "conf.yml"
    conf.write_text(f"CartPole-v1:\n  {line}\n")
    result = _train(["--algo", "sacd", "--env", "CartPole-v1", "--conf-file", str(conf), "-f", str(tmp_path / "logs")])
    _one_line_exit_2(result, needle)
    assert not (tmp_path / "logs").exists()
    _count("bad values x YAML")


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["-n", "-5"], "--n-timesteps"),
        (["-n", "0"], "--n-timesteps"),
        (["--hyperparams", "gamma:abc"], "gamma"),
        (["--hyperparams", "batch_size:0"], "batch_size"),
        (["--hyperparams", "policy_kwargs:dict(net_arch=[0])"], "net_arch"),
    ],
)
def test_bad_command_line_values_exit_2_with_one_line(extra, needle, tmp_path):
    result = _train(["--algo", "sacd", "--env", "CartPole-v1", "-f", str(tmp_path / "logs"), *extra])
    _one_line_exit_2(result, needle)
    assert not (tmp_path / "logs").exists()
    _count("bad values x command line")


# --- tuning: diverged trials fail with their reason; the storage password never leaks --------------------------
def test_a_diverged_trial_fails_with_its_reason_counts_and_is_never_best(tmp_path, monkeypatch):
    from optuna.trial import TrialState
    from rl_zoo3.exp_manager import ExperimentManager

    from sb3_maxent.zoo.exp_manager import MaxEntExperimentManager
    from sb3_maxent.zoo.tuning import counted_trials

    outcomes = iter([ValueError("Expected parameter loc to satisfy the constraint Real(), but found nan"), 3.0])

    def fake_objective(self, trial):
        outcome = next(outcomes)
        if isinstance(outcome, Exception):
            raise optuna.TrialPruned() from outcome  # what rl_zoo3 does with a ValueError from learn
        return outcome

    monkeypatch.setattr(ExperimentManager, "objective", fake_objective)
    manager = MaxEntExperimentManager(
        None, "sacd", "CartPole-v1", str(tmp_path), n_timesteps=200, optimize_hyperparameters=True,
        study_name="s", n_evaluations=1, n_eval_episodes=1, hyperparams={"learning_starts": 50},
    )  # fmt: skip
    manager.setup_experiment()
    study = optuna.create_study(direction="maximize")
    study.optimize(manager.objective, n_trials=2, catch=(Exception,))
    assert [t.state for t in study.trials] == [TrialState.FAIL, TrialState.COMPLETE]
    assert study.trials[0].user_attrs["fail_reason"].startswith("diverged: ValueError")
    assert len(counted_trials(study)) == 2 and study.best_trial.number == 1
    _count("tuning divergence")


@pytest.mark.parametrize("where", ["url", "environment"])
def test_the_postgres_password_never_leaks(where, tmp_path, postgres_url):
    from sqlalchemy.engine import make_url

    from sb3_maxent.zoo.tuning import PASSWORD_ENV

    url = make_url(postgres_url)
    password = url.password
    assert password
    env = dict(os.environ)
    storage = url.render_as_string(hide_password=False)
    if where == "environment":
        storage = url.set(password=None).render_as_string(hide_password=False)
        env[PASSWORD_ENV] = password
    name = f"leak-{where}-{os.getpid()}-{tmp_path.name[-8:]}"
    common = ["--algo", "sacd", "--env", "CartPole-v1", "-f", str(tmp_path), "--storage", storage, "--study-name", name]
    tiny = ["-n", "200", "--n-trials", "1", "--eval-episodes", "1", "--n-evaluations", "1"]
    tiny += ["--hyperparams", "learning_starts:50", "policy_kwargs:dict(net_arch=[8])"]
    outputs = []
    for command in (["tune", *common, *tiny], ["train", "-optimize", *common, *tiny]):
        result = subprocess.run(
            [sys.executable, "-m", "sb3_maxent.cli", *command], capture_output=True, text=True, timeout=300, env=env
        )
        assert result.returncode == 0, result.stderr[-2000:]
        outputs += [result.stdout, result.stderr]
    out = tmp_path / "tuned.yml"
    result = subprocess.run(
        [sys.executable, "-m", "sb3_maxent.cli", "export", *common, "-o", str(out)],
        capture_output=True, text=True, timeout=120, env=env,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    outputs += [result.stdout, result.stderr]
    assert all(password not in text for text in outputs)
    for path in tmp_path.rglob("*"):
        if path.is_file():
            assert password not in path.read_bytes().decode(errors="ignore"), path
    study = optuna.load_study(study_name=name, storage=url.render_as_string(hide_password=False))
    assert password not in json.dumps(study.user_attrs) + json.dumps(
        study._storage.get_study_system_attrs(study._study_id)
    )
    for trial in study.trials:
        assert password not in json.dumps(trial.user_attrs, default=str)
    _count("storage password")


@pytest.mark.parametrize("command", ["tune", "export", "train"])
def test_an_unreachable_server_is_one_line_exit_2(command, tmp_path):
    storage = "postgresql+psycopg2://someone:pw-not-shown@127.0.0.1:1/optuna"
    extra = ["-optimize", "-n", "100"] if command == "train" else (["-n", "100"] if command == "tune" else [])
    result = subprocess.run(
        [sys.executable, "-m", "sb3_maxent.cli", command, "--algo", "sacd", "--env", "CartPole-v1", "-f",
         str(tmp_path), "--storage", storage, *extra],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    _one_line_exit_2(result, "cannot connect to the storage", "***")
    assert "pw-not-shown" not in result.stderr + result.stdout
    _count("storage unreachable")


def _cases(function) -> int:
    """How many cases pytest makes of a test function: the product of its parametrize lists."""
    count = 1
    for mark in getattr(function, "pytestmark", []):
        if mark.name == "parametrize":
            count *= len(mark.args[1])
    return count


def test_attempts_counted(capsys):
    """The attempts this file makes, counted from its test functions (each function that records an attempt, times
    its parametrized cases), so the count does not depend on which tests ran in this process: every attack test
    has at least one case, and the total is printed."""
    import inspect
    import sys

    module = sys.modules[__name__]
    attacks = {
        name: _cases(function)
        for name, function in vars(module).items()
        if name.startswith("test_") and name != "test_attempts_counted" and "_count(" in inspect.getsource(function)
    }
    assert len(attacks) >= 10, sorted(attacks)
    assert all(cases >= 1 for cases in attacks.values()), attacks
    with capsys.disabled():
        print(f"\nsecurity attack tests: {len(attacks)} functions, {sum(attacks.values())} cases")
