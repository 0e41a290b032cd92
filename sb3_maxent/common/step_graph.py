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

:class:`StepGraphMixin` gives the training template the option: its checks, the graphed step and the optimizers'
preparation; it owns ``cuda_graph`` and the graph's state.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import torch as th
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sb3_maxent.common.buffers import PrioritizedReplayBuffer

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


def check_capturable(buffer_class: Any, use_sde: bool) -> None:
    """Refuse, with the reason, what a CUDA graph cannot replay: prioritized replay and gSDE."""
    if isinstance(buffer_class, type) and issubclass(buffer_class, PrioritizedReplayBuffer):
        raise ValueError(
            f"cuda_graph=True cannot capture {buffer_class.__name__}: prioritized replay sends new priorities to "
            "its sum tree on the host every gradient step. Use uniform replay or EREReplayBuffer, or cuda_graph=False."
        )
    if use_sde:
        raise ValueError("cuda_graph=True cannot capture gSDE, which draws a new noise matrix every gradient step: "
                         "use use_sde=False, or cuda_graph=False.")  # fmt: skip


class StepGraphMixin:
    """``cuda_graph=True`` for the training template; put it before ``OffPolicyAlgorithm`` in the bases.

    It owns ``cuda_graph`` and the graph's state (``_step_graph``, its one-element inputs and the keys of its
    outputs). The algorithm calls :meth:`_init_step_graph` in ``__init__`` and :meth:`_setup_step_graph` in
    ``_setup_model``, and gives :meth:`_graphed_step` its one gradient step,
    ``step(replay_data, ent_coef, target_entropy) -> values to log``, and its optimizers.
    """

    cuda_graph: bool
    device: th.device

    def _init_step_graph(self, cuda_graph: bool, buffer_class: Any, use_sde: bool) -> None:
        """Check and keep the constructor's ``cuda_graph``."""
        if cuda_graph:
            check_capturable(buffer_class, use_sde)
        self.cuda_graph = bool(cuda_graph)

    def _setup_step_graph(self, optimizers: list[th.optim.Optimizer]) -> None:
        """No graph yet; with ``cuda_graph=True``, ``optimizers`` get :func:`prepare_for_capture`'s hooks."""
        if self.cuda_graph:
            for optimizer in optimizers:
                prepare_for_capture(optimizer)
        self._step_graph: StepGraph | None = None
        self._graph_inputs: dict[str, th.Tensor] = {}
        self._graph_keys: list[str] = []

    def _graphed_step(
        self,
        step: Callable[[ReplayBufferSamples, th.Tensor, Any], dict[str, th.Tensor]],
        temperature: Any,
        progress_remaining: float,
        target_entropy: float | None,
        optimizers: list[th.optim.Optimizer],
    ) -> Callable[[ReplayBufferSamples], dict[str, th.Tensor]]:
        """The gradient step of ``cuda_graph=True`` for one ``train()`` call: ``step`` on static buffers, captured
        once and replayed (:class:`StepGraph`). Alpha (when ``temperature`` does not learn it) and the target
        entropy of this call are copied into one-element buffers that the graph reads; a learned alpha is
        ``exp(log alpha)`` inside the graph, as the previous replay left log alpha. The optimizers were made
        capturable by :meth:`_update_learning_rate`, just before."""
        if graph_is_stale(optimizers):  # a loaded state: new optimizer tensors the old graph does not read
            self._step_graph = None
        if not self._graph_inputs:
            zeros = {"ent_coef": (1,), "target": ()}
            self._graph_inputs = {key: th.zeros(shape, device=self.device) for key, shape in zeros.items()}
        if not temperature.learned:
            self._graph_inputs["ent_coef"].copy_(temperature.value(progress_remaining))
        if target_entropy is not None:  # None: alpha is never learned
            self._graph_inputs["target"].fill_(target_entropy)

        def captured(replay_data: ReplayBufferSamples) -> th.Tensor:
            """``step`` as a CUDA graph records it: inputs from static buffers, the logged values in one tensor."""
            if temperature.learned:
                ent_coef = temperature.value(progress_remaining=1.0)  # a learned alpha reads no progress
            else:
                ent_coef = self._graph_inputs["ent_coef"]
            values = step(replay_data, ent_coef, self._graph_inputs["target"])
            self._graph_keys = list(values)
            return th.stack([value.detach().reshape(()).float() for value in values.values()])

        def graphed(replay_data: ReplayBufferSamples) -> dict[str, th.Tensor]:
            if self._step_graph is None or not self._step_graph.fits(replay_data):
                self._step_graph = StepGraph(captured, self.device)
            stacked = self._step_graph(replay_data)  # first: the first call writes the keys
            return dict(zip(self._graph_keys, stacked, strict=True))

        return graphed

    def _update_learning_rate(self, optimizers: list[th.optim.Optimizer] | th.optim.Optimizer) -> None:
        """SB3's schedule; with ``cuda_graph=True`` its value is then filled into the tensors the graph reads."""
        super()._update_learning_rate(optimizers)  # type: ignore[misc]
        if self.cuda_graph:
            for optimizer in optimizers if isinstance(optimizers, list) else [optimizers]:
                make_capturable(optimizer)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_step_graph", "_graph_inputs", "_graph_keys"]  # type: ignore[misc]
