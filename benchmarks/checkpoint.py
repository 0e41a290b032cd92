"""Checkpoints of a benchmark run in progress: a run longer than a session resumes where it stopped.

A run writes ``<csv stem>.ckpt.npz`` every ``CHECKPOINT_S`` seconds of wall time and deletes it when its CSV is
written; :func:`benchmarks.run.run_job` resumes from it. The file is data only: an ``.npz`` archive read with
``allow_pickle=False``, whose arrays hold the tensors and arrays, and whose ``meta`` member is a JSON string for the
rest. Nothing in it is unpickled, imported or evaluated (the package's rule for every file it reads), and since the
project commits its long runs' checkpoints, a checkpoint is read as a file anyone could have written:

- the archive's members are ``meta.npy`` and ``a<n>.npy`` only, plain arrays whose headers are read first: their
  declared sizes, summed, must fit the run's own (:func:`size_bound`), so a small compressed file cannot make the
  runner unpack more than the run's own arrays (it holds them beside the live run's while it restores); each
  array is referenced once, as the dtype it was stored in;
- the restore takes the live run as its template (:func:`restore_run_state`): every tensor, array, counter and
  generator state is checked against the live one's kind, shape and bounds, and every other number or flag must
  equal the live configuration, and the buffer's rows must be ones a run stores (actions within the action
  space, episode ends 0 or 1), before anything is applied; optimizer state is rebuilt from Adam's known entries
  (never through ``load_state_dict``, whose ``__setstate__`` would see the file's values), numpy's and Python's
  generator states are tried on throwaway generators first, and only an instance's own attributes are set.

Whatever a file holds, the restore raises :class:`CheckpointError` and changes nothing, or restores a run of the
live configuration (``tests/test_benchmark_checkpoint.py`` checks this over seeded mutations of a real checkpoint).
What it does not judge is whether the learned values are sensible: weights, Adam's moments and a learned
temperature are checked for shape, dtype and finiteness, and a file's values can make a run diverge, as any
weights can; the algorithm's own checks then stop it (a NaN actor, NaN TD errors), as they would a run that
diverged by itself.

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

import contextlib
import json
import math
import os
import random
import re
import stat
import time
import tokenize
import zipfile
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.save_util import recursive_getattr

from sb3_maxent.common.buffers import EREReplayBuffer, PrioritizedReplayBuffer, SumTree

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
    state_dicts, _ = model._get_torch_save_params()
    for name in state_dicts:
        target = recursive_getattr(model, name)
        if isinstance(target, th.optim.Optimizer) and type(target) not in _OPTIMIZERS:
            return f"{name} is a {type(target).__name__} (a checkpoint rebuilds Adam's state only)"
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


#: JSON nesting a checkpoint may use (its deepest value, an optimizer's state entry, sits at depth 8)
MAX_DEPTH = 32
#: numpy dtype kinds an array in a checkpoint may have: booleans, integers, floats
_ARRAY_KINDS = "biuf"


def _numpy_dtype(dtype: th.dtype) -> np.dtype:
    """The dtype a tensor of ``dtype`` is stored as (bfloat16 as float32: numpy has none)."""
    return np.dtype(np.float32) if dtype == th.bfloat16 else th.empty(0, dtype=dtype).numpy().dtype


def decode(value: Any, arrays: dict[str, np.ndarray], _used: set[str] | None = None, _depth: int = 0) -> Any:
    """The inverse of :func:`encode`, strictly: each entry of one of encode's forms, each array of a stored dtype
    and referenced once (so that no array is unpacked twice, nor a tensor converted from a wider one), mapping keys
    strings or integers, and nesting at most :data:`MAX_DEPTH`; anything else is a :class:`CheckpointError`."""
    used = set() if _used is None else _used
    if _depth > MAX_DEPTH:
        raise CheckpointError(f"the checkpoint nests deeper than {MAX_DEPTH}")
    if value is None or type(value) in (bool, int, float, str):
        return value
    if not isinstance(value, dict) or len(value) != (2 if "tensor" in value else 1):
        raise CheckpointError(f"unknown entry {value!r:.80}")
    if "tensor" in value:
        dtype = value.get("dtype")
        if not isinstance(dtype, str) or dtype not in _TORCH_DTYPES:
            raise CheckpointError(f"unknown tensor dtype {dtype!r:.80}")
        array = _take(arrays, value["tensor"], used)
        if array.dtype != _numpy_dtype(_TORCH_DTYPES[dtype]):
            raise CheckpointError(f"a {dtype} tensor stored as {array.dtype}")
        return th.from_numpy(array).to(_TORCH_DTYPES[dtype])
    if "array" in value:
        return _take(arrays, value["array"], used)
    kind, items = next(iter(value.items()))
    if kind not in ("dict", "tuple", "list") or not isinstance(items, list):
        raise CheckpointError(f"unknown entry {kind!r:.80}")
    if kind != "dict":
        decoded = [decode(item, arrays, used, _depth + 1) for item in items]
        return tuple(decoded) if kind == "tuple" else decoded
    mapping: dict[Any, Any] = {}
    for pair in items:
        if not (isinstance(pair, list) and len(pair) == 2) or type(pair[0]) not in (str, int) or pair[0] in mapping:
            raise CheckpointError(f"a mapping entry {pair!r:.80} is not a [key, value] pair with a new key")
        mapping[pair[0]] = decode(pair[1], arrays, used, _depth + 1)
    return mapping


def _take(arrays: dict[str, np.ndarray], name: Any, used: set[str]) -> np.ndarray:
    if not isinstance(name, str) or name not in arrays:
        raise CheckpointError(f"array {name!r:.80} is missing")
    if name in used:
        raise CheckpointError(f"array {name!r} is referenced twice")
    array = arrays[name]
    if array.dtype.kind not in _ARRAY_KINDS or not array.dtype.isnative:
        raise CheckpointError(f"array {name!r} is of dtype {array.dtype}")
    used.add(name)
    return array


# --- what a run's state is made of ------------------------------------------------------------------------------


def _is_scalar(value: Any) -> bool:
    return type(value) in (bool, int, float) or isinstance(value, (np.integer, np.floating, np.bool_))


def _generator_state(generator: np.random.Generator) -> dict[str, Any]:
    return generator.bit_generator.state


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


# --- restoring: every value checked against the live run's own before any is applied ---------------------------

#: The model's counters a checkpoint restores: SB3's progress (DQN's too) and nothing else. Every other number or
#: flag a checkpoint holds for the model is the run's configuration and must equal the live model's own; the
#: restore refuses a checkpoint whose configuration differs.
MODEL_PROGRESS = frozenset(
    {
        "num_timesteps",
        "_total_timesteps",
        "_num_timesteps_at_start",
        "_n_updates",
        "_episode_num",
        "_current_progress_remaining",
        "_n_calls",
        "exploration_rate",
    }
)
#: set anew by ``learn``, so neither restored nor compared
MODEL_IGNORED = frozenset({"start_time"})
#: The replay buffer's counters: SB3's position, ERE's sweep (its update, its length, the rows since the last
#: sample) and window, the progress the package's buffers anneal by, PER's largest priority and its flags.
BUFFER_PROGRESS = frozenset(
    {
        "pos",
        "full",
        "k",
        "sweep_length",
        "_rows_since_sample",
        "last_window",
        "progress_remaining",
        "max_priority",
        "_sampled_since_update",
        "_warned_never_updated",
    }
)
#: progress counters that are fractions of the run
_FRACTIONS = frozenset({"_current_progress_remaining", "exploration_rate", "progress_remaining"})
#: the largest count a checkpoint may hold, and the largest other number (PER's largest priority, raised to its
#: exponent and summed over the tree, stays finite)
MAX_COUNT = 2**53
MAX_NUMBER = 1e30
#: the optimizers whose state a checkpoint rebuilds (their per-parameter entries are known, not taken from the file)
_OPTIMIZERS = (th.optim.Adam, th.optim.AdamW)
#: the bit generators whose state a checkpoint sets, and the bound of each of their integer fields
_BIT_GENERATORS = {
    "PCG64": {"state": 2**128, "inc": 2**128, "has_uint32": 2, "uinteger": 2**32},
    "MT19937": {"pos": 625},
}

Apply = Callable[[], None]


def _fail(where: str, what: str) -> CheckpointError:
    return CheckpointError(f"{where}: {what}")


def _mapping(value: Any, keys: set[str] | frozenset[str], where: str) -> dict[Any, Any]:
    """``value`` as a mapping of exactly ``keys``."""
    if not isinstance(value, dict) or set(value) != set(keys):
        found = sorted(map(str, value)) if isinstance(value, dict) else type(value).__name__
        raise _fail(where, f"holds {found}, not {sorted(keys)}")
    return value


def _count(value: Any, where: str, upper: int = MAX_COUNT) -> int:
    if type(value) is not int or not 0 <= value < upper:
        raise _fail(where, f"{value!r:.40} is not a count below {upper}")
    return value


def _progress(live: Any, saved: Any, name: str, where: str) -> Any:
    """A counter's saved value: of the live value's kind (None where a counter is not yet set), finite, >= 0."""
    if isinstance(live, (bool, np.bool_)):
        if type(saved) is not bool:
            raise _fail(f"{where}.{name}", f"{saved!r:.40} is not a flag")
        return saved
    if saved is None and live is None:
        return None
    if isinstance(saved, (np.ndarray, th.Tensor)):
        raise _fail(f"{where}.{name}", "an array where a number is kept")
    if isinstance(live, (int, np.integer)) or (live is None and type(saved) is int):
        return _count(saved, f"{where}.{name}")
    if type(saved) is not float or not 0 <= saved <= MAX_NUMBER:
        raise _fail(f"{where}.{name}", f"{saved!r:.40} is not a number from 0 to {MAX_NUMBER:g}")
    if name in _FRACTIONS and saved > 1:
        raise _fail(f"{where}.{name}", f"{saved!r:.40} is not a fraction")
    return saved


def _same(live: Any, saved: Any) -> bool:
    """Whether a saved configuration value is the live one (the same kind and value)."""
    if isinstance(live, (bool, np.bool_)) or type(saved) is bool:
        return isinstance(live, (bool, np.bool_)) and type(saved) is bool and bool(live) == saved
    if live is None or saved is None:
        return live is None and saved is None
    return type(saved) in (int, float) and _is_scalar(live) and saved == live


def _scalars_plan(obj: Any, saved: dict[Any, Any], where: str, progress: frozenset[str]) -> dict[str, Any]:
    """The counters to set on ``obj`` from ``saved`` (its scalars: counters checked, configuration compared)."""
    live = vars(obj)
    taken = {}
    for name, value in saved.items():
        if name in MODEL_IGNORED:
            continue
        if name not in live or not (_is_scalar(live[name]) or live[name] is None):
            raise _fail(where, f"has no number or flag {name!r:.40}")  # never a class constant: vars() only
        if name in progress:
            taken[name] = _progress(live[name], value, name, where)
        elif not _same(live[name], value):
            raise _fail(f"{where}.{name}", f"saved {value!r:.40}, the run's configuration is {live[name]!r:.40}")
    missing = sorted(name for name in progress if _is_scalar(live.get(name)) and name not in saved)
    if missing:
        raise _fail(where, f"lacks the counters {missing}")
    return taken


def _tensor_like(saved: Any, live: th.Tensor, where: str) -> th.Tensor:
    if not isinstance(saved, th.Tensor) or saved.shape != live.shape or saved.dtype != live.dtype:
        described = f"{saved.dtype} {tuple(saved.shape)}" if isinstance(saved, th.Tensor) else type(saved).__name__
        raise _fail(where, f"saved {described}, the run's is {live.dtype} {tuple(live.shape)}")
    if saved.is_floating_point() and not bool(th.isfinite(saved).all()):
        raise _fail(where, "holds a value that is not finite")
    return saved


def _module_plan(module: th.nn.Module, saved: Any, where: str) -> Apply:
    live = module.state_dict()
    saved = _mapping(saved, set(live), where)
    for key, tensor in live.items():
        _tensor_like(saved[key], tensor, f"{where}.{key}")
    return lambda: module.load_state_dict(saved)


def _optimizer_plan(optimizer: th.optim.Optimizer, saved: Any, where: str) -> Apply:
    """An Adam optimizer's state rebuilt from the file's tensors: its groups (hyperparameters) must be the live
    ones, each parameter's entry holds exactly Adam's moments and step, of the parameter's shape; the state is then
    put in place directly (no ``load_state_dict``, whose ``__setstate__`` would see the file's values)."""
    if type(optimizer) not in _OPTIMIZERS:
        raise _fail(where, f"cannot restore a {type(optimizer).__name__}")
    saved = _mapping(saved, {"state", "param_groups"}, where)
    live_groups = optimizer.state_dict()["param_groups"]
    groups = saved["param_groups"]
    if not isinstance(groups, list) or len(groups) != len(live_groups):
        raise _fail(where, "its parameter groups are not the run's")
    for index, (group, live) in enumerate(zip(groups, live_groups, strict=True)):
        group = _mapping(group, set(live), f"{where}.param_groups[{index}]")
        for key, value in live.items():  # the learning rate is set again from its schedule at every train()
            if key != "lr" and not _plain_equal(group[key], value):
                raise _fail(
                    f"{where}.param_groups[{index}].{key}", f"saved {group[key]!r:.40}, the run's is {value!r:.40}"
                )
    params = [(param, group) for group in optimizer.param_groups for param in group["params"]]
    entries = saved["state"]
    if not isinstance(entries, dict):
        raise _fail(f"{where}.state", "is not a mapping")
    step_dtype = th.float64 if th.get_default_dtype() == th.float64 else th.float32
    state = {}
    for index, entry in entries.items():
        _count(index, f"{where}.state key", len(params))
        param, group = params[index]
        moments = ["exp_avg", "exp_avg_sq"] + (["max_exp_avg_sq"] if group.get("amsgrad") else [])
        entry = _mapping(entry, {"step", *moments}, f"{where}.state[{index}]")
        step = _tensor_like(entry["step"], th.zeros((), dtype=step_dtype), f"{where}.state[{index}].step")
        if not (0 <= float(step) < MAX_COUNT and float(step).is_integer()):
            raise _fail(f"{where}.state[{index}].step", f"{float(step)} is not a count")
        on_device = group.get("fused") or group.get("capturable")
        rebuilt = {"step": step.to(param.device if on_device else "cpu")}
        for name in moments:
            tensor = _tensor_like(entry[name], param.detach(), f"{where}.state[{index}].{name}")
            if name != "exp_avg" and bool((tensor < 0).any()):
                raise _fail(f"{where}.state[{index}].{name}", "holds a negative second moment")
            rebuilt[name] = tensor.to(param.device)
        state[param] = rebuilt

    def apply() -> None:
        optimizer.state.clear()
        optimizer.state.update(state)

    return apply


def _set_generator(generator: np.random.Generator, state: dict[str, Any]) -> None:
    generator.bit_generator.state = state


def _setattrs(obj: Any, values: dict[str, Any]) -> Apply:
    def apply() -> None:
        for name, value in values.items():
            setattr(obj, name, value)

    return apply


def _copy(target: th.Tensor, value: th.Tensor) -> Apply:
    return lambda: target.copy_(value) and None


def _array_plan(live: np.ndarray, saved: Any, where: str, rows: int | None) -> Apply:
    """Rows into a live array: the same dtype and trailing shape; ``rows`` of them for a buffer's arrays of
    ``buffer_size`` rows, the whole array otherwise."""
    shape = (rows, *live.shape[1:]) if rows is not None else live.shape
    if not isinstance(saved, np.ndarray) or saved.dtype != live.dtype or saved.shape != shape:
        described = f"{saved.dtype} {saved.shape}" if isinstance(saved, np.ndarray) else type(saved).__name__
        raise _fail(where, f"saved {described}, the run's is {live.dtype} {shape}")
    if saved.dtype.kind == "f" and not np.isfinite(saved).all():
        raise _fail(where, "holds a value that is not finite")

    def apply() -> None:
        live[: len(saved)] = saved

    return apply


def _checked_generator_state(generator: np.random.Generator, saved: Any, where: str) -> dict[str, Any]:
    """A numpy generator's saved state: the live bit generator's kind and fields, each integer within its bound
    (PCG64's increment odd, as PCG64 keeps it), tried on a throwaway bit generator of the same kind, which must then
    draw numbers that are not all alike (a degenerate state, such as MT19937's all-zero key, draws one value forever,
    and rejection sampling on it never ends)."""
    kind = type(generator.bit_generator).__name__
    if kind not in _BIT_GENERATORS:
        raise _fail(where, f"cannot restore a {kind} generator")
    _same_structure(generator.bit_generator.state, saved, where, _BIT_GENERATORS[kind], "")
    if kind == "PCG64" and saved["state"]["inc"] % 2 == 0:
        raise _fail(where, "PCG64's increment is even")
    try:
        throwaway = type(generator.bit_generator)()
        throwaway.state = saved
        draws = np.random.Generator(throwaway).integers(0, 2**62, size=16)
    except (TypeError, ValueError, KeyError, OverflowError) as error:
        raise _fail(where, f"the saved state is refused: {error}") from error
    if len(set(draws.tolist())) < 2:
        raise _fail(where, "the saved state is degenerate (its draws are all alike)")
    return saved


def _same_structure(live: Any, saved: Any, where: str, bounds: dict[str, int], key: str) -> None:
    """``saved`` has ``live``'s nested keys and kinds: strings equal, arrays of its dtype and shape, integers >= 0
    and below their field's bound (``bounds``, by the key that holds them)."""
    if isinstance(live, dict):
        saved = _mapping(saved, set(live), where)
        for name, value in live.items():
            _same_structure(value, saved[name], f"{where}.{name}", bounds, name)
    elif isinstance(live, str):
        if type(saved) is not str or saved != live:
            raise _fail(where, f"saved {saved!r:.40}, the run's is {live!r}")
    elif isinstance(live, np.ndarray):
        if not isinstance(saved, np.ndarray) or saved.dtype != live.dtype or saved.shape != live.shape:
            raise _fail(where, f"is not a {live.dtype} array of shape {live.shape}")
    elif isinstance(live, (int, np.integer)):
        _count(saved, where, bounds.get(key, MAX_COUNT))
    else:
        raise _fail(where, f"cannot restore a {type(live).__name__}")


def _object_plan(
    obj: Any, saved: Any, where: str, progress: frozenset[str], rows: int | None, skip: frozenset[str] = frozenset()
) -> list[Apply]:
    """What :func:`_object_state` saved of ``obj``, checked against it: its arrays (all of them), its numbers and
    flags (:func:`_scalars_plan`), its generators, and the package's objects within it (PER's sum tree)."""
    if not isinstance(saved, dict):
        raise _fail(where, "is not a mapping")
    live = vars(obj)
    expected_arrays = {name for name, value in live.items() if isinstance(value, np.ndarray)} - skip
    nested = {name for name, value in live.items() if type(value).__module__.startswith("sb3_maxent.")}
    generators = {name for name, value in live.items() if isinstance(value, np.random.Generator)}
    saved_arrays = {name for name, value in saved.items() if isinstance(value, np.ndarray)}
    if saved_arrays != expected_arrays:
        raise _fail(where, f"holds the arrays {sorted(saved_arrays)}, the run's are {sorted(expected_arrays)}")
    actions = []
    scalars = {}
    for name, value in saved.items():
        if name in expected_arrays:
            leading = (
                rows if (rows is not None and live[name].ndim and live[name].shape[0] == obj.buffer_size) else None
            )
            actions.append(_array_plan(live[name], value, f"{where}.{name}", leading))
        elif name in nested:
            inner = _mapping(value, {"object"}, f"{where}.{name}")["object"]
            actions += _object_plan(live[name], inner, f"{where}.{name}", frozenset(), None)
        elif name in generators:
            inner = _mapping(value, {"generator"}, f"{where}.{name}")["generator"]
            checked = _checked_generator_state(live[name], inner, f"{where}.{name}")
            actions.append(lambda generator=live[name], checked=checked: _set_generator(generator, checked))
        else:
            scalars[name] = value
    missing = sorted((nested | generators) - set(saved))
    if missing:
        raise _fail(where, f"lacks {missing}")
    actions.append(_setattrs(obj, _scalars_plan(obj, scalars, where, progress)))
    if isinstance(obj, SumTree) and not SumTree.consistent(saved["nodes"], obj.capacity):
        raise _fail(f"{where}.nodes", "is not a sum tree SumTree.set could leave")
    return actions


def _buffer_plan(buffer: ReplayBuffer, saved: Any, num_timesteps: int, where: str) -> list[Apply]:
    """The replay buffer's rows and counters, consistent with each other and with the run's step (a run of
    ``num_timesteps`` env steps on ``n_envs`` envs has added ``num_timesteps // n_envs`` rows), and with the
    invariants of the package's buffers (:func:`_buffer_invariants`). Next observations kept only where they differ
    from the following row's are checked here and written into the live array when applied, without a copy."""
    if not isinstance(saved, dict):
        raise _fail(where, "is not a mapping")
    full = _progress(buffer.full, saved.get("full"), "full", where)
    pos = _count(saved.get("pos"), f"{where}.pos", buffer.buffer_size)
    added = num_timesteps // buffer.n_envs
    if full != (added >= buffer.buffer_size) or pos != added % buffer.buffer_size:
        raise _fail(where, f"at row {pos} (full: {full}) is not the buffer of a run at step {num_timesteps}")
    rows = buffer.buffer_size if full else pos
    actions = []
    derived = saved.get("next_observations")
    if isinstance(derived, dict) and isinstance(buffer.next_observations, np.ndarray):
        observations = saved.get("observations")
        _array_plan(buffer.observations, observations, f"{where}.observations", rows)  # before rows are derived
        kept, values = _derived_rows(derived, observations)
        actions.append(lambda: _write_next_observations(buffer.next_observations, observations, kept, values))
        saved = {name: value for name, value in saved.items() if name != "next_observations"}
        skip = frozenset({"next_observations"})
    else:
        skip = frozenset()
    actions += _object_plan(buffer, saved, where, _buffer_progress(buffer), rows, skip)
    _buffer_invariants(buffer, saved, rows)
    return actions


def _buffer_progress(buffer: ReplayBuffer) -> frozenset[str]:
    """The buffer's counters: ERE's sweep length is one where the sweep is a fixed ``period`` (its setting)."""
    if isinstance(buffer, EREReplayBuffer) and isinstance(buffer.period, int):
        return BUFFER_PROGRESS - {"sweep_length"}
    return BUFFER_PROGRESS


def _buffer_invariants(buffer: ReplayBuffer, saved: dict[str, Any], rows: int) -> None:
    """What a run keeps true of its stored rows and of ERE's and PER's counters: actions within the action space
    (SB3 stores a Box action scaled to [-1, 1], a discrete one as its index), episode ends and time limits 0 or 1;
    ERE's sweep has a length once it has sampled; PER's largest priority is at least its initial 1.0, its tree
    holds a positive priority for each stored transition and none past them."""
    where = "replay_buffer"
    actions, space = saved.get("actions"), buffer.action_space
    if isinstance(actions, np.ndarray) and len(actions):
        if isinstance(space, spaces.Discrete):
            inside = (actions >= 0).all() and (actions < space.n).all()
        elif isinstance(space, spaces.Box):
            inside = (np.abs(actions) <= 1).all()
        else:
            raise _fail(f"{where}.actions", f"cannot check actions of a {type(space).__name__} space")
        if not inside:
            raise _fail(f"{where}.actions", "holds an action outside the action space")
    for name in ("dones", "timeouts"):
        flags = saved.get(name)
        if isinstance(flags, np.ndarray) and not np.isin(flags, (0, 1)).all():
            raise _fail(f"{where}.{name}", "holds a value other than 0 and 1")
    never_sampled = saved.get("k") == 0 and saved.get("_rows_since_sample", 0) >= 1
    if isinstance(buffer, EREReplayBuffer) and saved.get("sweep_length") == 0 and not never_sampled:
        raise _fail(where, "an ERE sweep of length 0 that has sampled, or has nothing to sample from")
    if isinstance(buffer, PrioritizedReplayBuffer):
        if saved.get("max_priority", 1.0) < 1.0:
            raise _fail(f"{where}.max_priority", "is below the initial priority 1.0")
        nodes = saved["tree"]["object"]["nodes"]
        leaves = nodes[buffer.tree.first_leaf :]
        stored = rows * buffer.n_envs
        if not (leaves[:stored] > 0).all() or leaves[stored:].any():
            raise _fail(f"{where}.tree", "is not positive on the stored transitions and zero past them")


def _not_degenerate(draws: list[int], where: str) -> None:
    if len(set(draws)) < 2:
        raise _fail(where, "the saved state is degenerate (its draws are all alike)")


def _rng_plan(model: Any, curve: Any, saved: Any) -> Apply:
    """torch's, numpy's and ``random``'s global states and the run's numpy generators, each checked for its form,
    tried on a throwaway generator of its kind, and drawn from there (:func:`_checked_generator_state`), before
    any is set. The run's generators are fetched again when applied: the first reset of a restore gives the
    training env a new one. Names for one generator (the action space is the first env's) must hold one state."""
    saved = _mapping(saved, {"torch", "numpy", "random", "generators"}, "rng")
    torch_state = _tensor_like(saved["torch"], th.get_rng_state(), "rng.torch")
    try:
        throwaway = th.Generator()
        throwaway.set_state(torch_state)
        _not_degenerate(th.randint(0, 2**62, (16,), generator=throwaway).tolist(), "rng.torch")
    except RuntimeError as error:
        raise _fail("rng.torch", f"the saved state is refused: {error}") from error
    legacy = saved["numpy"]
    if not (
        isinstance(legacy, tuple)
        and len(legacy) == 5
        and type(legacy[0]) is str
        and legacy[0] == "MT19937"
        and isinstance(legacy[1], np.ndarray)
        and legacy[1].dtype == np.uint32
        and legacy[1].shape == (624,)
        and type(legacy[3]) is int
        and legacy[3] in (0, 1)
        and type(legacy[4]) is float
        and math.isfinite(legacy[4])
    ):
        raise _fail("rng.numpy", "is not an MT19937 state")
    _count(legacy[2], "rng.numpy position", 625)
    python = saved["random"]
    if not (
        isinstance(python, tuple)
        and len(python) == 3
        and type(python[0]) is int
        and python[0] == 3
        and isinstance(python[1], tuple)
        and len(python[1]) == 625
        and all(type(word) is int and 0 <= word < 2**32 for word in python[1])
        and (python[2] is None or (type(python[2]) is float and math.isfinite(python[2])))
    ):
        raise _fail("rng.random", "is not a Mersenne Twister state of version 3")
    try:
        numpy_throwaway = np.random.RandomState()
        numpy_throwaway.set_state(legacy)
        _not_degenerate(numpy_throwaway.randint(0, 2**62, size=16, dtype=np.int64).tolist(), "rng.numpy")
        python_throwaway = random.Random()  # noqa: S311 (a throwaway generator, to try the saved state on)
        python_throwaway.setstate(python)
        _not_degenerate([python_throwaway.getrandbits(62) for _ in range(16)], "rng.random")
    except (TypeError, ValueError, OverflowError) as error:
        raise _fail("rng", f"a saved state is refused: {error}") from error
    live = _generators(model, curve.eval_env)
    generators = _mapping(saved["generators"], set(live), "rng.generators")
    checked = {name: _checked_generator_state(live[name], generators[name], f"rng.generators.{name}") for name in live}
    for name, generator in live.items():
        for other, same in live.items():
            if same is generator and not _plain_equal(checked[name], checked[other]):
                raise _fail(f"rng.generators.{name}", f"is one generator with {other}, but holds another state")

    def apply() -> None:
        th.set_rng_state(torch_state)
        np.random.set_state(legacy)
        random.setstate(python)
        for name, generator in _generators(model, curve.eval_env).items():
            _set_generator(generator, checked[name])

    return apply


def _plain_equal(a: Any, b: Any) -> bool:
    """Equality of two decoded values, arrays compared whole (never an elementwise truth value)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and np.array_equal(a, b)
    if isinstance(a, th.Tensor) or isinstance(b, th.Tensor):
        return isinstance(a, th.Tensor) and isinstance(b, th.Tensor) and a.shape == b.shape and bool(th.equal(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_plain_equal(a[key], b[key]) for key in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(map(_plain_equal, a, b))
    return type(a) is type(b) and a == b


def restore_run_state(model: Any, curve: Any, state: Any, steps: int | None = None) -> None:
    """Put a :func:`run_state` back into a model and a learning curve made afresh for the same run (of ``steps``
    env steps), and start a new episode (the cut one is marked truncated in the buffer).

    The live run is the template: every tensor, array, counter and generator state the file holds is checked
    against the live one's kind, shape and bounds, every other number against the live configuration, before any
    is applied; a file that fails any check changes nothing and raises :class:`CheckpointError`. Optimizer state is
    rebuilt (never ``load_state_dict``'s ``__setstate__``); only an instance's own attributes are set."""
    state = _mapping(
        state, {"algorithm", "num_timesteps", "state_dicts", "variables", "model", "buffer", "rng", "curve"}, "state"
    )
    if type(state["algorithm"]) is not str or state["algorithm"] != type(model).__name__:
        raise CheckpointError(f"it is a {state['algorithm']!r:.40} run, not a {type(model).__name__} one")
    num_timesteps = _count(state["num_timesteps"], "num_timesteps", steps if steps is not None else MAX_COUNT)
    names, variables = model._get_torch_save_params()
    saved_dicts = _mapping(state["state_dicts"], set(names), "state_dicts")
    actions: list[Apply] = []
    for name in names:
        target = recursive_getattr(model, name)
        if isinstance(target, th.optim.Optimizer):
            actions.append(_optimizer_plan(target, saved_dicts[name], name))
        elif isinstance(target, th.nn.Module):
            actions.append(_module_plan(target, saved_dicts[name], name))
        else:
            raise _fail(name, f"cannot restore a {type(target).__name__}")
    saved_variables = _mapping(state["variables"], set(variables), "variables")
    for name in variables:
        target = recursive_getattr(model, name)
        value = _tensor_like(saved_variables[name], target.detach(), name)
        if not target.requires_grad and not th.equal(value, target.detach()):  # a fixed value: configuration
            raise _fail(name, "a fixed value that is not the run's")
        actions.append(_copy(target, value))
    model_state = state["model"]
    if not isinstance(model_state, dict):
        raise _fail("model", "is not a mapping")
    taken = _scalars_plan(model, model_state, "model", MODEL_PROGRESS)
    if taken.get("num_timesteps") != num_timesteps:
        raise _fail("model.num_timesteps", "is not the checkpoint's step")
    actions.append(_setattrs(model, taken))
    actions += _buffer_plan(model.replay_buffer, state["buffer"], num_timesteps, "replay_buffer")
    actions.append(_rng_plan(model, curve, state["rng"]))
    try:
        curve_state = curve.checked_state(state["curve"], num_timesteps)
    except (TypeError, ValueError, KeyError) as error:
        raise _fail("curve", str(error)) from error
    # every check has passed: apply, consuming first the constructions' pending seeds (the new episodes are drawn
    # from the restored generators): the training env's, and the evaluation VecEnv's (the Atari suites')
    model.env.reset()
    if hasattr(curve.eval_env, "envs"):
        curve.eval_env.reset()
    with th.no_grad():
        for apply in actions:
            apply()
    curve.set_state(curve_state)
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


def _derived_rows(saved: Any, observations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows :func:`_shared_next_observations` kept and their values, each index and shape checked."""
    derived = _mapping(saved, {"derived"}, "replay_buffer.next_observations")["derived"]
    derived = _mapping(derived, {"rows", "values"}, "replay_buffer.next_observations")
    rows, values = derived["rows"], derived["values"]
    if not (isinstance(rows, np.ndarray) and isinstance(values, np.ndarray)) or rows.dtype != np.int64:
        raise CheckpointError("replay_buffer.next_observations: the saved rows are malformed")
    if rows.ndim != 1 or values.shape != (len(rows), *observations.shape[1:]) or values.dtype != observations.dtype:
        raise CheckpointError("replay_buffer.next_observations: the saved rows do not fit the observations")
    if len(rows) and (rows.min() < 0 or rows.max() >= len(observations) or np.any(np.diff(rows) <= 0)):
        raise CheckpointError("replay_buffer.next_observations: a saved row is out of range or repeated")
    if values.dtype.kind == "f" and not np.isfinite(values).all():
        raise CheckpointError("replay_buffer.next_observations: a saved row is not finite")
    return rows, values


def _write_next_observations(
    target: np.ndarray, observations: np.ndarray, rows: np.ndarray, values: np.ndarray
) -> None:
    """The inverse of :func:`_shared_next_observations`, into ``target``: each row's next observation is the
    following row's observation (the last row's, the first's), except the saved ``rows``."""
    count = len(observations)
    if count:
        target[: count - 1] = observations[1:]
        target[count - 1] = observations[0]
        target[rows] = values


def _full_next_observations(state: dict[str, Any]) -> dict[str, Any]:
    """``state`` with its kept next observations made whole again (a copy of the observations, filled in)."""
    saved = state.get("next_observations")
    if not (isinstance(saved, dict) and "derived" in saved):
        return state
    observations = state.get("observations")
    if not (isinstance(observations, np.ndarray) and observations.ndim):
        raise CheckpointError("replay_buffer.next_observations: the saved rows are malformed")
    rows, values = _derived_rows(saved, observations)
    whole = np.empty_like(observations)
    _write_next_observations(whole, observations, rows, values)
    return {**state, "next_observations": whole}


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


#: the members a checkpoint archive holds: its JSON part and its arrays, each a ``.npy`` file
_MEMBER = re.compile(r"(meta|a[0-9]{1,9})\.npy")
#: the most bytes a checkpoint's JSON part may declare (numpy stores 4 bytes a character; a zoo-scale run's is
#: under 1 MiB)
MAX_META_BYTES = 4 * 2**20


@contextlib.contextmanager
def _archive(path: Path, max_bytes: int | None) -> Iterator[Any]:
    """The opened ``.npz``, read from one opening of the file (no link followed: a regular file only, no device),
    after the headers of its members were read without unpacking any data: a zip archive whose members are
    ``meta.npy`` and ``a<n>.npy`` (no other name, no name twice: nothing numpy would read under another name),
    stored or deflated and not encrypted, of numeric dtypes (text for the JSON part), ``.npy`` version 1 or 2,
    declaring at most ``max_bytes`` in all and :data:`MAX_META_BYTES` for the JSON part."""
    descriptor = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(descriptor, "rb") as file:
        if not stat.S_ISREG(os.fstat(file.fileno()).st_mode):
            raise ValueError("it is not a regular file")
        with zipfile.ZipFile(file) as archive:
            declared = _declared(archive)
        if declared["meta"] > MAX_META_BYTES:
            raise ValueError(f"its JSON part declares {declared['meta']} bytes, more than {MAX_META_BYTES}")
        if max_bytes is not None and sum(declared.values()) > max_bytes:
            raise ValueError(f"it declares {sum(declared.values())} bytes of arrays, more than this run's {max_bytes}")
        file.seek(0)
        with np.load(file, allow_pickle=False) as data:  # an NpzFile over the same opening, its members lazy
            yield data


def _declared(archive: zipfile.ZipFile) -> dict[str, int]:
    """The bytes each member of a checkpoint archive declares (see :func:`_archive`), by member name."""
    infos = archive.infolist()
    names = [info.filename for info in infos]
    if len(set(names)) != len(names) or not all(map(_MEMBER.fullmatch, names)) or "meta.npy" not in names:
        raise ValueError("its members are not meta.npy and a<n>.npy, each once")
    for info in infos:
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED) or info.flag_bits & 0x1:
            raise ValueError(f"member {info.filename!r} is neither stored nor deflated, or is encrypted")
    declared = {}
    for name in names:
        with archive.open(name) as member:
            version = np.lib.format.read_magic(member)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(member)
            elif version == (2, 0):
                shape, _, dtype = np.lib.format.read_array_header_2_0(member)
            else:
                raise ValueError(f"member {name!r} is of .npy version {version}")
        if dtype.hasobject:
            raise ValueError(f"member {name!r} is an object array")
        if (dtype.kind != "U" if name == "meta.npy" else dtype.kind not in _ARRAY_KINDS) or not dtype.itemsize:
            raise ValueError(f"member {name!r} is of dtype {dtype}")
        if any(extent < 0 for extent in shape):
            raise ValueError(f"member {name!r} has a negative extent")
        declared[name[: -len(".npy")]] = int(np.prod(shape, dtype=object)) * dtype.itemsize
    return declared


def _refuse_infinity(name: str) -> float:
    """JSON's constants: NaN is kept (a diverged run's evaluation row holds it, and the restore's bounds refuse it
    wherever a number is checked); an infinity is refused."""
    if name == "NaN":
        return math.nan
    raise ValueError(f"JSON constant {name} (a checkpoint's numbers are finite)")


def _meta(data: Any) -> dict[str, Any]:
    meta = json.loads(str(data["meta"]), parse_constant=_refuse_infinity)
    if not isinstance(meta, dict) or not isinstance(meta.get("job"), list):
        raise ValueError("its JSON part is not a checkpoint's (format, job, step, state)")
    if type(meta.get("step")) is not int or not 0 <= meta["step"] < MAX_COUNT:
        raise ValueError(f"its step {meta.get('step')!r:.40} is not a count")
    return meta


#: what reading a malformed archive raises, in zipfile, zlib and numpy's header parser (tokenize, ast)
_READ_ERRORS = (
    OSError,
    ValueError,
    KeyError,
    EOFError,
    zipfile.BadZipFile,
    zlib.error,
    NotImplementedError,
    RuntimeError,
    tokenize.TokenError,
    SyntaxError,
    RecursionError,
    OverflowError,
    SystemError,  # str() of a text array holding a code point past U+10FFFF
)


def read_meta(path: Path) -> dict[str, Any]:
    """The checkpoint's JSON part (its job and step) without its arrays."""
    try:
        with _archive(path, None) as data:
            return _meta(data)
    except _READ_ERRORS as error:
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


def load(path: Path, job: tuple, max_bytes: int | None = None) -> dict[str, Any]:
    """A checkpoint's run state, checked to be of ``job``; with ``max_bytes`` (:func:`size_bound`), a file whose
    arrays would unpack to more is refused before any is read (:func:`_archive`)."""
    try:
        with _archive(path, max_bytes) as data:
            meta = _meta(data)
            arrays = {name: data[name] for name in data.files if name != "meta"}
    except _READ_ERRORS as error:  # ValueError: not an npz, an object array (a pickle), too large
        raise CheckpointError(f"{path} cannot be read: {error}") from error
    if meta.get("format") not in _READABLE_FORMATS:
        raise CheckpointError(f"{path} is of format {meta.get('format')!r:.40}, not one of {_READABLE_FORMATS}")
    if meta["job"] != list(job):
        raise CheckpointError(f"{path} is of run {meta['job']!r:.200}, not {list(job)}")
    if "state" not in meta:
        raise CheckpointError(f"{path} holds no run state")
    used: set[str] = set()
    state = decode(meta["state"], arrays, used)
    if used != set(arrays):
        raise CheckpointError(f"{path} holds arrays its state does not name: {sorted(set(arrays) - used)[:5]}")
    return state


#: A file whose appearance (or a newer modification time) asks every run in progress whose checkpoints are in
#: its folder, or below it, to write its checkpoint at its next rollout start: ``touch <folder>/SAVE_NOW`` before
#: committing the checkpoints, and none of them is more than a rollout old.
SAVE_NOW = "SAVE_NOW"


class Checkpoints(BaseCallback):
    """Writes the run's checkpoint every ``CHECKPOINT_S`` seconds, at the start of a rollout, and at the first
    rollout start after ``request`` (a :data:`SAVE_NOW` file) was created or touched."""

    def __init__(self, path: Path, job: tuple, curve: Any, request: Path | None = None):
        super().__init__()
        self.path, self.job, self.curve, self.request = path, job, curve, request
        self.last = time.monotonic()
        self.answered = self._requested_at()  # a request older than the run is not for it

    def _requested_at(self) -> float:
        try:
            return os.stat(self.request).st_mtime if self.request is not None else 0.0
        except OSError:
            return 0.0

    def _on_rollout_start(self) -> None:
        requested = self._requested_at()
        due = time.monotonic() - self.last >= CHECKPOINT_S or requested > self.answered
        if due and self.model.num_timesteps > 0:
            cpu, wall = time.process_time(), time.perf_counter()
            save(self.path, self.job, run_state(self.model, self.curve))
            # left out of the training time, as the evaluations are (compressing an Atari buffer takes seconds)
            self.curve.eval_cpu += time.process_time() - cpu
            self.curve.eval_wall += time.perf_counter() - wall
            self.last, self.answered = time.monotonic(), requested

    def _on_step(self) -> bool:
        return True
