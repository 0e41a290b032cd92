"""Checkpoints of a benchmark run in progress: a run longer than a session resumes where it stopped.

A run writes ``<csv stem>.ckpt.npz`` every ``CHECKPOINT_S`` seconds of wall time and deletes it when its CSV is
written; :func:`benchmarks.run.run_job` resumes from it. The file is data only: an ``.npz`` archive read with
``allow_pickle=False``, whose arrays hold the tensors and arrays, and whose ``meta`` member is a JSON string for the
rest. Nothing in it is unpickled, imported or evaluated (the package's rule for every file it reads): a checkpoint
from elsewhere can at worst fail to load, with :class:`CheckpointError`.

A checkpoint is taken between two iterations of SB3's learn loop, at the start of a rollout (the previous
``train()`` call is done), and holds:

- every module and optimizer state that SB3 itself saves with a model (``_get_torch_save_params``);
- the model's counters and scalars (``num_timesteps``, ``_n_updates``, ``_n_calls``, ``_episode_num``, the
  exploration rate, the progress, ...) and its numpy generators;
- the replay buffer's arrays and counters, with the package's buffer internals (ERE's sweep, PER's sum tree); a
  row's next observation is kept only where it is not the following row's observation, and the archive is
  compressed, so that a zoo-scale run's checkpoint is small enough to commit;
- the RNG states of torch, numpy, ``random``, the action space and the training and evaluation environments;
- the learning curve so far, and the training CPU and wall time it has cost.

The simulator's own state (Box2D, Bullet) cannot be saved. A resumed run therefore starts a new episode where the
old one was cut, and marks the buffer's last transition as truncated (a timeout, SB3's convention for an episode
cut by a time limit): its TD target bootstraps from the next state it recorded, and no n-step return
(``NStepReplayBuffer``) runs across the cut. A resumed run is the same run up to that one truncation, not bitwise
the run it would have been; its CSV counts the resumes in the ``resumed`` column.
"""

from __future__ import annotations

import json
import os
import random
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.save_util import recursive_getattr

#: A run in progress writes its checkpoint this often (seconds of wall time).
CHECKPOINT_S = 10 * 60
#: Format 2 is compressed and keeps only the next observations that are not the following row's observation;
#: format 1 (uncompressed, every next observation) is still read.
FORMAT = 2
_READABLE_FORMATS = (1, 2)
_SCALARS = (bool, int, float, str, type(None))
_TORCH_DTYPES = {
    str(dtype): dtype
    for dtype in (th.float16, th.bfloat16, th.float32, th.float64, th.uint8, th.int8, th.int16, th.int32, th.int64)
}
_TORCH_DTYPES[str(th.bool)] = th.bool


class CheckpointError(Exception):
    """A checkpoint that cannot be resumed: unreadable, of another run, or of another shape."""


def checkpoint_path(csv_path: Path) -> Path:
    return csv_path.with_suffix(".ckpt.npz")


def unsupported(model: Any) -> str | None:
    """Why the model's run cannot be checkpointed, or None. VecNormalize's statistics and the memory-saving buffer
    (whose next observation is the following row's) are not handled; no benchmark suite uses them."""
    if model.get_vec_normalize_env() is not None:
        return "VecNormalize"
    if getattr(model, "optimize_memory_usage", False):
        return "optimize_memory_usage=True"
    if not isinstance(getattr(model, "replay_buffer", None), ReplayBuffer):
        return "no replay buffer"
    if not hasattr(model.env, "envs"):
        return f"{type(model.env).__name__} (the environments' generators are reached through DummyVecEnv)"
    return None


# --- nested values <-> JSON with the arrays apart ---------------------------------------------------------------


def encode(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    """``value`` as JSON, with its tensors and arrays moved into ``arrays`` (named ``a0``, ``a1``, ...)."""
    if isinstance(value, th.Tensor):
        tensor = value.detach().cpu()
        name = f"a{len(arrays)}"
        arrays[name] = (tensor.float() if tensor.dtype == th.bfloat16 else tensor).numpy()
        return {"tensor": name, "dtype": str(tensor.dtype)}
    if isinstance(value, np.ndarray):
        name = f"a{len(arrays)}"
        arrays[name] = value
        return {"array": name}
    if isinstance(value, dict):
        return {"dict": [[encode(key, arrays), encode(item, arrays)] for key, item in value.items()]}
    if isinstance(value, (list, tuple)):
        return {"tuple" if isinstance(value, tuple) else "list": [encode(item, arrays) for item in value]}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, _SCALARS):
        return value
    raise TypeError(f"a checkpoint holds no {type(value).__name__}")


def decode(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    """The inverse of :func:`encode`."""
    if not isinstance(value, dict):
        return value
    if "tensor" in value:
        if value.get("dtype") not in _TORCH_DTYPES:
            raise CheckpointError(f"unknown tensor dtype {value.get('dtype')!r}")
        return th.from_numpy(np.array(_array(arrays, value["tensor"]))).to(_TORCH_DTYPES[value["dtype"]])
    if "array" in value:
        return _array(arrays, value["array"])
    if "dict" in value:
        return {decode(key, arrays): decode(item, arrays) for key, item in value["dict"]}
    if "tuple" in value:
        return tuple(decode(item, arrays) for item in value["tuple"])
    if "list" in value:
        return [decode(item, arrays) for item in value["list"]]
    raise CheckpointError(f"unknown entry {sorted(value)}")


def _array(arrays: dict[str, np.ndarray], name: Any) -> np.ndarray:
    if name not in arrays:
        raise CheckpointError(f"array {name!r} is missing")
    return arrays[name]


# --- what a run's state is made of ------------------------------------------------------------------------------


def _is_scalar(value: Any) -> bool:
    return type(value) in (bool, int, float) or isinstance(value, (np.integer, np.floating, np.bool_))


def _generator_state(generator: np.random.Generator) -> dict[str, Any]:
    return generator.bit_generator.state


def _set_generator_state(generator: np.random.Generator, state: dict[str, Any], where: str) -> None:
    if not isinstance(state, dict) or state.get("bit_generator") != type(generator.bit_generator).__name__:
        raise CheckpointError(f"{where}: the saved generator is not a {type(generator.bit_generator).__name__}")
    generator.bit_generator.state = state


def _object_state(obj: Any, rows: int | None = None, nested: bool = True) -> dict[str, Any]:
    """An object's arrays, scalars and numpy generators and, when ``nested``, those of its attributes that are the
    package's own objects (PER's sum tree). With ``rows``, arrays of ``buffer_size`` rows keep their first ``rows``."""
    state: dict[str, Any] = {}
    for name, value in vars(obj).items():
        if isinstance(value, np.ndarray):
            if rows is not None and value.ndim and value.shape[0] == obj.buffer_size:
                value = value[:rows]
            state[name] = value
        elif _is_scalar(value):
            state[name] = value
        elif isinstance(value, np.random.Generator):
            state[name] = {"generator": _generator_state(value)}
        elif nested and type(value).__module__.startswith("sb3_maxent."):
            state[name] = {"object": _object_state(value)}
    return state


def _set_object_state(obj: Any, state: dict[str, Any], where: str) -> None:
    for name, value in state.items():
        if not isinstance(name, str) or name not in vars(obj):  # an instance's own: never a class constant
            raise CheckpointError(f"{where} has no attribute {name!r}")
        current = vars(obj)[name]
        if isinstance(current, np.ndarray):
            if not isinstance(value, np.ndarray) or value.dtype != current.dtype:
                raise CheckpointError(f"{where}.{name}: the saved array is not of dtype {current.dtype}")
            if value.shape[1:] != current.shape[1:] or len(value) > len(current):
                raise CheckpointError(f"{where}.{name}: saved shape {value.shape}, the run's is {current.shape}")
            current[: len(value)] = value
        elif isinstance(current, np.random.Generator):
            _set_generator_state(current, value.get("generator") if isinstance(value, dict) else None, where)
        elif isinstance(value, dict) and "object" in value:
            _set_object_state(current, value["object"], f"{where}.{name}")
        elif _is_scalar(current) or current is None:
            if not _fits(current, value):
                raise CheckpointError(f"{where}.{name}: a saved {type(value).__name__} for a {type(current).__name__}")
            setattr(obj, name, value)
        else:
            raise CheckpointError(f"{where}.{name}: cannot restore a {type(current).__name__}")


def _fits(current: Any, value: Any) -> bool:
    """Whether a saved scalar may replace ``current``: a number for a number (or for None: a counter not yet set),
    a bool for a bool, None for anything; never a string, a list or a mapping."""
    if value is None:
        return True
    if isinstance(current, (bool, np.bool_)) or isinstance(value, bool):
        return isinstance(current, (bool, np.bool_)) and isinstance(value, bool)
    return type(value) in (int, float) and (current is None or _is_scalar(current))


def _generators(model: Any, eval_env: Any) -> dict[str, np.random.Generator]:
    """The generators a run draws from besides torch's, numpy's and ``random``'s."""
    generators = {"action_space": model.action_space.np_random}
    for i, env in enumerate(model.env.envs):
        generators[f"env{i}"] = env.unwrapped.np_random
        generators[f"env{i}.action_space"] = env.action_space.np_random
    eval_envs = getattr(eval_env, "envs", None)  # a VecEnv (the Atari suites'), else one gym env
    if eval_envs is None:
        generators["eval_env"] = eval_env.unwrapped.np_random
    else:
        for i, env in enumerate(eval_envs):
            generators[f"eval_env{i}"] = env.unwrapped.np_random
    return generators


def run_state(model: Any, curve: Any) -> dict[str, Any]:
    """Everything a run resumes from (see the module's docstring)."""
    state_dicts, variables = model._get_torch_save_params()
    buffer = model.replay_buffer
    rows = buffer.buffer_size if buffer.full else buffer.pos
    return {
        "algorithm": type(model).__name__,
        "num_timesteps": model.num_timesteps,
        "state_dicts": {name: recursive_getattr(model, name).state_dict() for name in state_dicts},
        "variables": {name: recursive_getattr(model, name) for name in variables},
        "model": {
            name: value
            for name, value in _object_state(model, nested=False).items()
            if not isinstance(value, np.ndarray)  # _last_obs and the like: a resumed run starts a new episode
        },
        "buffer": _shared_next_observations(_object_state(buffer, rows), buffer.full),
        "rng": {
            "torch": th.get_rng_state(),
            "numpy": np.random.get_state(),
            "random": random.getstate(),
            "generators": {name: _generator_state(g) for name, g in _generators(model, curve.eval_env).items()},
        },
        "curve": curve.state(),
    }


def restore_run_state(model: Any, curve: Any, state: dict[str, Any]) -> None:
    """Put a :func:`run_state` back into a model and a learning curve made afresh for the same run, and start a
    new episode (the cut one is marked truncated in the buffer)."""
    if state.get("algorithm") != type(model).__name__:
        raise CheckpointError(f"it is a {state.get('algorithm')} run, not a {type(model).__name__} one")
    # consume the construction's pending seed: the new episode is drawn from the restored generators below
    model.env.reset()
    state_dicts, variables = model._get_torch_save_params()
    if sorted(state["state_dicts"]) != sorted(state_dicts) or sorted(state["variables"]) != sorted(variables):
        raise CheckpointError("its modules and optimizers are not this model's")
    try:
        for name, saved in state["state_dicts"].items():
            recursive_getattr(model, name).load_state_dict(saved)
        with th.no_grad():
            for name, saved in state["variables"].items():
                recursive_getattr(model, name).copy_(saved)
    except (RuntimeError, ValueError, KeyError) as error:
        raise CheckpointError(f"its tensors do not fit this model: {error}") from error
    _set_object_state(model, state["model"], "model")
    _set_object_state(model.replay_buffer, _full_next_observations(state["buffer"]), "replay_buffer")
    curve.set_state(state["curve"])
    th.set_rng_state(state["rng"]["torch"])
    np.random.set_state(state["rng"]["numpy"])
    random.setstate(state["rng"]["random"])
    generators = _generators(model, curve.eval_env)
    for name, saved in state["rng"]["generators"].items():
        if name not in generators:
            raise CheckpointError(f"the run has no generator {name!r}")
        _set_generator_state(generators[name], saved, name)
    mark_cut(model.replay_buffer)
    model._last_obs = model.env.reset()
    model._last_episode_starts = np.ones((model.n_envs,), dtype=bool)
    model._last_original_obs = None


#: rows compared at a time when a checkpoint is written (an Atari buffer holds 28 kB a row)
_CHUNK_ROWS = 4096


def _rows_as_bytes(array: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(array).reshape(len(array), -1).view(np.uint8)


def _shared_next_observations(state: dict[str, Any], full: bool) -> dict[str, Any]:
    """The buffer's state with ``next_observations`` kept only where a row's next observation is not the
    following row's observation (episode ends, the newest row, the wrap-around of a full buffer), bit for bit.
    With one env a run's next observation is the next row's observation everywhere else, so this halves the
    observations' share of a checkpoint; :func:`_full_next_observations` puts the rows back."""
    observations, next_observations = state.get("observations"), state.get("next_observations")
    if not (isinstance(observations, np.ndarray) and isinstance(next_observations, np.ndarray)):
        return state
    if observations.dtype != next_observations.dtype or observations.shape != next_observations.shape:
        return state
    count = len(observations)
    differs = np.ones(count, dtype=bool)  # the newest row's following row is not yet written
    for start in range(0, count - 1, _CHUNK_ROWS):  # row i against row i + 1, a chunk at a time: no copy of the buffer
        stop = min(start + _CHUNK_ROWS, count - 1)
        ahead = _rows_as_bytes(observations[start + 1 : stop + 1])
        differs[start:stop] = np.any(_rows_as_bytes(next_observations[start:stop]) != ahead, axis=1)
    if full and count:  # the newest row may sit anywhere; the last row's following row is the first
        differs[-1] = not np.array_equal(_rows_as_bytes(next_observations[-1:]), _rows_as_bytes(observations[:1]))
    kept = np.flatnonzero(differs).astype(np.int64)
    return {**state, "next_observations": {"derived": {"rows": kept, "values": next_observations[kept]}}}


def _full_next_observations(state: dict[str, Any]) -> dict[str, Any]:
    """The inverse of :func:`_shared_next_observations`, with every index and shape checked before use."""
    saved = state.get("next_observations")
    if not (isinstance(saved, dict) and "derived" in saved):
        return state
    derived, observations = saved["derived"], state.get("observations")
    if not (isinstance(derived, dict) and isinstance(observations, np.ndarray)):
        raise CheckpointError("replay_buffer.next_observations: the saved rows are malformed")
    rows, values = derived.get("rows"), derived.get("values")
    if not (isinstance(rows, np.ndarray) and isinstance(values, np.ndarray)) or rows.dtype != np.int64:
        raise CheckpointError("replay_buffer.next_observations: the saved rows are malformed")
    if rows.ndim != 1 or values.shape != (len(rows), *observations.shape[1:]) or values.dtype != observations.dtype:
        raise CheckpointError("replay_buffer.next_observations: the saved rows do not fit the observations")
    if len(rows) and (rows.min() < 0 or rows.max() >= len(observations) or np.any(np.diff(rows) <= 0)):
        raise CheckpointError("replay_buffer.next_observations: a saved row is out of range or repeated")
    next_observations = np.roll(observations, -1, axis=0)
    next_observations[rows] = values
    return {**state, "next_observations": next_observations}


def mark_cut(buffer: ReplayBuffer) -> None:
    """Mark the last stored transition of each env, where its episode was cut, as truncated (a timeout)."""
    if buffer.pos == 0 and not buffer.full:
        return
    last = (buffer.pos - 1) % buffer.buffer_size
    buffer.timeouts[last] = np.logical_or(buffer.timeouts[last], np.logical_not(buffer.dones[last]))


# --- the file ---------------------------------------------------------------------------------------------------


def save(path: Path, job: tuple, state: dict[str, Any]) -> None:
    """Write a checkpoint atomically: a run killed while it writes keeps the previous one."""
    arrays: dict[str, np.ndarray] = {}
    meta = {"format": FORMAT, "job": list(job), "step": state["num_timesteps"], "state": encode(state, arrays)}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f"{path.name}.{os.getpid()}.tmp"
    with open(tmp, "wb") as file:
        np.savez_compressed(file, meta=np.array(json.dumps(meta)), **arrays)
    os.replace(tmp, path)


def read_meta(path: Path) -> dict[str, Any]:
    """The checkpoint's JSON part (its job and step) without its arrays."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return json.loads(str(data["meta"]))
    except (OSError, ValueError, KeyError) as error:
        raise CheckpointError(f"{path} cannot be read: {error}") from error


#: Room in a checkpoint, past the replay buffer and the model's tensors, for the learning curve, the counters and
#: the RNG states (a few kB in every suite's runs).
SLACK_BYTES = 64 * 2**20


def size_bound(model: Any) -> int:
    """The most bytes a checkpoint of ``model``'s run can unpack to: its replay buffer's arrays (with the package's
    buffer internals), eight times its modules' tensors (the modules, the Adam moments of their optimizers, with
    room to spare), and :data:`SLACK_BYTES`. :func:`load` refuses a file whose arrays declare more, before it
    decompresses any: a small compressed file cannot make the runner allocate more than the run itself would."""
    buffer = model.replay_buffer
    arrays = [value for value in vars(buffer).values() if isinstance(value, np.ndarray)]
    for value in vars(buffer).values():
        if type(value).__module__.startswith("sb3_maxent."):
            arrays += [inner for inner in vars(value).values() if isinstance(inner, np.ndarray)]
    state_dicts, _ = model._get_torch_save_params()
    tensors = 0
    for name in state_dicts:
        module = recursive_getattr(model, name)
        if isinstance(module, th.nn.Module):
            tensors += sum(t.numel() * t.element_size() for t in module.state_dict().values())
    return sum(array.nbytes for array in arrays) + 8 * tensors + SLACK_BYTES


def _declared_bytes(data: Any) -> int:
    """The bytes an ``.npz``'s members declare in their headers (shape times item size), read without
    decompressing their data; object arrays (pickles) are refused."""
    total = 0
    for name in data.files:
        with data.zip.open(f"{name}.npy") as member:
            version = np.lib.format.read_magic(member)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(member)
            elif version == (2, 0):
                shape, _, dtype = np.lib.format.read_array_header_2_0(member)
            else:
                raise ValueError(f"member {name!r} is of .npy version {version}")
        if dtype.hasobject:
            raise ValueError(f"member {name!r} is an object array")
        if any(extent < 0 for extent in shape):
            raise ValueError(f"member {name!r} has a negative extent")
        total += int(np.prod(shape, dtype=object)) * dtype.itemsize
    return total


def load(path: Path, job: tuple, max_bytes: int | None = None) -> dict[str, Any]:
    """A checkpoint's run state, checked to be of ``job``; with ``max_bytes`` (:func:`size_bound`), a file whose
    arrays would unpack to more is refused before any is read."""
    try:
        with np.load(path, allow_pickle=False) as data:
            if max_bytes is not None and (declared := _declared_bytes(data)) > max_bytes:
                raise CheckpointError(f"{path} declares {declared} bytes of arrays, more than this run's {max_bytes}")
            meta = json.loads(str(data["meta"]))
            arrays = {name: data[name] for name in data.files if name != "meta"}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as error:  # ValueError: not an npz, or a pickle
        raise CheckpointError(f"{path} cannot be read: {error}") from error
    if meta.get("format") not in _READABLE_FORMATS:
        raise CheckpointError(f"{path} is of format {meta.get('format')!r}, not one of {_READABLE_FORMATS}")
    if meta.get("job") != list(job):
        raise CheckpointError(f"{path} is of run {meta.get('job')}, not {list(job)}")
    return decode(meta["state"], arrays)


class Checkpoints(BaseCallback):
    """Writes the run's checkpoint every ``CHECKPOINT_S`` seconds, at the start of a rollout."""

    def __init__(self, path: Path, job: tuple, curve: Any):
        super().__init__()
        self.path, self.job, self.curve = path, job, curve
        self.last = time.monotonic()

    def _on_rollout_start(self) -> None:
        if time.monotonic() - self.last >= CHECKPOINT_S and self.model.num_timesteps > 0:
            save(self.path, self.job, run_state(self.model, self.curve))
            self.last = time.monotonic()

    def _on_step(self) -> bool:
        return True
