"""Safe loading: no code runs from a file, damaged files raise ModelLoadError, failed loads change nothing."""

import base64
import io
import json
import pickle
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from helpers import ALGORITHMS, tiny
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_maxent import SACD, MaxEntSAC, SoftDQN
from sb3_maxent.cli import main
from sb3_maxent.common.serialization import (
    ModelLoadError,
    add_safe_globals,
    clear_safe_globals,
    load_vec_normalize,
    safe_loads,
)
from sb3_maxent.zoo.checks import NonFiniteValueError, VecCheckFinite
from sb3_maxent.zoo.hyperparams import ConfigError, load_hyperparams


class Payload:
    """Unpickling this creates ``marker``: harmless, and visible if the loader ran code from the file."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _trained(model_class, env_id, seed=0):
    model = model_class("MlpPolicy", env_id, seed=seed, **tiny())
    model.learn(60)
    return model


def _rewrite_zip(source, target, replace=None, drop=()):
    """Copy a model zip, replacing some members' bytes and dropping others."""
    replace = replace or {}
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            if name not in drop:
                new.writestr(name, replace.get(name, old.read(name)))


def _state(model):
    """Everything set_parameters may touch, as nested plain data (tensors as lists) to compare with ==."""

    def plain(value):
        if isinstance(value, th.Tensor):
            return (tuple(value.shape), value.tolist())
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        return value

    return plain(model.get_parameters())


def test_payload_is_live(tmp_path):
    """The payload does create its marker when unpickled by plain pickle: the tests below can fail."""
    pickle.loads(pickle.dumps(Payload(tmp_path / "marker")))  # noqa: S301
    assert (tmp_path / "marker").exists()


def _payload_model_data(model, tmp_path, marker):
    model.save(tmp_path / "m.zip")
    with zipfile.ZipFile(tmp_path / "m.zip") as archive:
        data = json.loads(archive.read("data"))
    data["observation_space"][":serialized:"] = base64.b64encode(pickle.dumps(Payload(marker))).decode()
    _rewrite_zip(tmp_path / "m.zip", tmp_path / "bad.zip", {"data": json.dumps(data)})
    return lambda: type(model).load(tmp_path / "bad.zip")


def _payload_policy_file(model, tmp_path, marker):
    model.save(tmp_path / "m.zip")
    blob = io.BytesIO()
    th.save({"weights": Payload(marker)}, blob)
    _rewrite_zip(tmp_path / "m.zip", tmp_path / "bad.zip", {"policy.pth": blob.getvalue()})
    return lambda: type(model).load(tmp_path / "bad.zip")


def _payload_set_parameters(model, tmp_path, marker):
    _payload_policy_file(model, tmp_path, marker)
    return lambda: model.set_parameters(tmp_path / "bad.zip")


def _payload_replay_buffer(model, tmp_path, marker):
    (tmp_path / "buffer.pkl").write_bytes(pickle.dumps(Payload(marker)))
    return lambda: model.load_replay_buffer(tmp_path / "buffer.pkl")


def _payload_vec_normalize(model, tmp_path, marker):
    (tmp_path / "vecnormalize.pkl").write_bytes(pickle.dumps({"obs_rms": Payload(marker)}))
    return lambda: load_vec_normalize(tmp_path / "vecnormalize.pkl", make_vec_env("CartPole-v1"))


PAYLOAD_PATHS = {
    "model data": _payload_model_data,
    "policy parameter file (load)": _payload_policy_file,
    "policy parameter file (set_parameters)": _payload_set_parameters,
    "replay buffer": _payload_replay_buffer,
    "VecNormalize": _payload_vec_normalize,
}


@pytest.mark.parametrize("model_class, env_id", ALGORITHMS)
@pytest.mark.parametrize("path_name", list(PAYLOAD_PATHS))
def test_payload_in_each_pickled_part_is_refused(path_name, model_class, env_id, tmp_path):
    model = _trained(model_class, env_id)
    marker = tmp_path / "marker"
    attempt = PAYLOAD_PATHS[path_name](model, tmp_path, marker)
    with pytest.raises(ModelLoadError):
        attempt()
    assert not marker.exists(), f"code ran from the {path_name}"


@pytest.mark.parametrize(
    "text",
    [
        "CartPole-v1:\n  n_timesteps: !!python/object/apply:builtins.open ['{marker}', 'w']\n",
        "CartPole-v1:\n  policy_kwargs: \"dict(net_arch=[open('{marker}', 'w')])\"\n",
        "CartPole-v1:\n  policy_kwargs: \"__import__('builtins').open('{marker}', 'w')\"\n",
    ],
)
def test_payload_in_a_config_is_refused(text, tmp_path):
    marker = tmp_path / "marker"
    conf = tmp_path / "conf.yml"
    conf.write_text(text.format(marker=marker))
    with pytest.raises(ConfigError):
        load_hyperparams("sacd", "CartPole-v1", conf_file=conf)
    assert not marker.exists()


def test_payload_paths_counted(capsys):
    """Every pickled part the package loads has a payload test; the count goes to the test output."""
    covered = {name.split(" (")[0] for name in PAYLOAD_PATHS}
    assert covered == {"model data", "policy parameter file", "replay buffer", "VecNormalize"}
    with capsys.disabled():
        paths = f"{len(PAYLOAD_PATHS)} loaders x {len(ALGORITHMS)} algorithms + 3 config payloads"
        print(f"\nsafe-load payload paths: {paths}")


def test_legitimate_files_load_and_trusted_opt_in(tmp_path):
    model = _trained(MaxEntSAC, "Pendulum-v1")
    model.save(tmp_path / "m.zip")
    for trusted in (False, True):
        loaded = MaxEntSAC.load(tmp_path / "m.zip", trusted=trusted)
        obs = np.zeros((1, 3), dtype=np.float32)
        assert np.array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    # a function made by code (here a lambda learning rate) is not loaded: as SB3's custom_objects would, the model
    # gets a constant, the last rate its optimizer used, and a warning that says so
    lam = MaxEntSAC("MlpPolicy", "Pendulum-v1", learning_rate=lambda _: 3e-4, **tiny())
    lam.save(tmp_path / "lambda.zip")
    with pytest.warns(UserWarning, match=r"learning_rate is a function.*constant 0.0003"):
        rebuilt = MaxEntSAC.load(tmp_path / "lambda.zip")
    assert rebuilt.learning_rate == pytest.approx(3e-4) and rebuilt.lr_schedule(0.5) == pytest.approx(3e-4)
    assert MaxEntSAC.load(tmp_path / "lambda.zip", trusted=True).lr_schedule(1.0) == pytest.approx(3e-4)
    replaced = MaxEntSAC.load(tmp_path / "lambda.zip", custom_objects={"learning_rate": 1e-3, "lr_schedule": None})
    assert replaced.learning_rate == 1e-3


class MyActivation(th.nn.Module):
    def forward(self, x):
        return x


def test_add_safe_globals_allows_a_users_class(tmp_path):
    data = pickle.dumps(MyActivation)
    with pytest.raises(ModelLoadError, match=r"MyActivation"):
        safe_loads(data, "x.pkl", "part")
    add_safe_globals([MyActivation])
    try:
        assert safe_loads(data, "x.pkl", "part") is MyActivation
    finally:
        clear_safe_globals()


def _damage(kind, source, target):
    raw = source.read_bytes()
    if kind == "truncated zip":
        target.write_bytes(raw[: len(raw) // 2])
    elif kind == "random bytes":
        target.write_bytes(np.random.default_rng(0).bytes(len(raw)))
    elif kind == "flipped byte in a tensor file":
        with zipfile.ZipFile(source) as archive:
            info = archive.getinfo("policy.pth")
        # the member's data starts after its 30-byte local header, name and extra field
        start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
        damaged = bytearray(raw)
        damaged[start + info.compress_size // 2] ^= 0xFF
        target.write_bytes(bytes(damaged))
    elif kind == "missing member":
        _rewrite_zip(source, target, drop=("policy.pth",))
    elif kind in ("tensor of the wrong shape", "NaN weights", "inf weights"):
        with zipfile.ZipFile(source) as archive:
            state = th.load(io.BytesIO(archive.read("policy.pth")), weights_only=True)
        key = next(k for k, v in state.items() if v.dim() == 2)
        if kind == "tensor of the wrong shape":
            state[key] = th.zeros(state[key].shape[0] + 1, state[key].shape[1])
        else:
            state[key] = state[key].clone()
            state[key][0, 0] = float("nan") if kind == "NaN weights" else float("inf")
        blob = io.BytesIO()
        th.save(state, blob)
        _rewrite_zip(source, target, {"policy.pth": blob.getvalue()})
    elif kind == "wrong optimizer state shape":
        with zipfile.ZipFile(source) as archive:
            optim = th.load(io.BytesIO(archive.read("critic.optimizer.pth")), weights_only=True)
        first = next(iter(optim["state"]))
        optim["state"][first]["exp_avg"] = th.zeros(3, 3, 3)
        blob = io.BytesIO()
        th.save(optim, blob)
        _rewrite_zip(source, target, {"critic.optimizer.pth": blob.getvalue()})
    else:
        raise AssertionError(kind)


DAMAGES = [
    "truncated zip",
    "random bytes",
    "flipped byte in a tensor file",
    "missing member",
    "tensor of the wrong shape",
    "NaN weights",
    "inf weights",
    "wrong optimizer state shape",
]


@pytest.mark.parametrize("kind", DAMAGES)
def test_damaged_model_file(kind, tmp_path):
    model = _trained(SACD, "CartPole-v1")
    model.save(tmp_path / "good.zip")
    _damage(kind, tmp_path / "good.zip", tmp_path / "bad.zip")
    with pytest.raises(ModelLoadError) as info:
        SACD.load(tmp_path / "bad.zip")
    assert str(tmp_path / "bad.zip") in str(info.value)

    # set_parameters from the damaged file is all or nothing: the model keeps what it had
    other = _trained(SACD, "CartPole-v1", seed=1)
    before = _state(other)
    with pytest.raises(ModelLoadError):
        other.set_parameters(tmp_path / "bad.zip")
    assert _state(other) == before


def test_set_parameters_failing_late_restores_what_was_already_loaded(tmp_path):
    """policy.pth is valid and differs; the critic optimizer's state is wrong: nothing may change."""
    source = _trained(SACD, "CartPole-v1", seed=0)
    source.save(tmp_path / "good.zip")
    _damage("wrong optimizer state shape", tmp_path / "good.zip", tmp_path / "bad.zip")
    target = _trained(SACD, "CartPole-v1", seed=1)
    before = _state(target)
    with pytest.raises(ModelLoadError, match=r"critic\.optimizer"):
        target.set_parameters(tmp_path / "bad.zip")
    assert _state(target) == before
    target.set_parameters(tmp_path / "good.zip")  # a good file still loads afterwards
    assert _state(target) != before


def test_damaged_replay_buffer_leaves_the_buffer(tmp_path):
    model = _trained(SACD, "CartPole-v1")
    buffer = model.replay_buffer
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    raw = (tmp_path / "buffer.pkl").read_bytes()
    (tmp_path / "truncated.pkl").write_bytes(raw[: len(raw) // 2])
    other = _trained(MaxEntSAC, "Pendulum-v1")
    other.save_replay_buffer(tmp_path / "other_env.pkl")
    poisoned = pickle.loads(raw)  # noqa: S301 (our own file)
    poisoned.rewards[3] = np.nan
    (tmp_path / "nan.pkl").write_bytes(pickle.dumps(poisoned))
    (tmp_path / "not_a_buffer.pkl").write_bytes(pickle.dumps([1, 2, 3]))
    for name, message in [
        ("truncated.pkl", "damaged"),
        ("other_env.pkl", "observations have shape"),
        ("nan.pkl", "NaN"),
        ("not_a_buffer.pkl", "not a ReplayBuffer"),
        ("missing.pkl", "cannot be read"),
    ]:
        with pytest.raises(ModelLoadError, match=message):
            model.load_replay_buffer(tmp_path / name)
        assert model.replay_buffer is buffer, name


def test_vec_normalize_round_trip_and_checks(tmp_path):
    venv = VecNormalize(make_vec_env("Pendulum-v1", n_envs=2, seed=0))
    venv.reset()
    for _ in range(5):
        venv.step(np.zeros((2, 1), dtype=np.float32))
    venv.save(str(tmp_path / "vn.pkl"))
    loaded = load_vec_normalize(tmp_path / "vn.pkl", make_vec_env("Pendulum-v1", n_envs=2))
    assert np.array_equal(loaded.obs_rms.mean, venv.obs_rms.mean)
    with pytest.raises(ModelLoadError, match="the statistics have shape"):
        load_vec_normalize(tmp_path / "vn.pkl", make_vec_env("CartPole-v1"))
    venv.obs_rms.var[0] = np.inf
    venv.save(str(tmp_path / "inf.pkl"))
    with pytest.raises(ModelLoadError, match="NaN or inf"):
        load_vec_normalize(tmp_path / "inf.pkl", make_vec_env("Pendulum-v1", n_envs=2))


class NaNAtStep(gym.Env):
    """CartPole-like toy env that returns NaN in ``field`` at step ``bad_step`` (counted over its life)."""

    observation_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = spaces.Discrete(2)

    def __init__(self, field="reward", bad_step=7):
        self.field, self.bad_step, self.steps = field, bad_step, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.steps += 1
        obs, reward = np.zeros(2, np.float32), 0.0
        if self.steps == self.bad_step:
            if self.field == "reward":
                reward = float("nan")
            else:
                obs[1] = np.inf
        return obs, reward, self.steps % 5 == 0, False, {}


@pytest.mark.parametrize("field, message", [("reward", "NaN in rewards"), ("obs", "inf in observations")])
def test_non_finite_value_reported_at_its_step(field, message):
    envs = [lambda: NaNAtStep(field, bad_step=1000), lambda: NaNAtStep(field, bad_step=7)]
    venv = VecCheckFinite(DummyVecEnv(envs), env_id="Toy-v0")
    venv.reset()
    for _ in range(6):
        venv.step(np.zeros(2, dtype=np.int64))
    with pytest.raises(NonFiniteValueError, match=rf"{message} of env 'Toy-v0' \(sub-env 1\) at step 7") as info:
        venv.step(np.zeros(2, dtype=np.int64))
    assert info.value.step == 7 and info.value.env_index == 1


def test_non_finite_action_is_blamed_on_the_model():
    venv = VecCheckFinite(make_vec_env("Pendulum-v1", n_envs=1))
    venv.reset()
    venv.step(np.zeros((1, 1), np.float32))
    with pytest.raises(NonFiniteValueError, match=r"NaN in actions .* at step 2: the model produced it"):
        venv.step(np.full((1, 1), np.nan, np.float32))


def test_cli_stops_at_the_bad_step(tmp_path, capsys):
    gym.register("sb3_maxent_test/NaNReward-v0", entry_point=NaNAtStep, kwargs=dict(bad_step=30))
    try:
        code = main(
            [
                "train",
                *("--algo", "sacd", "--env", "sb3_maxent_test/NaNReward-v0", "-n", "100", "-f", str(tmp_path)),
                *("--hyperparams", "learning_starts:50", "batch_size:8", "buffer_size:200"),
            ]
        )
    finally:
        gym.registry.pop("sb3_maxent_test/NaNReward-v0")
    assert code == 1
    assert "NaN in rewards of env 'sb3_maxent_test/NaNReward-v0' (sub-env 0) at step 30" in capsys.readouterr().err


@pytest.mark.parametrize("model_class", [SACD, MaxEntSAC, SoftDQN])
def test_dict_observations_need_multi_input_policy(model_class):
    space = spaces.Dict({"a": spaces.Box(-1, 1, (2,), np.float32)})
    action = spaces.Discrete(2) if model_class is not MaxEntSAC else spaces.Box(-1, 1, (1,), np.float32)

    class DictEnv(gym.Env):
        observation_space, action_space = space, action

        def reset(self, *, seed=None, options=None):
            return space.sample(), {}

        def step(self, a):
            return space.sample(), 0.0, False, False, {}

    with pytest.raises(ValueError, match="MultiInputPolicy"):
        model_class("MlpPolicy", DictEnv())


def test_a_module_that_is_not_imported_is_never_imported(tmp_path):
    """Importing can run code (a package's __main__): the unpickler only looks in modules already loaded."""
    import sys

    module = "numpy.f2py.__main__"  # a hand-written pickle: FRAME, two strings, STACK_GLOBAL, STOP
    assert module not in sys.modules
    data = (
        b"\x80\x04\x95"
        + b"\x00" * 8
        + b"\x8c"
        + bytes([len(module)])
        + module.encode()
        + b"\x94\x8c\x04main\x94\x93\x94."
    )
    with pytest.raises(ModelLoadError, match="not on the allow-list"):
        safe_loads(data, "x.pkl", "part")
    assert module not in sys.modules


def _rewrite_data(source, target, change):
    """A copy of a model zip whose JSON ``data`` is ``change(data)``."""
    with zipfile.ZipFile(source) as archive, zipfile.ZipFile(target, "w") as out:
        for info in archive.infolist():
            content = archive.read(info.filename)
            if info.filename == "data":
                content = json.dumps(change(json.loads(content))).encode()
            out.writestr(info, content)


@pytest.mark.parametrize(
    "change, part",
    [
        (lambda data: {**data, "predict": 1}, "data/predict"),  # would shadow a method of the model
        (lambda data: {**data, "buffer_size": 10**13}, "data/buffer_size"),  # more memory than any machine here
        (lambda data: {**data, "__class__": 1}, "data"),
        (lambda data: {**data, "policy_class": data["replay_buffer_class"]}, "data/policy_class"),
        (lambda data: {**data, "replay_buffer_class": data["policy_class"]}, "data/replay_buffer_class"),
    ],
)
def test_a_data_entry_that_shadows_a_method_asks_for_too_much_memory_or_names_the_wrong_class_is_refused(
    tmp_path, change, part
):
    SACD("MlpPolicy", "CartPole-v1", **tiny()).save(tmp_path / "m.zip")
    _rewrite_data(tmp_path / "m.zip", tmp_path / "bad.zip", change)
    with pytest.raises(ModelLoadError) as caught:
        SACD.load(tmp_path / "bad.zip")
    assert caught.value.part == part


def test_json_nested_too_deep_is_one_error(tmp_path):
    SACD("MlpPolicy", "CartPole-v1", **tiny()).save(tmp_path / "m.zip")
    deep = "[" * 200_000 + "]" * 200_000
    with zipfile.ZipFile(tmp_path / "m.zip") as archive, zipfile.ZipFile(tmp_path / "deep.zip", "w") as out:
        for info in archive.infolist():
            content = archive.read(info.filename)
            if info.filename == "data":
                content = content[:-1] + b', "deep": ' + deep.encode() + b"}"
            out.writestr(info, content)
    with pytest.raises(ModelLoadError, match="nested more than 100 deep"):
        SACD.load(tmp_path / "deep.zip")


def test_networks_larger_than_the_files_parameters_are_refused_before_they_are_built(tmp_path):
    """net_arch [40000, 40000] would allocate 6.4 GB before set_parameters found that the file's tensors are small."""
    SACD("MlpPolicy", "CartPole-v1", **tiny()).save(tmp_path / "m.zip")

    def huge(data):
        kwargs = dict(data["policy_kwargs"])
        kwargs["net_arch"] = [40_000, 40_000]
        return {**data, "policy_kwargs": kwargs}

    _rewrite_data(tmp_path / "m.zip", tmp_path / "huge.zip", huge)
    with pytest.raises(ModelLoadError, match="net_arch asks for a network of about 1,600,000,000 weights"):
        SACD.load(tmp_path / "huge.zip")


def _dag_pickle(levels: int, fill_late: bool) -> bytes:
    """A pickle of lists that each hold the previous one twice: 6 opcodes a level, 2**levels nodes as a tree. With
    ``fill_late`` the bottom list is filled after the chain holds it."""
    out = bytearray(b"\x80\x04]\x940")  # PROTO 4, EMPTY_LIST, MEMOIZE (memo 0: the bottom list), POP
    for level in range(levels):
        out += b"(h" + bytes([level]) + b"h" + bytes([level]) + b"l\x940"  # MARK, GET, GET, LIST, MEMOIZE, POP
    if fill_late:
        out += b"h\x00K\x01a0"  # GET the bottom, BININT1 1, APPEND, POP
    out += b"h" + bytes([levels]) + b"."  # GET the top, STOP
    return bytes(out)


@pytest.mark.parametrize("fill_late", [False, True])
def test_shared_references_cannot_make_a_structure_too_large_to_walk(fill_late):
    """The pickle form of a billion laughs: 60 levels of a list holding the previous one twice would take 2**60
    steps to walk (``==``, ``deepcopy``, the checks). Refused at once, and so is filling a list another holds."""
    with pytest.raises(ModelLoadError, match=r"expands to more than|already holds"):
        safe_loads(_dag_pickle(60, fill_late), "x.pkl", "part")
    assert safe_loads(_dag_pickle(3, False), "x.pkl", "part") == [[[[], []], [[], []]], [[[], []], [[], []]]]


@pytest.mark.parametrize(
    "key, value",
    [("n_policies", 10**9), ("n_envs", 10**400), ("_stats_window_size", 10**400), ("n_steps", 10**400)],
)
def test_saved_counts_that_size_what_the_model_builds_are_bounded(tmp_path, key, value):
    """n_policies = 10**9 made _setup_model build actors until the machine ran out of memory."""
    SACD("MlpPolicy", "CartPole-v1", **tiny()).save(tmp_path / "m.zip")
    _rewrite_data(tmp_path / "m.zip", tmp_path / "bad.zip", lambda data: {**data, key: value})
    with pytest.raises(ModelLoadError) as caught:
        SACD.load(tmp_path / "bad.zip")
    assert caught.value.part == f"data/{key}" and "larger than" in caught.value.reason
