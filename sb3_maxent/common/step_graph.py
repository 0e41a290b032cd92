"""The gradient step captured in a CUDA graph (``cuda_graph=True``), and the same step uncaptured elsewhere.

On a GPU, SB3's SAC is bound by kernel launches and host syncs, not by arithmetic: a step of two small MLPs
launches a few hundred kernels of microseconds each. A CUDA graph records those launches once and replays them
as one (PyTorch's "CUDA Graphs" notes, whole-network capture; LeanRL does this for CleanRL's SAC). What a captured
step must satisfy, and how the package meets it:

- **static inputs**: the graph reads fixed memory, so each batch is copied into buffers allocated once
  (:class:`StepGraph`), and alpha, when it is not learned, and the target entropy into one-element buffers;
- **no host syncs and no host data** in the step: the training template keeps its logs on the device
  (issue 21), and ``tests/test_step_graph.py`` checks on the CPU that the step reads nothing back and builds no
  tensor from host data;
- **capturable optimizers**: ``capturable=True`` and the learning rate as a tensor that the schedule fills in
  place (:func:`make_capturable`), so that neither is frozen into the graph;
- **warm-up before capture**: a few eager steps on a side stream allocate the optimizers' states first;
- **no autocast weight cache** during capture (``precision="bf16"``).

Parts that a graph cannot replay stay outside it: sampling the batch (NumPy indexing on the host), the target
networks' update on its interval, the counters. Prioritized replay (its sum tree takes new priorities on the host
every step) and gSDE (a new noise matrix per step) cannot be captured; the algorithms refuse them with
``cuda_graph=True``. On a device other than CUDA there is nothing to capture: :class:`StepGraph` runs the step
function itself on the same static buffers, which is how the CPU tests check the path.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import torch as th

#: Eager steps on a side stream before the capture, as PyTorch's notes recommend (optimizer states allocated).
WARMUP_STEPS = 3
_warned_no_cuda = False


def _clone(value: Any) -> Any:
    """A copy of a tensor, a dict of tensors or None, in fresh memory: the static buffers."""
    if isinstance(value, dict):
        return {key: item.clone() for key, item in value.items()}
    return None if value is None else value.clone()


def _copy_into(buffer: Any, value: Any) -> None:
    if isinstance(buffer, dict):
        for key, item in buffer.items():
            item.copy_(value[key])
    elif buffer is not None:
        buffer.copy_(value)


def _layout(value: Any) -> Any:
    """Shapes and dtypes of a batch: a graph captured for one layout cannot replay another."""
    if isinstance(value, tuple):
        return tuple(_layout(item) for item in value)
    if isinstance(value, dict):
        return tuple((key, _layout(item)) for key, item in sorted(value.items()))
    return None if value is None else (tuple(value.shape), value.dtype)


class StepGraph:
    """A gradient step on static buffers: copy a batch in, run the step (or replay its graph), get its outputs.

    On a CUDA device the first :data:`WARMUP_STEPS` calls run eagerly on a side stream, the next captures the step
    and every call from then on replays the graph. Each call is one real gradient step (a capture records kernels
    without running them, so the capturing call replays once). Elsewhere every call runs ``step`` itself.

    :param step: ``step(batch) -> values``: one gradient step on ``batch`` (a NamedTuple of tensors, the static
        buffers), returning the values to log stacked in one tensor
    :param device: the model's device
    """

    def __init__(self, step: Callable[[Any], th.Tensor], device: th.device) -> None:
        self.step, self.device = step, th.device(device)
        self.batch: Any = None
        self.layout: Any = None  # the static buffers' shapes and dtypes, fixed once they are allocated
        self.graph: Any = None
        self.stream: Any = None
        self.outputs: th.Tensor | None = None
        self.n_calls = 0
        if self.device.type != "cuda":
            global _warned_no_cuda
            if not _warned_no_cuda:
                message = (
                    f"cuda_graph=True on device {self.device}: there is nothing to capture without CUDA; the gradient "
                    "steps run uncaptured on static buffers"
                )
                warnings.warn(message, stacklevel=4)
                _warned_no_cuda = True

    def fits(self, batch: tuple) -> bool:
        """Whether ``batch`` has the layout of the static buffers (a new batch size needs a new graph)."""
        return self.layout is not None and _layout(tuple(batch)) == self.layout

    def __call__(self, batch: tuple) -> th.Tensor:
        """One gradient step on ``batch``; returns its logged values in fresh memory (the graph's are reused)."""
        if self.batch is None:
            self.batch = type(batch)(*(_clone(field) for field in batch))
            self.layout = _layout(tuple(self.batch))
        else:
            for buffer, field in zip(self.batch, batch, strict=True):
                _copy_into(buffer, field)
        self.n_calls += 1
        if self.device.type != "cuda":
            return self.step(self.batch).clone()
        if self.stream is None:
            # one side stream for the warm-up and the capture: the library handles (cuBLAS) that warm-up creates
            # belong to it, and are not created mid-capture (pytorch/pytorch#187745 did this for
            # make_graphed_callables)
            self.stream = th.cuda.Stream(self.device)
        if self.graph is None and self.n_calls <= WARMUP_STEPS:
            self.stream.wait_stream(th.cuda.current_stream(self.device))
            with th.cuda.stream(self.stream), warnings.catch_warnings():
                # capturable optimizers warn when they step outside a capture, which is what warm-up is
                warnings.filterwarnings("ignore", message=".*capturable=True.*")
                values = self.step(self.batch)
            th.cuda.current_stream(self.device).wait_stream(self.stream)
            return values.clone()
        if self.graph is None:
            self.graph = th.cuda.CUDAGraph()
            with th.cuda.graph(self.graph, stream=self.stream):
                self.outputs = self.step(self.batch)
        self.graph.replay()
        return self.outputs.clone()  # type: ignore[union-attr]


def make_capturable(optimizer: th.optim.Optimizer) -> None:
    """Prepare ``optimizer`` for capture: ``capturable=True`` (on CUDA; on the CPU where torch has a capturable
    kernel, the fused one), step counts on the parameters' device, and each group's learning rate a tensor that
    stays the same object (a schedule's new value is filled into it).

    Call it after every change of the learning rates (SB3's schedule writes floats into the groups): the float
    is copied into the group's tensor, which the graph reads. Raises a ``ValueError`` for an optimizer that has no
    capturable implementation.
    """
    if "capturable" not in optimizer.defaults:
        raise ValueError(
            f"cuda_graph=True needs optimizers with a capturable implementation (Adam, AdamW, ...); "
            f"{type(optimizer).__name__} has none. Use optimizer_class=th.optim.Adam, or cuda_graph=False."
        )
    tensors: list[th.Tensor] = optimizer.__dict__.setdefault("_graph_learning_rates", [])
    for index, group in enumerate(optimizer.param_groups):
        device = group["params"][0].device
        if device.type == "cuda" or group.get("fused"):  # torch's capturable paths: CUDA, and the fused kernel
            group["capturable"] = True
        for param in group["params"]:
            step = optimizer.state.get(param, {}).get("step")
            if isinstance(step, th.Tensor) and step.device != device:
                optimizer.state[param]["step"] = step.to(device)
        if index == len(tensors):
            tensors.append(th.zeros((), dtype=th.float32, device=device))
        if group["lr"] is not tensors[index]:
            tensors[index].fill_(float(group["lr"]))
            group["lr"] = tensors[index]


def prepare_for_capture(optimizer: th.optim.Optimizer) -> None:
    """Register :func:`mark_graph_stale` and :func:`plain_optimizer_state` on ``optimizer`` (once)."""
    if not optimizer.__dict__.get("_prepared_for_capture", False):
        optimizer.register_load_state_dict_post_hook(mark_graph_stale)
        optimizer.register_state_dict_post_hook(plain_optimizer_state)
        optimizer.__dict__["_prepared_for_capture"] = True


def mark_graph_stale(optimizer: th.optim.Optimizer) -> None:
    """A ``load_state_dict`` post-hook: loading gives the optimizer new state tensors, which a graph captured
    before does not read, so the next ``train()`` captures again (:func:`graph_is_stale`)."""
    optimizer.__dict__["_graph_stale"] = True


def graph_is_stale(optimizers: list[th.optim.Optimizer]) -> bool:
    """Whether any of ``optimizers`` loaded a state since the last call (and clear the marks)."""
    stale = [optimizer.__dict__.pop("_graph_stale", False) for optimizer in optimizers]
    return any(stale)


def plain_optimizer_state(_optimizer: th.optim.Optimizer, state_dict: dict[str, Any]) -> dict[str, Any]:
    """A ``state_dict`` post-hook: the saved groups hold float learning rates and ``capturable=False``, so that
    a model saved with ``cuda_graph=True`` loads anywhere, into any optimizer, as one saved without it."""
    for group in state_dict["param_groups"]:
        if isinstance(group.get("lr"), th.Tensor):
            group["lr"] = float(group["lr"])
        if "capturable" in group:
            group["capturable"] = False
    return state_dict
