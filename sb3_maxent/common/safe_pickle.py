"""A pickle reader that builds data and nothing else: an interpreter over :func:`pickletools.genops`.

Python's ``pickle.Unpickler`` runs the file's instructions against live objects: ``REDUCE`` calls what the file
names, ``BUILD`` calls ``__setstate__`` or sets attributes on whatever is on the stack (a class included), and
``APPENDS``/``SETITEMS`` call ``extend``/``__setitem__`` of any object. An allow-list in ``find_class`` cannot make
that safe: a file that may touch an allowed class can change what the allow-list means while it is read.

This module never hands the file to pickle's machinery. It reads the opcode stream with :mod:`pickletools` (which
only decodes) and keeps its own stack and memo, and:

- builds plain data itself: ``None``, booleans, ints, floats, strings, bytes, tuples, lists, dicts, sets;
- resolves a global only through :data:`TABLE`, a fixed table of exact ``(module, name)`` pairs, each either a
  *value* (a class the data may name, such as a policy class or ``torch.nn.ReLU``, never called and never changed)
  or a *builder*: a function of this module that checks its arguments' types and sizes and then makes the object
  from that plain description (``numpy.dtype``, arrays, generators, spaces, schedules, buffers, tensors, ...);
- applies ``BUILD``, ``APPEND(S)``, ``SETITEM(S)`` and ``ADDITEMS`` only to containers it made, or to an object a
  builder of this load is still making (the builder reads the state as data); on anything else they are refused;
- charges what it makes against a :class:`Budget` of bytes before making it, and limits nesting depth.

Nothing registered at run time widens the table except :func:`add_safe_globals`, which adds *values* only (a
class of the user's that the data names, such as a features extractor class): no file can call or change them.
"""

from __future__ import annotations

import collections
import io
import math
import pickletools
import zipfile
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
import torch as th

#: Containers nested deeper than this are refused (deeper data breaks ``deepcopy``, ``repr`` and ``==`` later).
MAX_DEPTH = 100
#: Objects the data may expand to, counted as a tree (an object referred to n times counts n times): shared
#: references cannot make a small file into a structure that takes exponential time to walk.
MAX_NODES = 10_000_000
#: What a container, or an object a builder makes, is charged (bytes) before its elements: an empty list and the
#: reader's record of it take about 200.
CONTAINER_BYTES = 256
#: What one element of a container, an int or a memo entry is charged (bytes), beyond its own data.
ELEMENT_BYTES = 16
#: Dimensions of an array or tensor, at most (numpy's own limit is 64).
MAX_NDIM = 32


class PickleRefused(ValueError):
    """The data asks for something this reader does not build, or is damaged. Callers turn it into
    :class:`~sb3_maxent.common.serialization.ModelLoadError` with the file and part."""


class Budget:
    """Bytes that a load may still make. One budget covers a whole file: an archive's members, nested archives and
    everything built from them. :meth:`take` is called before each allocation."""

    def __init__(self, limit: int, what: str = "the file"):
        self.limit, self.left, self.what = int(limit), int(limit), what

    def take(self, n: int, thing: str) -> None:
        if n < 0 or n > self.left:
            raise PickleRefused(
                f"{thing} would need {n:,} bytes; {self.what} may use at most {self.limit:,} bytes in all "
                f"(sb3_maxent.common.serialization.MAX_LOAD_BYTES), so it was not made"
            )
        self.left -= n


# --- argument checks --------------------------------------------------------------------------------------------


def _fail(message: str) -> PickleRefused:
    return PickleRefused(message)


def _refuse(message: str) -> Any:
    raise PickleRefused(message)


def _int(value: Any, what: str, low: int | None = None, high: int | None = None) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise _fail(f"{what} must be an int, not {type(value).__name__}")
    value = int(value)
    if (low is not None and value < low) or (high is not None and value > high):
        raise _fail(f"{what} = {value} is outside [{low}, {high}]")
    return value


def _float(value: Any, what: str, finite: bool = True) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise _fail(f"{what} must be a number, not {type(value).__name__}")
    value = float(value)
    if finite and not math.isfinite(value):
        raise _fail(f"{what} = {value} is not finite")
    return value


def _bool(value: Any, what: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise _fail(f"{what} must be a bool, not {type(value).__name__}")
    return bool(value)


def _str(value: Any, what: str, choices: Iterable[str] | None = None, max_len: int = 256) -> str:
    if not isinstance(value, str) or len(value) > max_len:
        raise _fail(f"{what} must be a string of at most {max_len} characters")
    if choices is not None and value not in choices:
        raise _fail(f"{what} = {value!r} is not one of {sorted(choices)}")
    return value


def _shape(value: Any, what: str) -> tuple[int, ...]:
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        value = (value,)
    if not isinstance(value, (tuple, list)) or len(value) > MAX_NDIM:
        raise _fail(f"{what} must be a tuple of at most {MAX_NDIM} ints")
    return tuple(_int(v, f"{what}[{i}]", 0, 1 << 48) for i, v in enumerate(value))


def _count(shape: tuple[int, ...], what: str) -> int:
    n = 1
    for size in shape:
        n *= size
        if n > 1 << 48:
            raise _fail(f"{what} of shape {shape} is too large")
    return n


def _optional(check: Callable[[Any, str], Any]) -> Callable[[Any, str], Any]:
    return lambda value, what: None if value is None else check(value, what)


def _instance(*types: type) -> Callable[[Any, str], Any]:
    def check(value: Any, what: str) -> Any:
        if type(value) not in types:
            names = " or ".join(t.__name__ for t in types)
            raise _fail(f"{what} must be a {names}, not {type(value).__name__}")
        return value

    return check


def _plain(value: Any, what: str, depth: int = 0) -> Any:
    """Plain data only: numbers, strings, bytes, None and containers of them (numpy scalars and arrays too)."""
    if depth > MAX_DEPTH:
        raise _fail(f"{what} is nested too deeply")
    if value is None or isinstance(value, (bool, int, float, complex, str, bytes, np.generic, np.ndarray)):
        if isinstance(value, np.ndarray) and value.dtype == object:
            raise _fail(f"{what} holds an object array")
        return value
    if isinstance(value, (list, tuple, set, frozenset)):
        for item in value:
            _plain(item, what, depth + 1)
        return value
    if isinstance(value, dict):
        for key, item in value.items():
            _plain(key, what, depth + 1)
            _plain(item, what, depth + 1)
        return value
    raise _fail(f"{what} must be plain data, not {type(value).__name__}")


# --- numpy -------------------------------------------------------------------------------------------------------

#: dtypes an array, a scalar or a space may have: booleans and numbers, each in a byte order
_DTYPE_CODES = frozenset({"b1", "i1", "i2", "i4", "i8", "u1", "u2", "u4", "u8", "f2", "f4", "f8", "c8", "c16"})


class _Pending:
    """An object a builder is still making: it takes the file's ``BUILD`` state, items or key-value pairs as data,
    and becomes its value when it is first used (or at ``BUILD``)."""

    def __init__(self, name: str, finish: Callable[[Any, list, list], Any]):
        self.name, self._finish = name, finish
        self.state: Any = None
        self.items: list = []
        self.pairs: list = []
        self.done = False
        self.value: Any = None

    def resolve(self) -> Any:
        if not self.done:
            self.done = True
            try:
                self.value = self._finish(self.state, self.items, self.pairs)
            except PickleRefused:
                raise
            except (TypeError, ValueError, OverflowError, IndexError, KeyError, RuntimeError, AttributeError) as error:
                # the constructor the builder called refused what the file describes
                reason = f"a {self.name} cannot be made from this data ({type(error).__name__}: {error})"
                raise PickleRefused(reason) from None
        return self.value


def _np_dtype(code: Any, align: Any = False, copy: Any = True) -> _Pending:
    code = _str(code, "dtype", max_len=8)
    if code in ("O4", "O8"):  # numpy writes the object dtype with its pointer size
        code = "O"
    bare = code[1:] if code[:1] in ("<", ">", "|", "=") else code  # at most one byte-order mark
    if code != "O" and bare not in _DTYPE_CODES:
        raise _fail(f"dtype {code!r} is not a boolean or numeric dtype")

    def finish(state: Any, items: list, pairs: list) -> np.dtype:
        order = "="
        if state is not None:
            if not (isinstance(state, tuple) and len(state) >= 2):
                raise _fail("the dtype's state is not a tuple")
            order = _str(state[1], "the dtype's byte order", {"<", ">", "|", "="})
            if any(field is not None for field in state[2:5]):
                raise _fail("structured dtypes are not read")
        dtype = np.dtype(code)
        return dtype if order in ("|", "=") or dtype.itemsize == 1 else dtype.newbyteorder(order)

    return _Pending("numpy.dtype", finish)


def _check_dtype(dtype: Any, what: str, allow_object: bool = False) -> np.dtype:
    if not isinstance(dtype, np.dtype) or (dtype.kind not in "biufc" and not (allow_object and dtype.kind == "O")):
        raise _fail(f"{what} must be a boolean or numeric numpy dtype")
    return dtype


def _array_from_bytes(raw: Any, dtype: np.dtype, shape: tuple[int, ...], order: str, budget: Budget) -> np.ndarray:
    if not isinstance(raw, (bytes, bytearray)):
        raise _fail(f"an array's data must be bytes, not {type(raw).__name__}")
    count = _count(shape, "an array")
    if len(raw) != count * dtype.itemsize:
        raise _fail(f"an array of shape {shape} and dtype {dtype} needs {count * dtype.itemsize} bytes, got {len(raw)}")
    if isinstance(raw, bytes):
        budget.take(len(raw), "an array")  # a copy: numpy's view of bytes is read-only
        raw = bytearray(raw)
    return np.frombuffer(raw, dtype=dtype).reshape(shape, order="F" if order == "F" else "C")


def _np_frombuffer(budget: Budget) -> Callable[..., np.ndarray]:
    def build(raw: Any, dtype: Any, shape: Any, order: Any = "C") -> np.ndarray:
        dtype = _check_dtype(dtype, "an array's dtype")
        return _array_from_bytes(
            raw, dtype, _shape(shape, "an array's shape"), _str(order, "order", {"C", "F"}), budget
        )

    return build


def _np_reconstruct(budget: Budget) -> Callable[..., _Pending]:
    def build(cls: Any, shape: Any, typecode: Any) -> _Pending:
        if cls is not np.ndarray:
            raise _fail("only numpy.ndarray is rebuilt")

        def finish(state: Any, items: list, pairs: list) -> np.ndarray:
            if not (isinstance(state, tuple) and len(state) == 5):
                raise _fail("an array's state must be (version, shape, dtype, fortran, data)")
            _, shape_, dtype, fortran, data = state
            shape_ = _shape(shape_, "an array's shape")
            dtype = _check_dtype(dtype, "an array's dtype", allow_object=True)
            order = "F" if _bool(fortran, "an array's order") else "C"
            if dtype.kind != "O":
                return _array_from_bytes(data, dtype, shape_, order, budget)
            if not isinstance(data, list) or len(data) != _count(shape_, "an array"):
                raise _fail("an object array's data must be a list of its items")
            budget.take(len(data) * ELEMENT_BYTES, "an object array")
            array = np.empty(len(data), dtype=object)
            for i, item in enumerate(data):
                array[i] = _plain(item, "an object array's item")
            return array.reshape(shape_, order=order)

        return _Pending("numpy.ndarray", finish)

    return build


def _np_scalar(dtype: Any, raw: Any = None) -> Any:
    dtype = _check_dtype(dtype, "a scalar's dtype")
    if not isinstance(raw, (bytes, bytearray)) or len(raw) != dtype.itemsize:
        raise _fail(f"a {dtype} scalar needs {dtype.itemsize} bytes")
    return np.frombuffer(bytes(raw), dtype=dtype)[0]


_BIT_GENERATORS = {name: getattr(np.random, name) for name in ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")}


def _seed_sequence_ctor(cls: Any, checksum: Any = None, state: Any = None) -> _Pending:
    if cls is not np.random.SeedSequence:
        raise _fail("only numpy.random.SeedSequence is rebuilt")

    def finish(state_: Any, items: list, pairs: list) -> np.random.SeedSequence:
        state_ = state if state_ is None else state_
        if not (isinstance(state_, tuple) and len(state_) == 5):
            raise _fail("a SeedSequence's state must be (entropy, n_children_spawned, pool, pool_size, spawn_key)")
        entropy, spawned, _pool, pool_size, spawn_key = state_
        entropy_values = entropy if isinstance(entropy, (list, tuple)) else [entropy]
        if len(entropy_values) > 64:
            raise _fail("a SeedSequence's entropy has more than 64 words")
        for value in entropy_values:
            if value is not None and (_int(value, "a SeedSequence's entropy", 0).bit_length() > 4096):
                raise _fail("a SeedSequence's entropy is larger than 4096 bits")
        if not isinstance(spawn_key, tuple) or len(spawn_key) > 64:
            raise _fail("a SeedSequence's spawn key must be a tuple of at most 64 ints")
        return np.random.SeedSequence(
            entropy if not isinstance(entropy, tuple) else list(entropy),
            spawn_key=tuple(_int(v, "a spawn key", 0, (1 << 64) - 1) for v in spawn_key),
            pool_size=_int(pool_size, "a SeedSequence's pool_size", 4, 64),
            n_children_spawned=_int(spawned, "n_children_spawned", 0, 1 << 62),
        )

    return _Pending("numpy.random.SeedSequence", finish)


def _check_bit_generator_state(name: str, state: Any) -> dict:
    if not isinstance(state, dict) or state.get("bit_generator") != name or not isinstance(state.get("state"), dict):
        raise _fail(f"the {name} state is not the dict numpy writes")
    inner = state["state"]
    for key, value in inner.items():
        _str(key, f"a {name} state key", max_len=32)
        if isinstance(value, np.ndarray):
            if value.size > 1024 or value.dtype.kind not in "ui":
                raise _fail(f"the {name} state's {key} array is not numpy's")
        else:
            _int(value, f"the {name} state's {key}", 0, (1 << 256) - 1)
    for key, value in state.items():
        if key not in ("bit_generator", "state"):
            if isinstance(value, np.ndarray):
                if value.size > 1024:
                    raise _fail(f"the {name} state's {key} array is too large")
            else:
                _float(value, f"the {name} state's {key}") if isinstance(value, float) else _int(value, key, 0)
    return state


def _bit_generator_ctor(kind: Any = "MT19937") -> _Pending:
    name = kind if isinstance(kind, str) else getattr(kind, "__name__", None)
    if name not in _BIT_GENERATORS or (not isinstance(kind, str) and kind is not _BIT_GENERATORS[name]):
        raise _fail(f"bit generator {kind!r} is not one of numpy's {sorted(_BIT_GENERATORS)}")

    def finish(state: Any, items: list, pairs: list) -> np.random.BitGenerator:
        seed_seq = None
        if isinstance(state, tuple):
            if len(state) != 2 or not isinstance(state[1], (np.random.SeedSequence, type(None))):
                raise _fail("a bit generator's state must be (state, seed sequence)")
            state, seed_seq = state
        generator = _BIT_GENERATORS[name](seed_seq if seed_seq is not None else 0)
        if state is not None:
            try:
                generator.state = _check_bit_generator_state(name, state)
            except (TypeError, ValueError, KeyError) as error:
                raise _fail(f"the {name} state is not valid ({error})") from None
        return generator

    return _Pending("numpy bit generator", finish)


def _generator_ctor(bit_generator: Any = "MT19937", *rest: Any) -> Any:
    if isinstance(bit_generator, str):
        bit_generator = _bit_generator_ctor(bit_generator)  # older numpy: the state follows as BUILD
        return _Pending("numpy.random.Generator", lambda s, i, p: np.random.Generator(_finish_with(bit_generator, s)))
    if not isinstance(bit_generator, np.random.BitGenerator) or type(bit_generator) not in _BIT_GENERATORS.values():
        raise _fail("a Generator needs one of numpy's bit generators")
    return np.random.Generator(bit_generator)


def _finish_with(pending: _Pending, state: Any) -> Any:
    pending.state = state
    return pending.resolve()


# --- the standard library and torch ------------------------------------------------------------------------------


def _deque(iterable: Any = (), maxlen: Any = None) -> _Pending:
    if maxlen is not None:
        maxlen = _int(maxlen, "a deque's maxlen", 0, 1 << 40)
    if not isinstance(iterable, (list, tuple)):
        raise _fail("a deque is made from a list")
    first = list(iterable)
    return _Pending("collections.deque", lambda state, items, pairs: collections.deque(first + items, maxlen))


def _ordered_dict(items: Any = ()) -> _Pending:
    if items not in ((), []):
        raise _fail("an OrderedDict is made empty and then filled")

    def finish(state: Any, items_: list, pairs: list) -> collections.OrderedDict:
        result = collections.OrderedDict(pairs)
        if state is not None:  # torch's state dicts carry the modules' versions as ``_metadata``
            if not (isinstance(state, dict) and set(state) <= {"_metadata"}):
                raise _fail("an OrderedDict's only attribute may be _metadata")
            if "_metadata" in state:
                result._metadata = _plain(state["_metadata"], "_metadata")  # type: ignore[attr-defined]
        return result

    return _Pending("collections.OrderedDict", finish)


def _set(items: Any = ()) -> set:
    if not isinstance(items, (list, tuple)):
        raise _fail("a set is made from a list")
    return set(items)


def _frozenset(items: Any = ()) -> frozenset:
    return frozenset(_set(items))


def _bytearray(source: Any = b"", *rest: Any) -> bytearray:
    if not isinstance(source, (bytes, bytearray)) or rest:
        raise _fail("a bytearray is made from bytes only")
    return bytearray(source)


def _codecs_encode(budget: Budget) -> Callable[..., bytes]:
    def build(text: Any, encoding: Any = "utf-8", *rest: Any) -> bytes:
        """Protocol 2's bytes: ``_codecs.encode(text, "latin1")``."""
        if not isinstance(text, str) or encoding not in ("latin1", "latin-1") or rest:
            raise _fail("_codecs.encode is read for latin-1 bytes only")
        budget.take(len(text), "bytes")
        return text.encode("latin1")

    return build


_DEVICE_TYPES = frozenset({"cpu", "cuda", "mps", "xpu", "meta"})


def _torch_device(kind: Any, index: Any = None) -> th.device:
    kind = _str(kind, "a device", max_len=16)
    base, _, number = kind.partition(":")
    if base not in _DEVICE_TYPES or (number and not number.isdigit()):
        raise _fail(f"device {kind!r} is not one of {sorted(_DEVICE_TYPES)}")
    if index is not None:
        return th.device(base, _int(index, "a device index", 0, 1 << 16))
    return th.device(kind)


_STORAGE_DTYPES = {
    "DoubleStorage": th.float64,
    "FloatStorage": th.float32,
    "HalfStorage": th.float16,
    "BFloat16Storage": th.bfloat16,
    "LongStorage": th.int64,
    "IntStorage": th.int32,
    "ShortStorage": th.int16,
    "CharStorage": th.int8,
    "ByteStorage": th.uint8,
    "BoolStorage": th.bool,
}


class _StorageType:
    """``torch.FloatStorage`` and the like, as the data names them: only a dtype."""

    def __init__(self, name: str):
        self.name, self.dtype = name, _STORAGE_DTYPES[name]


class _Storage:
    def __init__(self, data: th.Tensor):
        self.data = data  # 1-d, its numel the storage's


def _rebuild_tensor(storage: Any, offset: Any, size: Any, stride: Any, requires_grad: Any = False, *rest: Any):
    if not isinstance(storage, _Storage):
        raise _fail("a tensor must be rebuilt from a storage of this file")
    size, stride = _shape(size, "a tensor's size"), _shape(stride, "a tensor's stride")
    offset = _int(offset, "a tensor's storage offset", 0)
    if len(size) != len(stride):
        raise _fail("a tensor's size and stride differ in length")
    if rest and not (rest[0] in ((), {}) or (isinstance(rest[0], dict) and not rest[0])):
        raise _fail("tensors with backward hooks are not read")
    numel = storage.data.numel()
    if 0 not in size:
        last = offset + sum((n - 1) * s for n, s in zip(size, stride, strict=True))
        if last >= numel:
            raise _fail(f"a tensor of size {size} reaches element {last} of a storage of {numel}")
    elif offset > numel:
        raise _fail("a tensor's storage offset is past its storage")
    if _count(size, "a tensor") > numel:
        # a view with more elements than its storage (stride 0): every later operation would materialise it
        raise _fail(f"a tensor of size {size} views a storage of {numel} elements")
    tensor = storage.data.as_strided(size, stride, offset)
    tensor.requires_grad_(_bool(requires_grad, "requires_grad") and tensor.is_floating_point())
    return tensor


def _rebuild_parameter(data: Any, requires_grad: Any, hooks: Any = None, *rest: Any) -> th.nn.Parameter:
    if not isinstance(data, th.Tensor) or (hooks not in (None, {}) and not (isinstance(hooks, dict) and not hooks)):
        raise _fail("a parameter must be rebuilt from a tensor of this file, without hooks")
    return th.nn.Parameter(data.detach(), requires_grad=_bool(requires_grad, "requires_grad"))


def _torch_size(dims: Any = ()) -> th.Size:
    return th.Size(_shape(dims, "a torch.Size"))


# --- gymnasium, SB3 and the package ------------------------------------------------------------------------------


def _state_dict(state: Any, name: str, required: Iterable[str] = ()) -> dict:
    """The ``BUILD`` state of a plain class: its ``__dict__`` (optionally with empty slots), checked for names."""
    if isinstance(state, tuple) and len(state) == 2 and state[1] in (None, {}):
        state = state[0]
    if not isinstance(state, dict) or not all(isinstance(key, str) for key in state):
        raise _fail(f"a {name}'s state must be a dict of its attributes")
    missing = [key for key in required if key not in state]
    if missing:
        raise _fail(f"a {name}'s state lacks {missing}")
    return state


def _generator_or_none(value: Any, what: str) -> np.random.Generator | None:
    if value is not None and not isinstance(value, np.random.Generator):
        raise _fail(f"{what} must be a numpy Generator")
    return value


def _finish_space(space: Any, state: dict) -> Any:
    space._np_random = _generator_or_none(state.get("_np_random"), "a space's generator")
    return space


def _array(value: Any, what: str, kinds: str = "biuf") -> np.ndarray:
    if not isinstance(value, np.ndarray):
        raise _fail(f"{what} must be a numpy array, not {type(value).__name__}")
    if value.dtype.kind not in kinds:
        raise _fail(f"{what} has dtype {value.dtype}, not a numeric one")
    return value


def _space(value: Any, what: str) -> Any:
    import gymnasium.spaces as gs

    if type(value) not in (gs.Box, gs.Discrete, gs.MultiDiscrete, gs.MultiBinary, gs.Dict, gs.Tuple):
        raise _fail(f"{what} must be a gymnasium space")
    return value


def _gym_error(name: str, build: Callable[[], Any]) -> Any:
    try:
        return build()
    except (TypeError, ValueError, AssertionError, OverflowError) as error:
        raise _fail(f"the {name} is not valid ({error})") from None


def _box(state: Any, items: list, pairs: list) -> Any:
    from gymnasium.spaces import Box

    state = _state_dict(state, "Box", ("low", "high", "dtype"))
    low, high = _array(state["low"], "Box.low"), _array(state["high"], "Box.high")
    dtype = _check_dtype(state["dtype"], "Box.dtype")
    shape = _shape(state.get("_shape", low.shape), "Box.shape")
    if low.shape != shape or high.shape != shape:
        raise _fail(f"Box.low {low.shape} and Box.high {high.shape} must have the shape {shape}")
    return _finish_space(_gym_error("Box", lambda: Box(low=low, high=high, shape=shape, dtype=dtype)), state)


def _discrete(state: Any, items: list, pairs: list) -> Any:
    from gymnasium.spaces import Discrete

    state = _state_dict(state, "Discrete", ("n",))
    n, start = _int(state["n"], "Discrete.n", 1), _int(state.get("start", 0), "Discrete.start")
    dtype = _check_dtype(state.get("dtype", np.dtype(np.int64)), "Discrete.dtype")
    return _finish_space(_gym_error("Discrete", lambda: Discrete(n, start=start, dtype=dtype.type)), state)


def _multi_discrete(state: Any, items: list, pairs: list) -> Any:
    from gymnasium.spaces import MultiDiscrete

    state = _state_dict(state, "MultiDiscrete", ("nvec",))
    nvec = _array(state["nvec"], "MultiDiscrete.nvec", "iu")
    start = state.get("start")
    start = None if start is None else _array(start, "MultiDiscrete.start", "iu")
    dtype = _check_dtype(state.get("dtype", np.dtype(np.int64)), "MultiDiscrete.dtype")
    space = _gym_error("MultiDiscrete", lambda: MultiDiscrete(nvec, dtype=dtype.type, start=start))
    return _finish_space(space, state)


def _multi_binary(state: Any, items: list, pairs: list) -> Any:
    from gymnasium.spaces import MultiBinary

    state = _state_dict(state, "MultiBinary", ("n",))
    n = state["n"]
    n = _array(n, "MultiBinary.n", "iu") if isinstance(n, np.ndarray) else _shape(n, "MultiBinary.n")
    return _finish_space(_gym_error("MultiBinary", lambda: MultiBinary(n)), state)


def _dict_space(state: Any, items: list, pairs: list) -> Any:
    from gymnasium.spaces import Dict

    state = _state_dict(state, "Dict space", ("spaces",))
    spaces = state["spaces"]
    if not isinstance(spaces, dict) or not all(isinstance(key, str) for key in spaces):
        raise _fail("a Dict space's spaces must be a dict keyed by name")
    checked = {key: _space(value, f"Dict space[{key!r}]") for key, value in spaces.items()}
    return _finish_space(_gym_error("Dict space", lambda: Dict(checked)), state)


def _tuple_space(state: Any, items: list, pairs: list) -> Any:
    from gymnasium.spaces import Tuple

    state = _state_dict(state, "Tuple space", ("spaces",))
    spaces = state["spaces"]
    if not isinstance(spaces, (tuple, list)):
        raise _fail("a Tuple space's spaces must be a tuple")
    checked = [_space(value, f"Tuple space[{i}]") for i, value in enumerate(spaces)]
    return _finish_space(_gym_error("Tuple space", lambda: Tuple(checked)), state)


def _constant_schedule(state: Any, items: list, pairs: list) -> Any:
    from stable_baselines3.common.utils import ConstantSchedule

    return ConstantSchedule(_float(_state_dict(state, "ConstantSchedule", ("val",))["val"], "ConstantSchedule.val"))


def _linear_schedule(state: Any, items: list, pairs: list) -> Any:
    from stable_baselines3.common.utils import LinearSchedule

    state = _state_dict(state, "LinearSchedule", ("start", "end", "end_fraction"))
    values = [_float(state[key], f"LinearSchedule.{key}") for key in ("start", "end", "end_fraction")]
    return LinearSchedule(*values)


def _schedule(value: Any, what: str) -> Any:
    from stable_baselines3.common.utils import ConstantSchedule, FloatSchedule, LinearSchedule

    from sb3_maxent.common.schedules import AnnealedValue

    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return _float(value, what)
    if type(value) not in (ConstantSchedule, LinearSchedule, FloatSchedule, AnnealedValue):
        raise _fail(f"{what} must be one of SB3's schedules")
    return value


def _float_schedule(state: Any, items: list, pairs: list) -> Any:
    from stable_baselines3.common.utils import FloatSchedule

    inner = _schedule(_state_dict(state, "FloatSchedule", ("value_schedule",))["value_schedule"], "value_schedule")
    return FloatSchedule(inner)


def _annealed_value(state: Any, items: list, pairs: list) -> Any:
    from sb3_maxent.common.schedules import AnnealedValue

    state = _state_dict(state, "AnnealedValue", ("start", "end"))
    kinds = {"lin", "exp", "cos", "const"}
    return _gym_error(
        "AnnealedValue",
        lambda: AnnealedValue(
            _float(state["start"], "AnnealedValue.start"),
            _float(state["end"], "AnnealedValue.end"),
            _float(state.get("fraction", 1.0), "AnnealedValue.fraction"),
            _str(state.get("kind", "lin"), "AnnealedValue.kind", kinds),
        ),
    )


def _enum(cls_path: tuple[str, str]) -> Callable[[Any], Any]:
    def build(value: Any) -> Any:
        cls = _resolve_value(*cls_path)
        try:
            return cls(value if isinstance(value, (str, int)) and not isinstance(value, bool) else None)
        except ValueError:
            raise _fail(f"{value!r} is not a {cls.__name__}") from None

    return build


def _train_freq(frequency: Any, unit: Any) -> Any:
    from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit

    if not isinstance(unit, TrainFrequencyUnit):
        raise _fail("TrainFreq's unit must be a TrainFrequencyUnit")
    return TrainFreq(_int(frequency, "TrainFreq.frequency", 1, 1 << 40), unit)


def _running_mean_std(state: Any, items: list, pairs: list) -> Any:
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    state = _state_dict(state, "RunningMeanStd", ("mean", "var", "count"))
    mean, var = (
        _array(np.asarray(v) if isinstance(v, np.floating) else v, f"RunningMeanStd.{k}", "f")
        for k, v in (("mean", state["mean"]), ("var", state["var"]))
    )
    count = _float(state["count"], "RunningMeanStd.count")
    if mean.shape != var.shape:
        raise _fail("RunningMeanStd's mean and var must have one shape")
    if not (np.isfinite(mean).all() and np.isfinite(var).all()) or (var < 0).any() or count <= 0:
        raise _fail("the running statistics must be finite (no NaN or inf values), with var >= 0 and count > 0")
    rms = RunningMeanStd(shape=mean.shape)
    rms.mean, rms.var, rms.count = mean.astype(np.float64), var.astype(np.float64), count
    return rms


def _noise_array(value: Any, what: str) -> np.ndarray:
    value = _array(value, what, "f")
    if not np.isfinite(value).all():
        raise _fail(f"{what} must be finite")
    return value


def _normal_noise(state: Any, items: list, pairs: list) -> Any:
    from stable_baselines3.common.noise import NormalActionNoise

    state = _state_dict(state, "NormalActionNoise", ("_mu", "_sigma"))
    mu, sigma = _noise_array(state["_mu"], "the noise's mean"), _noise_array(state["_sigma"], "the noise's sigma")
    dtype = _check_dtype(state.get("_dtype", np.dtype(np.float32)), "the noise's dtype")
    return _gym_error("NormalActionNoise", lambda: NormalActionNoise(mu, sigma, dtype=dtype.type))


def _ou_noise(state: Any, items: list, pairs: list) -> Any:
    from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise

    state = _state_dict(state, "OrnsteinUhlenbeckActionNoise", ("_mu", "_sigma", "_theta", "_dt"))
    mu, sigma = _noise_array(state["_mu"], "the noise's mean"), _noise_array(state["_sigma"], "the noise's sigma")
    initial = state.get("initial_noise")
    initial = None if initial is None else _noise_array(initial, "initial_noise")
    dtype = _check_dtype(state.get("_dtype", np.dtype(np.float32)), "the noise's dtype")
    noise = _gym_error(
        "OrnsteinUhlenbeckActionNoise",
        lambda: OrnsteinUhlenbeckActionNoise(
            mu,
            sigma,
            theta=_float(state["_theta"], "theta"),
            dt=_float(state["_dt"], "dt"),
            initial_noise=initial,
            dtype=dtype.type,
        ),
    )
    previous = state.get("noise_prev")
    if previous is not None:
        noise.noise_prev = _noise_array(previous, "noise_prev")
    return noise


def _vectorized_noise(state: Any, items: list, pairs: list, budget: Budget) -> Any:
    from stable_baselines3.common.noise import ActionNoise, VectorizedActionNoise

    state = _state_dict(state, "VectorizedActionNoise", ("_base_noise", "n_envs"))
    base = state["_base_noise"]
    if not isinstance(base, ActionNoise) or isinstance(base, VectorizedActionNoise):
        raise _fail("VectorizedActionNoise's base noise must be an action noise of this file")
    n_envs = _int(state["n_envs"], "n_envs", 1, 1 << 16)
    # SB3 deep-copies the base noise once per env: charged before it does
    size = sum(value.nbytes for value in vars(base).values() if isinstance(value, np.ndarray))
    budget.take(n_envs * (size + ELEMENT_BYTES), f"VectorizedActionNoise's {n_envs} copies of its base noise")
    return _gym_error("VectorizedActionNoise", lambda: VectorizedActionNoise(base, n_envs))


def _sum_tree(state: Any, items: list, pairs: list) -> Any:
    from sb3_maxent.common.buffers import SumTree

    state = _state_dict(state, "SumTree", ("capacity", "nodes"))
    capacity = _int(state["capacity"], "SumTree.capacity", 1, 1 << 40)
    nodes = _array(state["nodes"], "SumTree.nodes", "f")
    tree = SumTree.__new__(SumTree)
    tree.capacity = capacity
    tree.first_leaf = 1 << max(1, math.ceil(math.log2(max(capacity, 2))))
    if nodes.shape != (2 * tree.first_leaf,) or not np.isfinite(nodes).all() or (nodes < 0).any():
        raise _fail(f"SumTree.nodes must be {2 * tree.first_leaf} finite priorities >= 0")
    nodes = nodes.astype(np.float64)
    if not SumTree.consistent(nodes, capacity):  # as SumTree.set leaves it
        raise _fail("SumTree.nodes must hold each inner node as the sum of its two children, and no leaf past capacity")
    tree.nodes = nodes
    return tree


def _flatten_extractor(state: Any, items: list, pairs: list) -> Any:
    from stable_baselines3.common.torch_layers import FlattenExtractor

    state = _state_dict(state, "FlattenExtractor", ("_observation_space",))
    return _gym_error("FlattenExtractor", lambda: FlattenExtractor(_space(state["_observation_space"], "its space")))


def _nature_cnn(state: Any, items: list, pairs: list, budget: Budget) -> Any:
    from gymnasium.spaces import Box
    from stable_baselines3.common.torch_layers import NatureCNN

    state = _state_dict(state, "NatureCNN", ("_observation_space", "_features_dim"))
    space = _space(state["_observation_space"], "its space")
    features = _int(state["_features_dim"], "features_dim", 1, 1 << 16)
    if not isinstance(space, Box) or len(space.shape) != 3:
        raise _fail("a NatureCNN's space must be an image Box (channels, height, width)")
    # the weights it initialises, charged before it does: three convolutions, then a linear layer of
    # n_flatten x features_dim (SB3's layers: 8x8 stride 4, 4x4 stride 2, 3x3 stride 1, 64 channels out)
    height, width = space.shape[1], space.shape[2]
    for kernel, stride in ((8, 4), (4, 2), (3, 1)):
        height, width = (height - kernel) // stride + 1, (width - kernel) // stride + 1
    n_flatten = 64 * max(height, 0) * max(width, 0)
    weights = space.shape[0] * 32 * 64 + 32 * 64 * 16 + 64 * 64 * 9 + n_flatten * features
    budget.take(4 * weights, f"a NatureCNN of {weights:,} weights")
    normalized = getattr(space, "dtype", None) != np.uint8  # SB3 does not store it: a float image is normalized
    return _gym_error("NatureCNN", lambda: NatureCNN(space, features_dim=features, normalized_image=normalized))


class _Inert:
    """A torch module inside a features extractor's state: its builder rebuilds the extractor from its space, so
    the parts are read and dropped. An inert object is plain data to nothing, so it cannot leave the load."""

    def __init__(self, name: str):
        self.name = name


def _inert(name: str) -> Callable[..., _Pending]:
    return lambda *args: _Pending(name, lambda state, items, pairs: _Inert(name))


# Buffers and VecNormalize: an instance made with ``__new__`` whose attributes are set one by one from a fixed schema
# (attribute -> check), every array then checked against the buffer's size and spaces by the loader that asked.

_INT = lambda low=0, high=1 << 48: lambda value, what: _int(value, what, low, high)  # noqa: E731
_FLOAT = lambda value, what: _float(value, what)  # noqa: E731
_ANY_ARRAY = lambda value, what: _array(value, what)  # noqa: E731


def _array_dict(value: Any, what: str) -> dict:
    if not isinstance(value, dict) or not all(
        isinstance(k, str) and isinstance(v, np.ndarray) for k, v in value.items()
    ):
        raise _fail(f"{what} must be a dict of arrays")
    return {key: _array(item, f"{what}[{key!r}]") for key, item in value.items()}


def _shape_value(value: Any, what: str) -> Any:
    if isinstance(value, dict):
        return {_str(key, what): _shape(item, what) for key, item in value.items()}
    return _shape(value, what)


def _device_value(value: Any, what: str) -> Any:
    if isinstance(value, str):
        return _torch_device(value)
    return _instance(th.device)(value, what)


_REPLAY_FIELDS: dict[str, Callable[[Any, str], Any]] = {
    "buffer_size": _INT(1),
    "observation_space": _space,
    "action_space": _space,
    "obs_shape": _shape_value,
    "action_dim": _INT(0, 1 << 20),
    "pos": _INT(),
    "full": _bool,
    "device": _device_value,
    "n_envs": _INT(1, 1 << 16),
    "optimize_memory_usage": _bool,
    "handle_timeout_termination": _bool,
    "observations": lambda v, w: _array_dict(v, w) if isinstance(v, dict) else _array(v, w),
    "next_observations": lambda v, w: _array_dict(v, w) if isinstance(v, dict) else _array(v, w),
    "actions": _ANY_ARRAY,
    "rewards": _ANY_ARRAY,
    "dones": _ANY_ARRAY,
    "timeouts": _ANY_ARRAY,
    # NStepReplayBuffer
    "n_steps": _INT(1, 10_000),
    "gamma": lambda v, w: _float(v, w) if 0.0 <= _float(v, w) <= 1.0 else _refuse(f"{w} = {v!r} is outside [0, 1]"),
    # the package's ProgressAwareReplayBuffer, EREReplayBuffer and PrioritizedReplayBuffer
    "progress_remaining": _FLOAT,
    "eta0": _FLOAT,
    "c_min": _INT(1),
    "period": lambda v, w: _str(v, w, {"rollout"}) if isinstance(v, str) else _int(v, w, 1),
    "k": _INT(),
    "sweep_length": _INT(),
    "_rows_since_sample": _INT(),
    "last_window": _INT(),
    "alpha": _FLOAT,
    "beta0": _FLOAT,
    "eps": _FLOAT,
    "max_priority": _FLOAT,
    "_sampled_since_update": _bool,
    "_warned_never_updated": _bool,
    "tree": lambda v, w: _instance(_resolve_value("sb3_maxent.common.buffers", "SumTree"))(v, w),
    # HerReplayBuffer
    "copy_info_dict": _bool,
    "goal_selection_strategy": lambda v, w: _instance(
        _resolve_value("stable_baselines3.her.goal_selection_strategy", "GoalSelectionStrategy")
    )(v, w),
    "n_sampled_goal": _INT(0, 1 << 16),
    "her_ratio": _FLOAT,
    "infos": lambda v, w: _array(v, w, "O"),
    "ep_start": _ANY_ARRAY,
    "ep_length": _ANY_ARRAY,
    "_current_ep_start": _ANY_ARRAY,
}


def _running_stats(value: Any, what: str) -> Any:
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    return _instance(RunningMeanStd)(value, what)


_VEC_NORMALIZE_FIELDS: dict[str, Callable[[Any, str], Any]] = {
    "num_envs": _INT(1, 1 << 16),
    "observation_space": _space,
    "action_space": _space,
    "render_mode": _optional(lambda v, w: _str(v, w, max_len=64)),
    "metadata": lambda v, w: _plain(v, w) if isinstance(v, dict) else _refuse(f"{w} must be a dict"),
    "norm_obs": _bool,
    "norm_reward": _bool,
    "norm_obs_keys": _optional(lambda v, w: [_str(key, w) for key in v] if isinstance(v, list) else _plain(v, w)),
    "obs_rms": lambda v, w: (
        {_str(k, w): _running_stats(x, w) for k, x in v.items()} if isinstance(v, dict) else _running_stats(v, w)
    ),
    "ret_rms": lambda v, w: _running_stats(v, w),
    "reset_infos": lambda v, w: _plain(v, w) if isinstance(v, list) else _refuse(f"{w} must be a list"),
    "_seeds": lambda v, w: _plain(v, w) if isinstance(v, list) else _refuse(f"{w} must be a list"),
    "_options": lambda v, w: _plain(v, w) if isinstance(v, list) else _refuse(f"{w} must be a list"),
    "clip_obs": _FLOAT,
    "clip_reward": _FLOAT,
    "gamma": _FLOAT,
    "epsilon": _FLOAT,
    "training": _bool,
    "old_obs": lambda v, w: v if isinstance(v, dict) else _array(v, w),
    "old_reward": _ANY_ARRAY,
}


#: attributes a class's ``__getstate__`` leaves out and its ``__setstate__`` sets (SB3's HER buffer and VecNormalize)
#: and the package's buffers' attributes that files saved by earlier versions lack
_PER_DEFAULTS = {"_sampled_since_update": False, "_warned_never_updated": False}
_SCHEMA_DEFAULTS: dict[str, dict[str, Any]] = {
    "HerReplayBuffer": {"env": None},
    "VecNormalize": {"venv": None},
    "EREReplayBuffer": {"last_window": 0},
    "PrioritizedReplayBuffer": dict(_PER_DEFAULTS),
    "PrioritizedEREReplayBuffer": {"last_window": 0, **_PER_DEFAULTS},
}


#: attributes each schema class needs (the others default or are optional): a file without one is refused, since
#: a missing attribute breaks the object later (VecNormalize's __getattr__ recurses on one)
_REPLAY_REQUIRED = (
    "buffer_size",
    "observation_space",
    "action_space",
    "obs_shape",
    "action_dim",
    "pos",
    "full",
    "device",
    "n_envs",
    "optimize_memory_usage",
    "handle_timeout_termination",
    "observations",
    "actions",
    "rewards",
    "dones",
    "timeouts",
)
_ERE_REQUIRED = ("progress_remaining", "eta0", "c_min", "period", "k", "sweep_length", "_rows_since_sample")
_PER_REQUIRED = ("progress_remaining", "alpha", "beta0", "eps", "tree", "max_priority")
_SCHEMA_REQUIRED: dict[str, tuple[str, ...]] = {
    "ReplayBuffer": _REPLAY_REQUIRED,
    "DictReplayBuffer": _REPLAY_REQUIRED,
    "NStepReplayBuffer": (*_REPLAY_REQUIRED, "n_steps", "gamma"),
    "HerReplayBuffer": (
        *_REPLAY_REQUIRED,
        "n_sampled_goal",
        "her_ratio",
        "goal_selection_strategy",
        "infos",
        "ep_start",
        "ep_length",
        "_current_ep_start",
        "copy_info_dict",
    ),
    "EREReplayBuffer": (*_REPLAY_REQUIRED, *_ERE_REQUIRED),
    "PrioritizedReplayBuffer": (*_REPLAY_REQUIRED, *_PER_REQUIRED),
    "PrioritizedEREReplayBuffer": (*_REPLAY_REQUIRED, *_ERE_REQUIRED, *_PER_REQUIRED),
    "VecNormalize": (
        "num_envs",
        "observation_space",
        "action_space",
        "norm_obs",
        "norm_reward",
        "obs_rms",
        "ret_rms",
        "clip_obs",
        "clip_reward",
        "gamma",
        "epsilon",
        "training",
    ),
}


def _schema_object(module: str, name: str, fields: dict[str, Callable[[Any, str], Any]]) -> Callable[..., _Pending]:
    def build(*args: Any) -> _Pending:
        if args not in ((), (None,)):
            raise _fail(f"a {name} is made without arguments")
        cls = _resolve_value(module, name)

        def finish(state: Any, items: list, pairs: list) -> Any:
            state = _state_dict(state, name, _SCHEMA_REQUIRED.get(name, ()))
            obj = cls.__new__(cls)  # its own __new__ is object's: no code of the file's choosing runs
            obj.__dict__.update(_SCHEMA_DEFAULTS.get(name, {}))
            for key, value in state.items():
                check = fields.get(key)
                if check is None:  # an attribute this version does not know: dropped, never set
                    continue
                obj.__dict__[key] = check(value, f"{name}.{key}")
            return obj

        return _Pending(name, finish)

    return build


# --- the table ---------------------------------------------------------------------------------------------------


def _resolve_value(module: str, name: str) -> Any:
    """A class of the table's, from the modules the table names (never from the file)."""
    import importlib

    try:
        obj = importlib.import_module(module)
        for part in name.split("."):
            obj = vars(obj)[part]  # the attribute itself: never a module's __getattr__
    except (ImportError, KeyError, TypeError) as error:
        raise _fail(f"{module}.{name} of the table cannot be found here ({type(error).__name__}: {error})") from None
    return obj


def _value_names() -> dict[tuple[str, str], tuple[str, str]]:
    """Classes a file may name as values: (module, name) as pickle writes it -> where it is found. Policy classes of
    SB3, sb3-contrib and the package, activations, optimizers, features extractors, buffer and noise classes."""
    entries: dict[tuple[str, str], tuple[str, str]] = {}

    def add(module: str, names: Iterable[str]) -> None:
        for name in names:
            entries[(module, name)] = (module, name)

    add("numpy", ["ndarray"])
    add("numpy.random.bit_generator", ["SeedSequence"])
    for name in _BIT_GENERATORS:
        add(f"numpy.random._{name.lower()}" if name != "PCG64DXSM" else "numpy.random._pcg64", [name])
    add("torch.nn.modules.activation", _ACTIVATIONS)
    add("torch.nn.modules.linear", ["Identity"])  # an activation_fn SB3's users pass too
    add("torch.optim.adam", ["Adam"])
    add("torch.optim.adamw", ["AdamW"])
    add("torch.optim.sgd", ["SGD"])
    add("torch.optim.rmsprop", ["RMSprop"])
    add("stable_baselines3.common.torch_layers", ["FlattenExtractor", "NatureCNN", "CombinedExtractor", "MlpExtractor"])
    add("stable_baselines3.common.buffers", ["ReplayBuffer", "DictReplayBuffer", "NStepReplayBuffer"])
    add("stable_baselines3.her.her_replay_buffer", ["HerReplayBuffer"])
    add(
        "stable_baselines3.common.noise",
        ["NormalActionNoise", "OrnsteinUhlenbeckActionNoise", "VectorizedActionNoise"],
    )
    add("stable_baselines3.common.policies", ["BasePolicy", "ActorCriticPolicy", "ActorCriticCnnPolicy"])
    add("stable_baselines3.common.policies", ["MultiInputActorCriticPolicy", "ContinuousCritic"])
    add(
        "sb3_maxent.common.buffers",
        ["EREReplayBuffer", "PrioritizedReplayBuffer", "PrioritizedEREReplayBuffer", "SumTree"],
    )
    for module, names in _POLICY_CLASSES.items():
        add(module, names)
    return entries


_ACTIVATIONS = (
    "ReLU",
    "Tanh",
    "ELU",
    "LeakyReLU",
    "SiLU",
    "GELU",
    "Sigmoid",
    "Softplus",
    "Mish",
    "SELU",
    "CELU",
    "Hardtanh",
    "Hardswish",
    "PReLU",
    "ReLU6",
)

#: every policy class a model may name, by module (``policy_class`` of a model zip)
_POLICY_CLASSES: dict[str, tuple[str, ...]] = {
    "stable_baselines3.sac.policies": ("SACPolicy", "CnnPolicy", "MultiInputPolicy", "Actor"),
    "stable_baselines3.td3.policies": ("TD3Policy", "CnnPolicy", "MultiInputPolicy", "Actor"),
    "stable_baselines3.dqn.policies": ("DQNPolicy", "CnnPolicy", "MultiInputPolicy", "QNetwork"),
    "sb3_contrib.qrdqn.policies": ("QRDQNPolicy", "CnnPolicy", "MultiInputPolicy", "QuantileNetwork"),
    "sb3_contrib.tqc.policies": ("TQCPolicy", "CnnPolicy", "MultiInputPolicy", "Actor", "Critic"),
    "sb3_maxent.sacd.policies": ("SACDPolicy", "CnnPolicy", "MultiInputPolicy", "DiscreteActor"),
    "sb3_maxent.maxent_sac.policies": ("MaxEntSACPolicy", "CnnPolicy", "MultiInputPolicy"),
    "sb3_maxent.soft_dqn.policies": ("SoftDQNPolicy", "CnnPolicy", "MultiInputPolicy"),
    "sb3_maxent.dspg.policies": ("DSPGPolicy", "CnnPolicy", "MultiInputPolicy"),
    "sb3_maxent.sql.policies": ("SQLPolicy", "CnnPolicy", "MultiInputPolicy", "SVGDSampler"),
}


def _builders(budget: Budget) -> dict[tuple[str, str], Callable[..., Any]]:
    """The constructors a file may call, by (module, name) as pickle writes them. Each checks its arguments."""
    frombuffer, reconstruct, encode = _np_frombuffer(budget), _np_reconstruct(budget), _codecs_encode(budget)
    table: dict[tuple[str, str], Callable[..., Any]] = {}
    for core in ("numpy.core", "numpy._core"):
        table[(f"{core}.multiarray", "_reconstruct")] = reconstruct
        table[(f"{core}.multiarray", "scalar")] = _np_scalar
        table[(f"{core}.numeric", "_frombuffer")] = frombuffer
    table[("numpy", "dtype")] = _np_dtype
    table[("numpy.random._pickle", "__bit_generator_ctor")] = _bit_generator_ctor
    table[("numpy.random._pickle", "__generator_ctor")] = _generator_ctor
    table[("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence")] = _seed_sequence_ctor

    def charged(build: Callable[..., Any], what: str) -> Callable[..., Any]:
        """A builder whose arguments it copies (a list into a set, bytes into a bytearray): the copy is charged."""

        def copy(*args: Any) -> Any:
            first = args[0] if args else ()
            size = (
                len(first)
                if isinstance(first, (bytes, bytearray))
                else ELEMENT_BYTES * len(first)
                if (isinstance(first, (list, tuple)))
                else 0
            )
            budget.take(CONTAINER_BYTES + size, what)
            return build(*args)

        return copy

    table[("collections", "deque")] = charged(_deque, "a deque")
    table[("collections", "OrderedDict")] = _ordered_dict
    table[("builtins", "set")] = charged(_set, "a set")
    table[("builtins", "frozenset")] = charged(_frozenset, "a frozenset")
    table[("builtins", "bytearray")] = charged(_bytearray, "a bytearray")
    table[("_codecs", "encode")] = encode
    table[("torch", "device")] = _torch_device
    table[("torch", "Size")] = _torch_size
    table[("torch._utils", "_rebuild_tensor_v2")] = _rebuild_tensor
    table[("torch._utils", "_rebuild_parameter")] = _rebuild_parameter

    def newobj(finish: Callable[[Any, list, list], Any], name: str) -> Callable[..., _Pending]:
        def build(*args: Any) -> _Pending:
            if args not in ((), (None,)):
                raise _fail(f"a {name} is made without arguments")
            return _Pending(name, finish)

        return build

    for module in ("gymnasium.spaces.box", "gym.spaces.box"):
        table[(module, "Box")] = newobj(_box, "Box")
    table[("gymnasium.spaces.discrete", "Discrete")] = newobj(_discrete, "Discrete")
    table[("gymnasium.spaces.multi_discrete", "MultiDiscrete")] = newobj(_multi_discrete, "MultiDiscrete")
    table[("gymnasium.spaces.multi_binary", "MultiBinary")] = newobj(_multi_binary, "MultiBinary")
    table[("gymnasium.spaces.dict", "Dict")] = newobj(_dict_space, "Dict space")
    table[("gymnasium.spaces.tuple", "Tuple")] = newobj(_tuple_space, "Tuple space")
    utils = "stable_baselines3.common.utils"
    table[(utils, "ConstantSchedule")] = newobj(_constant_schedule, "ConstantSchedule")
    table[(utils, "LinearSchedule")] = newobj(_linear_schedule, "LinearSchedule")
    table[(utils, "FloatSchedule")] = newobj(_float_schedule, "FloatSchedule")
    table[("sb3_maxent.common.schedules", "AnnealedValue")] = newobj(_annealed_value, "AnnealedValue")
    aliases = "stable_baselines3.common.type_aliases"
    table[(aliases, "TrainFrequencyUnit")] = _enum((aliases, "TrainFrequencyUnit"))
    table[(aliases, "TrainFreq")] = _train_freq
    goal = "stable_baselines3.her.goal_selection_strategy"
    table[(goal, "GoalSelectionStrategy")] = _enum((goal, "GoalSelectionStrategy"))
    table[("stable_baselines3.common.running_mean_std", "RunningMeanStd")] = newobj(_running_mean_std, "RunningMeanStd")
    noise = "stable_baselines3.common.noise"
    table[(noise, "NormalActionNoise")] = newobj(_normal_noise, "NormalActionNoise")
    table[(noise, "OrnsteinUhlenbeckActionNoise")] = newobj(_ou_noise, "OrnsteinUhlenbeckActionNoise")
    table[(noise, "VectorizedActionNoise")] = newobj(
        lambda state, items, pairs: _vectorized_noise(state, items, pairs, budget), "VectorizedActionNoise"
    )
    table[("sb3_maxent.common.buffers", "SumTree")] = newobj(_sum_tree, "SumTree")
    layers = "stable_baselines3.common.torch_layers"
    table[(layers, "FlattenExtractor")] = newobj(_flatten_extractor, "FlattenExtractor")
    table[(layers, "NatureCNN")] = newobj(
        lambda state, items, pairs: _nature_cnn(state, items, pairs, budget), "NatureCNN"
    )
    for module, names in _INERT_MODULES.items():
        for name in names:
            table[(module, name)] = _inert(f"{module}.{name}")
    buffers = {
        "stable_baselines3.common.buffers": ("ReplayBuffer", "DictReplayBuffer", "NStepReplayBuffer"),
        "stable_baselines3.her.her_replay_buffer": ("HerReplayBuffer",),
        "sb3_maxent.common.buffers": ("EREReplayBuffer", "PrioritizedReplayBuffer", "PrioritizedEREReplayBuffer"),
    }
    for module, names in buffers.items():
        for name in names:
            table[(module, name)] = _schema_object(module, name, _REPLAY_FIELDS)
    vec_normalize = "stable_baselines3.common.vec_env.vec_normalize"
    table[(vec_normalize, "VecNormalize")] = _schema_object(vec_normalize, "VecNormalize", _VEC_NORMALIZE_FIELDS)
    table[("builtins", "getattr")] = _policy_getattr
    return table


#: the torch modules inside a features extractor saved with an actor (read, then dropped: see :class:`_Inert`)
_INERT_MODULES: dict[str, tuple[str, ...]] = {
    "torch.nn.modules.flatten": ("Flatten",),
    "torch.nn.modules.container": ("Sequential",),
    "torch.nn.modules.linear": ("Linear", "Identity"),
    "torch.nn.modules.conv": ("Conv2d",),
    "torch.nn.modules.activation": _ACTIVATIONS,
}


def _policy_getattr(obj: Any, name: Any) -> Any:
    """The one ``getattr`` SB3 writes into a policy saved alone: ``getattr(BasePolicy, "_dummy_schedule")``."""
    from stable_baselines3.common.policies import BasePolicy

    if obj is BasePolicy and name == "_dummy_schedule":
        return BasePolicy._dummy_schedule
    raise _fail(f"getattr(..., {name!r}) is not read")


_user_values: dict[tuple[str, str], Any] = {}


def add_safe_globals(objects: Iterable[Any]) -> None:
    """Let files name these classes (or functions) as values, e.g. your own features extractor class in
    ``policy_kwargs``. A file can name them, never call them or change them."""
    for obj in objects:
        _user_values[(obj.__module__, obj.__qualname__)] = obj


def clear_safe_globals() -> None:
    """Forget everything registered with :func:`add_safe_globals`."""
    _user_values.clear()


_VALUES = _value_names()
#: protocol 2's names for builtins
_MODULE_ALIASES = {"__builtin__": "builtins", "copy_reg": "copyreg"}


class _Global:
    """A table entry named by the file: its builder (callable only by ``REDUCE``/``NEWOBJ`` of this reader), its
    value (a class the data may hold), or both (``FlattenExtractor`` is a ``features_extractor_class`` in one file
    and an instance to rebuild in another)."""

    def __init__(self, module: str, name: str, build: Callable[..., Any] | None, value: Any = None):
        self.module, self.name, self.build, self.value = module, name, build, value


# --- the interpreter ---------------------------------------------------------------------------------------------

_MARK = object()


class _Reader:
    def __init__(self, data: bytes, budget: Budget, persistent_load: Callable[[Any], Any] | None):
        self.data, self.budget, self.persistent_load = data, budget, persistent_load
        self.builders = _builders(budget)
        self.stack: list[Any] = []
        self.marks: list[int] = []
        self.memo: dict[int, Any] = {}
        # id -> (object, depth, expanded size) of what this read made (the object held, so that its id stays its own)
        self.made: dict[int, tuple[Any, int, int]] = {}
        self.sealed: set[int] = set()  # ids of containers another object holds: they may not change

    # values ------------------------------------------------------------------------------------------------------
    def value(self, obj: Any) -> Any:
        if isinstance(obj, _Pending):
            return self.resolve(obj)
        if isinstance(obj, _Global):
            if obj.value is None:
                raise _fail(f"{obj.module}.{obj.name} is a constructor, not a value")
            return obj.value
        if obj is _MARK:
            raise _fail("a MARK is used as a value")
        return obj

    def resolve(self, pending: _Pending) -> Any:
        """Finish what a builder is making; what it made is as deep and as large as the state and items it was made
        from."""
        if pending.done:
            return pending.value
        self.charge(CONTAINER_BYTES + ELEMENT_BYTES * (len(pending.items) + len(pending.pairs)), f"a {pending.name}")
        made = pending.resolve()
        parts = [pending.state, *pending.items, *(value for _, value in pending.pairs)]
        self._record(made, parts, fresh=True)
        return made

    def _shape_of(self, obj: Any) -> tuple[int, int]:
        """(depth, expanded size) of an object this read made; (0, 1) for anything else."""
        entry = self.made.get(id(obj))
        return (entry[1], entry[2]) if entry is not None and entry[0] is obj else (0, 1)

    def _record(self, obj: Any, items: list[Any], fresh: bool) -> None:
        """Record ``obj``'s depth and expanded size (its nodes counted as a tree: an object referred to twice counts
        twice) with ``items`` added, and seal the items: nothing may change an object once another holds it, so
        what was counted stays true and no cycle can be made."""
        depth, size = (0, 1) if fresh else self._shape_of(obj)
        for item in items:
            item_depth, item_size = self._shape_of(item)
            depth, size = max(depth, item_depth + 1), size + item_size
            if isinstance(item, (list, dict, set)):
                self.sealed.add(id(item))
        if fresh:
            depth = max(depth, 1)
        if depth > MAX_DEPTH:
            raise _fail(f"the data is nested more than {MAX_DEPTH} deep")
        if size > MAX_NODES:
            raise _fail(
                f"the data expands to more than {MAX_NODES:,} objects (it refers to the same objects many times)"
            )
        self.made[id(obj)] = (obj, depth, size)

    def container(self, obj: Any, items: Iterable[Any]) -> Any:
        self._record(obj, list(items), fresh=True)
        return obj

    def grow(self, obj: Any, items: Iterable[Any]) -> None:
        self._record(obj, list(items), fresh=False)

    def key(self, key: Any) -> Any:
        key = self.value(key)
        if not _hashable_plain(key):
            raise _fail(f"a dict key or set item must be plain data, not {type(key).__name__}")
        return key

    def pop_mark(self) -> list[Any]:
        if not self.marks:
            raise _fail("the data has no MARK where one is needed")
        start = self.marks.pop()
        items = self.stack[start:]
        del self.stack[start:]
        return items

    def pop_n(self, n: int, op: str) -> list[Any]:
        """The top ``n`` values, none of them below the innermost MARK."""
        if len(self.stack) - (self.marks[-1] if self.marks else 0) < n:
            raise _fail(f"{op} with fewer than {n} values")
        items = self.stack[-n:]
        del self.stack[-n:]
        return items

    def pop(self) -> Any:
        if not self.stack or (self.marks and len(self.stack) <= self.marks[-1]):
            raise _fail("the data pops more than it pushed")
        return self.stack.pop()

    def push(self, obj: Any) -> None:
        self.stack.append(obj)

    def charge(self, n: int, thing: str) -> None:
        self.budget.take(n, thing)

    # globals ------------------------------------------------------------------------------------------------------
    def find(self, module: str, name: str) -> Any:
        module = _MODULE_ALIASES.get(module, module)
        key = (module, name)
        value = _user_values.get(key)
        if value is None and key in _VALUES:
            value = _resolve_value(*_VALUES[key])
        if value is not None or key in self.builders:
            return _Global(module, name, self.builders.get(key), value)
        if module == "torch" and name in _STORAGE_DTYPES:
            return _StorageType(name)
        if module == "torch" and isinstance(vars(th).get(name), th.dtype):  # vars: never torch's module __getattr__
            return vars(th)[name]
        raise _fail(
            f"it names {module}.{name}, which is not on the allow-list (the table of data types this reader builds), "
            "so nothing was run"
        )

    def call(self, func: Any, args: Any, kwargs: dict | None = None) -> Any:
        if not isinstance(func, _Global) or func.build is None:
            named = f"{func.module}.{func.name}" if isinstance(func, _Global) else f"a {type(func).__name__}"
            raise _fail(f"the data calls {named}, which is not a constructor of the table")
        if not isinstance(args, tuple):
            raise _fail("a call's arguments must be a tuple")
        args = tuple(self.value(arg) for arg in args)
        kwargs = {key: self.value(item) for key, item in (kwargs or {}).items()}
        for item in (*args, *kwargs.values()):  # a builder's arguments are sealed too
            if isinstance(item, (list, dict, set)):
                self.sealed.add(id(item))
                self.made.setdefault(id(item), (item, 1, 1))
        try:
            return func.build(*args, **kwargs)
        except PickleRefused:
            raise
        except (TypeError, ValueError, OverflowError, IndexError, KeyError, RuntimeError) as error:
            raise _fail(f"{func.module}.{func.name} refused its arguments ({type(error).__name__}: {error})") from None

    # the loop -----------------------------------------------------------------------------------------------------
    def run(self) -> Any:
        try:
            for opcode, arg, _ in pickletools.genops(io.BytesIO(self.data)):
                result = self.step(opcode.name, arg)
                if result is not _MARK:
                    return result
        except PickleRefused:
            raise
        except (
            ValueError,
            EOFError,
            IndexError,
            KeyError,
            OverflowError,
            UnicodeDecodeError,
            TypeError,
            AttributeError,
            RuntimeError,
            MemoryError,
        ) as error:
            raise _fail(f"the pickled data is damaged ({type(error).__name__}: {error})") from None
        raise _fail("the pickled data ends without STOP")

    def step(self, op: str, arg: Any) -> Any:
        stack = self.stack
        if op in ("PROTO", "FRAME"):
            return _MARK
        if op == "STOP":
            result = self.value(self.pop())
            if stack or self.marks:
                raise _fail("the data leaves values on its stack")
            return result
        if op in ("NONE", "NEWTRUE", "NEWFALSE", "INT", "BININT", "BININT1", "BININT2", "LONG", "LONG1", "LONG4"):
            if op.startswith("LONG"):
                self.charge(ELEMENT_BYTES + len(str(arg)) // 2, "an int")
            self.push({"NONE": None, "NEWTRUE": True, "NEWFALSE": False}.get(op, arg) if op[0] == "N" else arg)
            return _MARK
        if op in ("FLOAT", "BINFLOAT"):
            self.push(float(arg))
            return _MARK
        if op in ("UNICODE", "SHORT_BINUNICODE", "BINUNICODE", "BINUNICODE8", "STRING", "BINSTRING"):
            self.charge(ELEMENT_BYTES + len(arg), "a string")
            self.push(arg if isinstance(arg, str) else str(arg))
            return _MARK
        if op in ("SHORT_BINSTRING",):
            self.charge(ELEMENT_BYTES + len(arg), "a string")
            self.push(arg.decode("latin1") if isinstance(arg, bytes) else arg)
            return _MARK
        if op in ("BINBYTES", "SHORT_BINBYTES", "BINBYTES8"):
            self.charge(ELEMENT_BYTES + len(arg), "bytes")
            self.push(bytes(arg))
            return _MARK
        if op == "BYTEARRAY8":
            self.charge(ELEMENT_BYTES + len(arg), "a bytearray")
            self.push(bytearray(arg))
            return _MARK
        if op == "MARK":
            self.marks.append(len(stack))
            return _MARK
        if op == "POP":
            self.pop()
            return _MARK
        if op == "POP_MARK":
            self.pop_mark()
            return _MARK
        if op == "DUP":
            if not stack:
                raise _fail("DUP on an empty stack")
            self.push(stack[-1])
            return _MARK
        if op in ("PUT", "BINPUT", "LONG_BINPUT", "MEMOIZE"):
            if not stack:
                raise _fail("the data memoizes nothing")
            index = len(self.memo) if op == "MEMOIZE" else int(arg)
            self.charge(ELEMENT_BYTES, "a memo entry")
            self.memo[index] = stack[-1]
            return _MARK
        if op in ("GET", "BINGET", "LONG_BINGET"):
            if int(arg) not in self.memo:
                raise _fail(f"the data refers to memo entry {arg}, which it never made")
            self.push(self.memo[int(arg)])
            return _MARK
        if op in ("EMPTY_LIST", "EMPTY_DICT", "EMPTY_SET", "EMPTY_TUPLE"):
            self.charge(CONTAINER_BYTES, "a container")
            made = {"EMPTY_LIST": list, "EMPTY_DICT": dict, "EMPTY_SET": set, "EMPTY_TUPLE": tuple}[op]()
            self.push(self.container(made, ()))
            return _MARK
        if op in ("LIST", "TUPLE", "TUPLE1", "TUPLE2", "TUPLE3", "DICT", "FROZENSET"):
            items = self.pop_n(int(op[-1]), op) if op in ("TUPLE1", "TUPLE2", "TUPLE3") else self.pop_mark()
            items = [self.value(item) for item in items]
            self.charge(CONTAINER_BYTES + ELEMENT_BYTES * len(items), "a container")
            if op == "LIST":
                made: Any = items
            elif op == "DICT":
                if len(items) % 2:
                    raise _fail("DICT with an odd number of values")
                made = {self.key(items[i]): items[i + 1] for i in range(0, len(items), 2)}
            elif op == "FROZENSET":
                made = frozenset(self.key(item) for item in items)
            else:
                made = tuple(items)
            self.push(self.container(made, items))
            return _MARK
        if op in ("APPEND", "APPENDS", "SETITEM", "SETITEMS", "ADDITEMS"):
            return self.fill(op)
        if op in ("GLOBAL", "STACK_GLOBAL"):
            if op == "GLOBAL":
                module, _, name = str(arg).partition(" ")
            else:
                name, module = self.value(self.pop()), self.value(self.pop())
                if not (isinstance(module, str) and isinstance(name, str)):
                    raise _fail("STACK_GLOBAL needs two strings")
            self.push(self.find(module, name))
            return _MARK
        if op == "REDUCE":
            args = self.value(self.pop())
            func = self.pop()
            self.push(self.call(func, args))
            return _MARK
        if op == "NEWOBJ":
            args = self.value(self.pop())
            cls = self.pop()
            self.push(self.call(cls, args))
            return _MARK
        if op == "NEWOBJ_EX":
            kwargs, args = self.value(self.pop()), self.value(self.pop())
            cls = self.pop()
            if not isinstance(kwargs, dict):
                raise _fail("NEWOBJ_EX's keyword arguments must be a dict")
            self.push(self.call(cls, args, kwargs))
            return _MARK
        if op == "BUILD":
            state = self.value(self.pop())
            if not stack:
                raise _fail("BUILD on an empty stack")
            target = stack[-1]
            if not isinstance(target, _Pending) or target.done:
                raise _fail(
                    f"BUILD on a {type(target).__name__}: state is applied only to an object this read is making"
                )
            if target.state is not None:
                raise _fail("BUILD twice on one object")
            target.state = state
            self.resolve(target)
            return _MARK
        if op in ("BINPERSID", "PERSID"):
            pid = self.value(self.pop()) if op == "BINPERSID" else arg
            if self.persistent_load is None:
                raise _fail("the data refers to storage outside it (a persistent id), which this file cannot have")
            self.push(self.persistent_load(pid))
            return _MARK
        raise _fail(f"opcode {op} is not read (it calls code or reads buffers outside the data)")

    def fill(self, op: str) -> Any:
        stack = self.stack
        items = self.pop_n(1 if op == "APPEND" else 2, op) if op in ("APPEND", "SETITEM") else self.pop_mark()
        if not stack:
            raise _fail(f"{op} on an empty stack")
        target = stack[-1]
        if id(target) in self.sealed:
            raise _fail(f"{op} on a container that another object already holds: data is not changed once it is used")
        items = [self.value(item) for item in items]
        if any(item is target for item in items):
            raise _fail(f"{op} puts a container into itself")
        self.charge(ELEMENT_BYTES * len(items), "container items")
        if op in ("SETITEM", "SETITEMS"):
            if len(items) % 2:
                raise _fail(f"{op} with an odd number of values")
            pairs = [(self.key(items[i]), items[i + 1]) for i in range(0, len(items), 2)]
            if type(target) is dict:
                target.update(pairs)
            elif isinstance(target, _Pending) and not target.done and target.name == "collections.OrderedDict":
                target.pairs.extend(pairs)
            else:
                raise _fail(f"{op} on a {type(target).__name__}: items go only into dicts this read made")
        elif op in ("APPEND", "APPENDS"):
            if type(target) is list:
                target.extend(items)
            elif isinstance(target, _Pending) and not target.done and target.name == "collections.deque":
                target.items.extend(items)
            else:
                raise _fail(f"{op} on a {type(target).__name__}: items go only into lists this read made")
        else:
            if type(target) is not set:
                raise _fail("ADDITEMS on something other than a set this read made")
            target.update(self.key(item) for item in items)
        if not isinstance(target, _Pending):
            self.grow(target, items)
        return _MARK


def _hashable_plain(key: Any) -> bool:
    if key is None or isinstance(key, (bool, int, float, str, bytes, np.integer, np.floating)):
        return True
    return isinstance(key, (tuple, frozenset)) and all(_hashable_plain(item) for item in key)


def loads(data: bytes, budget: Budget, persistent_load: Callable[[Any], Any] | None = None) -> Any:
    """The object a pickle describes, built by this module's interpreter.

    :param data: the pickle's bytes
    :param budget: the bytes this load may still make (shared by every part of one file)
    :param persistent_load: storages outside the pickle (torch's zip format), or None
    :raises PickleRefused: for anything outside the table, damaged data, or data over the budget
    """
    if not isinstance(data, (bytes, bytearray)):
        raise _fail("the pickled data is not bytes")
    result = _Reader(bytes(data), budget, persistent_load).run()
    if isinstance(result, _Inert):
        raise _fail(f"the data is a bare {result.name}")
    return result


# --- torch's zip format ------------------------------------------------------------------------------------------


def read_member(archive: zipfile.ZipFile, name: str, budget: Budget) -> bytes:
    """One member of a zip, its declared size charged to the budget before it is inflated, and the inflated size
    checked against the declared one (a member that inflates to more is refused as it is read)."""
    info = archive.getinfo(name)
    budget.take(info.file_size, f"member {name}")
    try:
        with archive.open(info) as file:
            content = file.read(info.file_size + 1)
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, RuntimeError, NotImplementedError) as error:
        raise _fail(f"member {name} is damaged ({error})") from None
    if len(content) != info.file_size:
        raise _fail(f"member {name} inflates to another size than it declares")
    return content


def load_torch(raw: bytes, budget: Budget, device: th.device | str = "cpu") -> Any:
    """A file written by ``torch.save`` (its zip format), read without ``torch.load``: the pickle through
    :func:`loads`, each storage from its member, sized by its member and charged to the budget before it is read.

    :raises PickleRefused: for a file that is not torch's zip format, or that fails any check of :func:`loads`
    """
    try:
        archive = zipfile.ZipFile(io.BytesIO(raw))
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as error:
        raise _fail(f"it is not a torch zip file ({error})") from None
    with archive:
        names = archive.namelist()
        pickles = [name for name in names if name.endswith("/data.pkl") and name.count("/") == 1]
        if len(pickles) != 1:
            raise _fail("it is not a file written by torch.save (no single <name>/data.pkl)")
        prefix = pickles[0][: -len("data.pkl")]
        if f"{prefix}byteorder" in names and read_member(archive, f"{prefix}byteorder", budget) != b"little":
            raise _fail("its tensors are big-endian")
        storages: dict[str, _Storage] = {}

        def persistent_load(pid: Any) -> _Storage:
            if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"):
                raise _fail("a persistent id that is not a storage")
            _, kind, key, _location, numel = pid
            if not isinstance(kind, _StorageType):
                raise _fail("a storage of an unknown type")
            key = _str(key, "a storage key", max_len=32)
            numel = _int(numel, "a storage's size", 0)
            if key not in storages:
                member = f"{prefix}data/{key}"
                if member not in names:
                    raise _fail(f"storage {key} is missing")
                itemsize = th.empty(0, dtype=kind.dtype).element_size()
                if archive.getinfo(member).file_size != numel * itemsize:
                    raise _fail(f"storage {key} declares {numel} elements, its member holds another size")
                content = bytearray(read_member(archive, member, budget))
                storages[key] = _Storage(
                    th.frombuffer(content, dtype=kind.dtype) if content else th.empty(0, dtype=kind.dtype)
                )
            storage = storages[key]
            if storage.data.dtype != kind.dtype or storage.data.numel() != numel:
                raise _fail(f"storage {key} is named with two types or sizes")
            return storage

        result = loads(read_member(archive, pickles[0], budget), budget, persistent_load)
    return _to_device(result, device)


def _to_device(value: Any, device: th.device | str) -> Any:
    if isinstance(value, th.Tensor):
        return value.to(device)
    if isinstance(value, collections.OrderedDict):
        moved = collections.OrderedDict((key, _to_device(item, device)) for key, item in value.items())
        if hasattr(value, "_metadata"):
            moved._metadata = value._metadata  # type: ignore[attr-defined]
        return moved
    if isinstance(value, dict):
        return {key: _to_device(item, device) for key, item in value.items()}
    if isinstance(value, list):
        return [_to_device(item, device) for item in value]
    if isinstance(value, tuple) and type(value) is tuple:
        return tuple(_to_device(item, device) for item in value)
    return value
