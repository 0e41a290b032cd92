"""Loading model zips, replay buffers and VecNormalize statistics without running code from the file.

SB3 stores the non-JSON parts of a model (spaces, the policy class, schedules, ...) and whole replay
buffers and VecNormalize wrappers with (cloud)pickle, and unpickling can call any function the file
names: a model downloaded from someone else can run code on your machine (SB3 issues #1831, #2281).
Everything the package loads goes through :class:`RestrictedUnpickler` instead, which only resolves
the names SB3 and this package actually store:

- a short list of data-building functions of numpy, collections and torch (``numpy.dtype``, the numpy
  array and random-generator rebuilders, ``collections.deque``, ``torch.device``, ...),
- classes of trusted packages (gymnasium, stable_baselines3, sb3_contrib, sb3_maxent, torch, numpy),
  from modules that are already imported (the unpickler imports nothing), that derive from a known
  data type: spaces, policies, feature extractors, replay buffers, action
  noise, schedules, running statistics, activation functions, optimizers, bit generators,
- what the user registers with :func:`add_safe_globals` (e.g. their own features extractor class).

Functions defined by code (cloudpickle's lambdas and closures), ``builtins`` such as ``eval`` or
``getattr``, and every other module are refused with :class:`ModelLoadError`. Tensors are read with
``torch.load(weights_only=True)``, torch's own allow-list loader. ``trusted=True`` on each loader
restores SB3's plain (cloud)pickle for legacy files that you made yourself.
"""

from __future__ import annotations

import base64
import binascii
import functools
import io
import json
import math
import os
import pathlib
import pickle
import sys
import zipfile
from collections.abc import Iterable
from typing import Any

import numpy as np
import torch as th

from sb3_maxent.common.ranges import range_error

PathOrFile = str | pathlib.Path | io.BufferedIOBase

_TRUSTED_PACKAGES = ("gymnasium", "stable_baselines3", "sb3_contrib", "sb3_maxent", "torch", "numpy")

# Functions (not classes) that only rebuild data. Keyed by (module, name) exactly as pickle names them.
_SAFE_FUNCTIONS = {
    ("numpy", "dtype"),
    ("numpy", "ndarray"),
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "scalar"),
    ("numpy.core.numeric", "_frombuffer"),
    ("numpy._core.numeric", "_frombuffer"),
    ("numpy.random._pickle", "__generator_ctor"),
    ("numpy.random._pickle", "__bit_generator_ctor"),
    ("numpy.random._pickle", "__randomstate_ctor"),
    ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
    ("collections", "deque"),
    ("collections", "OrderedDict"),
    ("builtins", "set"),
    ("builtins", "frozenset"),
    ("builtins", "slice"),
    ("builtins", "complex"),
    ("builtins", "range"),
    ("builtins", "bytearray"),
    ("copyreg", "_reconstructor"),
    ("builtins", "object"),
    ("torch", "device"),
    ("torch", "float32"),
    ("torch", "float64"),
}

_user_safe_globals: dict[tuple[str, str], Any] = {}

#: The largest member of a model zip that is inflated (declared size, checked before reading): 1 GiB. A zip bomb
#: (a small file declaring a huge member) is refused; unused members are never read. Raise it for larger models.
MAX_MEMBER_BYTES = 1 << 30


class ModelLoadError(ValueError):
    """A file could not be loaded: it is damaged, incomplete, of the wrong shape, or not safe to unpickle.

    :param path: the file (or ``"<file object>"``)
    :param part: which part of it failed, e.g. ``"data/observation_space"`` or ``"policy.pth"``
    :param reason: what is wrong and, where there is one, what to do

    It derives from ``ValueError``, the exception SB3 raises in the same places (``set_parameters`` with bad
    names, SB3's ``test_save_load``), so both ``except ModelLoadError`` and ``except ValueError`` work. SB3's
    ``load`` catches a ``ValueError`` from ``set_parameters`` to patch legacy DQN files and re-raises it
    otherwise; the package's ``load`` then reports the original error.
    """

    def __init__(self, path: Any, part: str, reason: str):
        self.path = _describe(path)
        self.part = part
        self.reason = reason
        super().__init__(f"Cannot load {self.path} ({part}): {reason}")


def _describe(path: Any) -> str:
    if isinstance(path, (str, pathlib.Path)):
        return str(path)
    return getattr(path, "name", None) or "<file object>"


def add_safe_globals(objects: Iterable[Any]) -> None:
    """Allow extra classes or functions in the files you load, e.g. your own features extractor.

    The analogue of ``torch.serialization.add_safe_globals``: only register objects whose construction
    from pickled arguments cannot do harm (data classes, modules built from numbers).
    """
    for obj in objects:
        _user_safe_globals[(obj.__module__, obj.__qualname__)] = obj


def clear_safe_globals() -> None:
    """Forget everything registered with :func:`add_safe_globals`."""
    _user_safe_globals.clear()


@functools.cache
def _safe_bases() -> tuple[type, ...]:
    """Data types whose trusted subclasses may appear in a file (imported lazily: SB3 imports are heavy)."""
    from gymnasium.spaces import Space
    from stable_baselines3.common.buffers import BaseBuffer
    from stable_baselines3.common.noise import ActionNoise
    from stable_baselines3.common.policies import BasePolicy
    from stable_baselines3.common.running_mean_std import RunningMeanStd
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit
    from stable_baselines3.common.utils import ConstantSchedule, FloatSchedule, LinearSchedule
    from stable_baselines3.common.vec_env.vec_normalize import VecNormalize
    from stable_baselines3.her.goal_selection_strategy import GoalSelectionStrategy

    from sb3_maxent.common.buffers import SumTree
    from sb3_maxent.common.schedules import AnnealedValue

    return (
        Space,
        BaseBuffer,
        ActionNoise,
        BasePolicy,
        BaseFeaturesExtractor,
        RunningMeanStd,
        VecNormalize,
        TrainFreq,
        TrainFrequencyUnit,
        GoalSelectionStrategy,  # an Enum of HerReplayBuffer
        FloatSchedule,
        LinearSchedule,
        ConstantSchedule,
        SumTree,
        AnnealedValue,
        th.optim.Optimizer,
        np.random.BitGenerator,
        np.random.SeedSequence,
        np.random.Generator,
        np.random.RandomState,
        np.dtype,
    )


def _is_activation(obj: type) -> bool:
    return issubclass(obj, th.nn.Module) and obj.__module__ == "torch.nn.modules.activation"


class RestrictedUnpickler(pickle.Unpickler):
    """An unpickler that resolves only the names listed in this module's docstring.

    :param file: the pickled bytes, as a binary file
    :param path: the file name, for error messages
    :param part: the part of the file being read, for error messages
    """

    def __init__(self, file: io.BufferedIOBase, path: Any, part: str):
        super().__init__(file)
        self._path, self._part = path, part

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _user_safe_globals:
            return _user_safe_globals[(module, name)]
        if (module, name) in _SAFE_FUNCTIONS:
            return super().find_class(module, name)
        # No dotted names (they walk attributes: "os.system" hides behind an allowed module), and only
        # modules already imported: importing one can run code (a package's __main__, for instance)
        loaded = sys.modules.get(module)
        if "." not in name and module.split(".")[0] in _TRUSTED_PACKAGES and loaded is not None:
            obj = getattr(loaded, name, None)
            if isinstance(obj, type) and (issubclass(obj, _safe_bases()) or _is_activation(obj)):
                return obj
        raise ModelLoadError(
            self._path,
            self._part,
            f"it asks to import {module}.{name}, which is not on the allow-list of data types, so it was not "
            "unpickled (it could run code). If this file comes from you or someone you trust, load it with "
            "trusted=True; to allow one class of yours, register it with "
            "sb3_maxent.common.serialization.add_safe_globals([cls]).",
        )


def safe_loads(data: bytes, path: Any, part: str, trusted: bool = False) -> Any:
    """Unpickle ``data`` with :class:`RestrictedUnpickler` (or cloudpickle when ``trusted``)."""
    try:
        if trusted:
            import cloudpickle

            return cloudpickle.loads(data)
        return RestrictedUnpickler(io.BytesIO(data), path, part).load()
    except ModelLoadError:
        raise
    except Exception as error:  # a damaged pickle can raise nearly anything
        raise ModelLoadError(path, part, f"the pickled data is damaged ({type(error).__name__}: {error})") from error


def read_bytes(path: PathOrFile, suffix: str) -> bytes:
    """The whole file, read once (so that what is checked is what is loaded). SB3 adds ``suffix`` too."""
    if isinstance(path, (str, pathlib.Path)):
        path = pathlib.Path(path)
        if not path.exists() and path.with_suffix(suffix).exists():
            path = path.with_suffix(suffix)
        try:
            return path.read_bytes()
        except OSError as error:
            raise ModelLoadError(path, "file", f"it cannot be read ({error.strerror or error})") from error
    return path.read()


def load_pickle(path: PathOrFile, part: str, trusted: bool = False) -> Any:
    """A pickle file (replay buffer, VecNormalize statistics) through :func:`safe_loads`."""
    return safe_loads(read_bytes(path, ".pkl"), path, part, trusted)


def check_finite_tensors(tensors: Any, path: Any, part: str) -> None:
    """Raise :class:`ModelLoadError` naming the first tensor with NaN or inf (nested dicts and lists)."""
    stack: list[tuple[str, Any]] = [(part, tensors)]
    while stack:
        name, value = stack.pop()
        if isinstance(value, th.Tensor):
            if value.is_floating_point() and not bool(th.isfinite(value).all()):
                raise ModelLoadError(path, name, "the tensor contains NaN or inf values: the file is damaged.")
        elif isinstance(value, dict):
            stack.extend((f"{name}/{key}", item) for key, item in value.items())
        elif isinstance(value, (list, tuple)):
            stack.extend((f"{name}/{i}", item) for i, item in enumerate(value))
        elif isinstance(value, float) and not math.isfinite(value):
            raise ModelLoadError(path, name, f"the value is {value}: the file is damaged.")


class ModelArchive:
    """A model zip read and checked in memory before anything is built from it.

    :param path: the zip (SB3 adds ``.zip`` when missing, and so does this)
    :param device: where the tensors are loaded
    :param trusted: decode the pickled parts with cloudpickle (SB3's behaviour) instead of the allow-list
    :param custom_objects: values that replace entries of ``data`` without decoding them (as in SB3)
    :param decode_data: decode the ``data`` member (``set_parameters`` only needs the tensors)
    """

    REQUIRED = ("data", "policy.pth")

    def __init__(
        self,
        path: PathOrFile,
        device: th.device | str = "cpu",
        trusted: bool = False,
        custom_objects: dict[str, Any] | None = None,
        decode_data: bool = True,
    ):
        self.path = path
        self.raw = read_bytes(path, ".zip")
        self.custom_objects = dict(custom_objects or {})
        self.params: dict[str, Any] = {}
        self.entries: dict[str, Any] = {}  # the JSON (not pickled) entries of ``data``
        self.pytorch_variables: dict[str, Any] | None = None
        try:
            archive = zipfile.ZipFile(io.BytesIO(self.raw))
        except (zipfile.BadZipFile, OSError, EOFError) as error:
            raise ModelLoadError(path, "zip", f"it is not a valid zip file ({error}); it may be truncated.") from error
        with archive:
            names = archive.namelist()
            for member in self.REQUIRED:
                if member not in names:
                    raise ModelLoadError(path, member, "this member is missing: the file is incomplete.")
            # only what SB3's load uses: the data and the tensor files (an unknown member is never inflated)
            needed = [name for name in names if name == "data" or os.path.splitext(name)[1] == ".pth"]
            members = {name: self._read_member(archive, name) for name in needed}
        self.data = self._decode_data(members["data"], trusted) if decode_data else {}
        for name, content in members.items():
            if os.path.splitext(name)[1] == ".pth":
                self._load_tensors(name, content, device)

    def _read_member(self, archive: zipfile.ZipFile, name: str) -> bytes:
        size = archive.getinfo(name).file_size
        if size > MAX_MEMBER_BYTES:
            raise ModelLoadError(
                self.path,
                name,
                f"this member declares {size} bytes, more than the limit of {MAX_MEMBER_BYTES} "
                "(sb3_maxent.common.serialization.MAX_MEMBER_BYTES); it was not inflated.",
            )
        try:
            return archive.read(name)  # checks the member's CRC-32: a flipped byte fails here
        except (zipfile.BadZipFile, OSError, EOFError, ValueError, RuntimeError) as error:
            raise ModelLoadError(self.path, name, f"this member is damaged ({error}).") from error

    def _decode_data(self, content: bytes, trusted: bool) -> dict[str, Any]:
        """The JSON ``data`` member, each pickled entry decoded by :func:`safe_loads`."""
        try:
            entries = json.loads(content.decode())
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise ModelLoadError(self.path, "data", f"it is not valid JSON ({error}).") from error
        if not isinstance(entries, dict):
            raise ModelLoadError(self.path, "data", "it is not a JSON object.")
        self.entries = {k: v for k, v in entries.items() if not (isinstance(v, dict) and ":serialized:" in v)}
        # gamma "0.99" or batch_size 0 would fail later in learn, bare (SB3 itself allows batch > buffer)
        message = range_error(self.entries, relations=False)
        if message is not None:
            key = next((k for k in self.entries if message.startswith(f"{k} ")), "hyperparameters")
            raise ModelLoadError(self.path, f"data/{key}", f"the saved value is not valid: {message}.")
        decoded = {}
        for key, item in entries.items():
            if key in self.custom_objects or not (isinstance(item, dict) and ":serialized:" in item):
                continue
            part = f"data/{key}"
            try:
                raw = base64.b64decode(str(item[":serialized:"]).encode(), validate=True)
            except (binascii.Error, ValueError) as error:
                raise ModelLoadError(self.path, part, f"the base64 encoding is damaged ({error}).") from error
            decoded[key] = safe_loads(raw, self.path, part, trusted)
        return decoded

    def _load_tensors(self, name: str, content: bytes, device: th.device | str) -> None:
        try:
            value = th.load(io.BytesIO(content), map_location=device, weights_only=True)
        except Exception as error:  # torch raises many types for damaged or refused files
            raise ModelLoadError(self.path, name, f"the tensors cannot be read ({error}).") from error
        check_finite_tensors(value, self.path, name)
        if name in ("pytorch_variables.pth", "tensors.pth"):
            self.pytorch_variables = value
        else:
            self.params[os.path.splitext(name)[0]] = value

    def sb3_custom_objects(self) -> dict[str, Any]:
        """``custom_objects`` for SB3's ``load``: every pickled entry already decoded, so SB3 unpickles none."""
        return {**self.data, **self.custom_objects}


def _safe_getattr(obj: Any, name: str) -> Any:
    """``getattr`` as SB3's policy files use it (``getattr(BasePolicy, "_dummy_schedule")``, the saved
    ``lr_schedule``), and nothing else: pickle's ``getattr`` can otherwise reach any attribute of any object."""
    from stable_baselines3.common.policies import BasePolicy

    if isinstance(obj, type) and issubclass(obj, BasePolicy) and name == "_dummy_schedule":
        return getattr(obj, name)
    raise pickle.UnpicklingError(f"getattr({obj!r}, {name!r}) is not allowed")


def _torch_rebuild_functions() -> dict[tuple[str, str], Any]:
    """The globals of torch's own weights-only allow-list (tensor and parameter rebuilders, ``torch.Size``, ...)."""
    from torch import _weights_only_unpickler

    allowed = {}
    for qualified, obj in _weights_only_unpickler._get_allowed_globals().items():
        module, _, name = qualified.rpartition(".")
        allowed[(module, name)] = obj
    return allowed


def _policy_unpickler_module(path: Any, part: str) -> Any:
    """A ``pickle_module`` for ``torch.load`` whose unpickler is :class:`RestrictedUnpickler`, plus torch's tensor
    rebuilders, ``_codecs.encode`` (numpy arrays pickled with protocol 2) and the one ``getattr`` SB3 stores."""
    import types

    extra = {**_torch_rebuild_functions(), ("_codecs", "encode"): __import__("_codecs").encode}
    extra[("builtins", "getattr")] = extra[("__builtin__", "getattr")] = _safe_getattr

    class PolicyUnpickler(RestrictedUnpickler):
        def __init__(self, file: io.BufferedIOBase, **kwargs: Any):
            super().__init__(file, path, part)

        def find_class(self, module: str, name: str) -> Any:
            if (module, name) in extra:
                return extra[(module, name)]
            return super().find_class(module, name)

    return types.SimpleNamespace(__name__="pickle", Unpickler=PolicyUnpickler, load=pickle.load, loads=pickle.loads)


def load_policy(policy_class: type, path: PathOrFile, device: th.device | str = "auto", trusted: bool = False) -> Any:
    """A policy saved alone (``policy.save(path)``) without running code from the file: SB3's ``BasePolicy.load``
    with :class:`RestrictedUnpickler` in place of plain pickle, the tensors checked, and the constructor arguments
    checked to be what SB3 stores.

    :param policy_class: the class to build (``cls`` of ``load``)
    :param trusted: SB3's plain ``torch.load(weights_only=False)``, only for files you made yourself
    """
    from stable_baselines3.common.policies import BasePolicy
    from stable_baselines3.common.utils import get_device

    device = get_device(device)
    if trusted:
        return BasePolicy.load.__func__(policy_class, path, device)  # type: ignore[attr-defined]
    part = "policy"
    raw = read_bytes(path, ".pth")
    try:
        saved = th.load(
            io.BytesIO(raw), map_location=device, weights_only=False, pickle_module=_policy_unpickler_module(path, part)
        )
    except ModelLoadError:
        raise
    except Exception as error:  # torch and pickle raise many types for damaged or refused files
        cause = error.__context__ if isinstance(error.__context__, ModelLoadError) else None
        if cause is not None:
            raise cause from None
        raise ModelLoadError(path, part, f"it cannot be read ({type(error).__name__}: {error}).") from error
    if not (
        isinstance(saved, dict) and isinstance(saved.get("state_dict"), dict) and isinstance(saved.get("data"), dict)
    ):
        raise ModelLoadError(path, part, "it is not a policy saved with policy.save() (no state_dict and data).")
    check_finite_tensors(saved["state_dict"], path, f"{part}/state_dict")
    data = dict(saved["data"])
    if not all(isinstance(key, str) for key in data):
        raise ModelLoadError(path, f"{part}/data", "the constructor arguments are not keyed by name.")
    try:
        policy = policy_class(**data)
        policy.load_state_dict(saved["state_dict"])
    except (TypeError, ValueError, RuntimeError, KeyError, AssertionError) as error:
        raise ModelLoadError(path, part, f"it does not build a {policy_class.__name__}: {error}") from error
    return policy.to(device)


class SafePolicyLoadMixin:
    """``load`` of a policy saved alone through :func:`load_policy` (put first among a policy's bases)."""

    @classmethod
    def load(cls, path: PathOrFile, device: th.device | str = "auto", trusted: bool = False) -> Any:
        """Load a policy saved with ``policy.save(path)``, refusing files that would run code (``trusted=True``:
        SB3's plain ``torch.load``, only for files you made yourself).

        :raises ModelLoadError: for damaged files and files that name anything off the allow-list
        """
        return load_policy(cls, path, device, trusted)


def _check_statistics_shapes(wrapper: Any, venv: Any, path: Any, part: str) -> None:
    """The observation statistics have the env's observation shapes (numpy would broadcast a (1,) mean silently)."""
    from gymnasium import spaces

    if not getattr(wrapper, "norm_obs", False):
        return
    space = venv.observation_space
    if isinstance(space, spaces.Dict):
        keys = wrapper.norm_obs_keys or list(space.spaces)
        shapes = {key: space.spaces[key].shape for key in keys if key in space.spaces}
        if set(shapes) != set(keys) or not isinstance(wrapper.obs_rms, dict):
            raise ModelLoadError(path, part, f"it normalizes the keys {keys}; the env has {list(space.spaces)}.")
        pairs = [(f"obs_rms/{key}", wrapper.obs_rms.get(key), shape) for key, shape in shapes.items()]
    else:
        pairs = [("obs_rms", wrapper.obs_rms, space.shape)]
    for name, rms, shape in pairs:
        if rms is None or np.shape(rms.mean) != tuple(shape):
            found = None if rms is None else np.shape(rms.mean)
            raise ModelLoadError(
                path, f"{part}/{name}", f"the statistics have shape {found}, the env's observations {shape}."
            )


def load_vec_normalize(path: PathOrFile, venv: Any, trusted: bool = False) -> Any:
    """``VecNormalize.load(path, venv)`` through the allow-list unpickler, with its statistics checked.

    :param path: the ``vecnormalize.pkl`` file
    :param venv: the ``VecEnv`` to wrap
    :param trusted: unpickle with cloudpickle (only for files you made yourself: it can run code)
    :return: the ``VecNormalize`` wrapper around ``venv``
    :raises ModelLoadError: if the file is damaged, holds something else, has non-finite statistics or
        statistics for observations of another shape
    """
    from stable_baselines3.common.running_mean_std import RunningMeanStd
    from stable_baselines3.common.vec_env import VecNormalize

    part = "VecNormalize statistics"
    wrapper = load_pickle(path, part, trusted)
    if not isinstance(wrapper, VecNormalize):
        raise ModelLoadError(path, part, f"the file holds a {type(wrapper).__name__}, not a VecNormalize.")
    statistics = {"ret_rms": getattr(wrapper, "ret_rms", None)}
    obs_rms = getattr(wrapper, "obs_rms", None)
    statistics.update(
        {f"obs_rms/{k}": v for k, v in obs_rms.items()} if isinstance(obs_rms, dict) else {"obs_rms": obs_rms}
    )
    for name, rms in statistics.items():
        if not isinstance(rms, RunningMeanStd):
            raise ModelLoadError(path, f"{part}/{name}", "the running statistics are missing.")
        if not (np.isfinite(rms.mean).all() and np.isfinite(rms.var).all() and np.isfinite(rms.count)):
            raise ModelLoadError(path, f"{part}/{name}", "the running statistics contain NaN or inf values.")
        if np.shape(rms.mean) != np.shape(rms.var) or (np.asarray(rms.var) < 0).any() or not rms.count > 0:
            raise ModelLoadError(
                path, f"{part}/{name}", "the running statistics need mean and var of one shape, var >= 0, count > 0."
            )
    _check_statistics_shapes(wrapper, venv, path, part)
    wrapper.venv = None  # set_venv refuses a wrapper that already has one
    try:
        wrapper.set_venv(venv)
    except (ValueError, AssertionError, AttributeError) as error:
        raise ModelLoadError(path, part, f"it does not fit this env: {error}") from error
    return wrapper
