"""``cuda_graph=True`` (sb3_maxent.common.step_graph), tested on the CPU where it can be: the step that a CUDA graph
captures, run uncaptured on static buffers, computes what the plain step computes, reads nothing back from the
device and builds no tensor from host data; its optimizers are capturable with learning rates that the schedule
fills in place; what cannot be captured is refused. The capture itself needs a CUDA device."""

import os
import sys
import warnings

import gymnasium as gym
import pytest
import torch as th
from helpers import tiny
from torch.utils._python_dispatch import TorchDispatchMode

from sb3_maxent import DSPG, SACD, SQL, MaxEntSAC, SoftDQN
from sb3_maxent.common import step_graph
from sb3_maxent.common.buffers import PrioritizedReplayBuffer

th.set_num_threads(1)

MODELS = [
    (MaxEntSAC, "Pendulum-v1", {}),
    (MaxEntSAC, "Pendulum-v1", dict(entropy="tsallis", entropic_index=2.0, n_policies=2)),
    (MaxEntSAC, "Pendulum-v1", dict(ent_coef="lin_0.5_0.1", learning_rate=lambda progress: 1e-3 * progress)),
    (MaxEntSAC, "Pendulum-v1", dict(target_entropy="lin_-1_-2", precision="bf16")),
    (DSPG, "Pendulum-v1", {}),
    (SQL, "Pendulum-v1", {}),
    (SACD, "CartPole-v1", dict(n_steps=3)),
    (SoftDQN, "CartPole-v1", {}),
]
IDS = ["sac", "tsallis-ensemble", "annealed-alpha-lr-schedule", "annealed-target-bf16", "dspg", "sql", "sacd-3-step"]
IDS.append("soft-dqn")


def _trained(model_class, env_id, kwargs, cuda_graph, calls=3):
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="cuda_graph=True on device cpu")
        model = model_class(
            "MlpPolicy", env_id, seed=0, cuda_graph=cuda_graph, **tiny(buffer_size=500, learning_starts=32, **kwargs)
        )
        model.learn(40)
        th.manual_seed(1)
        for _ in range(calls):
            model.train(gradient_steps=4, batch_size=8)
    return model


def _parameters(model):
    return th.cat([param.detach().flatten() for param in model.policy.parameters()])


@pytest.mark.parametrize("model_class, env_id, kwargs", MODELS, ids=IDS)
def test_the_static_step_computes_what_the_plain_step_computes(model_class, env_id, kwargs, request):
    """Same seed, same draws: the weights and the logged values after 12 gradient steps in 3 train() calls."""
    if kwargs.get("precision") == "bf16":
        request.getfixturevalue("bf16_anywhere")  # under autocast on any CPU
    plain = _trained(model_class, env_id, kwargs, cuda_graph=False)
    graphed = _trained(model_class, env_id, kwargs, cuda_graph=True)
    th.testing.assert_close(_parameters(graphed), _parameters(plain), rtol=1e-6, atol=1e-7)
    logged = {key: value for key, value in plain.logger.name_to_value.items() if key.startswith("train/")}
    assert logged == pytest.approx({key: graphed.logger.name_to_value[key] for key in logged}, rel=1e-5)
    assert graphed._step_graph.n_calls == graphed._n_updates == plain._n_updates  # one static step throughout


def _in_uncapturable_optimizer() -> bool:
    """Whether the caller is torch.optim's non-capturable path, which keeps its step count on the host: torch has
    no capturable non-fused Adam on the CPU, so SoftDQN's (SB3's DQN policy, not fused) reads it here; on CUDA the
    optimizer is capturable and reads nothing."""
    frame = sys._getframe(2)
    while frame is not None:
        if f"torch{os.sep}optim{os.sep}" in frame.f_code.co_filename:
            return True
        frame = frame.f_back
    return False


class _ForbiddenOps(TorchDispatchMode):
    """Records the operators a CUDA graph cannot hold: reads to the host and tensors made from host data."""

    FORBIDDEN = ("aten._local_scalar_dense", "aten._is_all_true", "aten.is_nonzero", "aten.equal", "aten.lift_fresh")

    lenient = False

    def __init__(self, seen):
        super().__init__()
        self.seen = seen

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        if str(func.overloadpacket) in self.FORBIDDEN and not (self.lenient and _in_uncapturable_optimizer()):
            self.seen.append(str(func))
        return func(*args, **(kwargs or {}))


@pytest.mark.parametrize("model_class, env_id, kwargs", MODELS, ids=IDS)
def test_the_captured_step_has_no_host_sync_and_no_host_data(model_class, env_id, kwargs, monkeypatch, request):
    if kwargs.get("precision") == "bf16":
        request.getfixturevalue("bf16_anywhere")  # under autocast on any CPU, not float32 under bf16's name
    model = _trained(model_class, env_id, kwargs, cuda_graph=True, calls=1)
    graph, captured, seen = model._step_graph, model._step_graph.step, []
    # only an optimizer that this CPU cannot make capturable may read its step count
    lenient = any(not group.get("capturable") for opt in model._optimizers() for group in opt.param_groups)
    assert lenient is (model_class is SoftDQN)
    _ForbiddenOps.lenient = lenient
    inside = [False]

    def counting(name, original):
        def method(tensor, *args, **kwargs):
            if inside[0] and not (lenient and _in_uncapturable_optimizer()):
                seen.append(name)
            return original(tensor, *args, **kwargs)

        return method

    for name in ("item", "tolist", "numpy", "__float__", "__int__", "__bool__"):
        monkeypatch.setattr(th.Tensor, name, counting(name, getattr(th.Tensor, name)))

    def watched(batch):
        inside[0] = True
        try:
            with _ForbiddenOps(seen):
                return captured(batch)
        finally:
            inside[0] = False

    graph.step = watched
    model.train(gradient_steps=2, batch_size=8)
    monkeypatch.undo()
    assert model._step_graph is graph and graph.n_calls == model._n_updates  # the same static step, not a new one
    assert seen == []


def test_optimizers_are_capturable_and_the_schedule_fills_their_learning_rates():
    """The graph reads each group's learning rate from one tensor; SB3's schedule writes floats, which are copied
    into that tensor every train() call (a learning rate frozen into the graph would ignore the schedule)."""
    schedule = dict(learning_rate=lambda progress: 1e-3 * progress)
    model = _trained(MaxEntSAC, "Pendulum-v1", schedule, cuda_graph=True, calls=1)
    optimizers = model._optimizers()
    assert len(optimizers) == 3  # actor, critics, temperature
    tensors = [group["lr"] for optimizer in optimizers for group in optimizer.param_groups]
    assert all(isinstance(lr, th.Tensor) for lr in tensors)
    assert all(group["capturable"] for optimizer in optimizers for group in optimizer.param_groups)
    model._current_progress_remaining = 0.25
    model.train(gradient_steps=1, batch_size=8)
    after = [group["lr"] for optimizer in optimizers for group in optimizer.param_groups]
    assert all(a is b for a, b in zip(after, tensors, strict=True))  # the same tensors, read by the same graph
    assert [float(lr) for lr in after] == pytest.approx([0.25e-3] * 3)
    assert model.logger.name_to_value["train/learning_rate"] == pytest.approx(0.25e-3)


def test_a_new_batch_size_or_a_loaded_state_gets_a_new_graph(tmp_path):
    model = _trained(MaxEntSAC, "Pendulum-v1", {}, cuda_graph=True, calls=1)
    first = model._step_graph
    model.train(gradient_steps=1, batch_size=8)
    assert model._step_graph is first
    model.train(gradient_steps=1, batch_size=16)
    second = model._step_graph
    assert second is not first and second.batch.rewards.shape == (16, 1)
    # loading gives the optimizers new state tensors: the graph of before would not read them
    model.save(tmp_path / "model")
    model.set_parameters(str(tmp_path / "model.zip"))
    model.train(gradient_steps=1, batch_size=16)
    assert model._step_graph is not second


def test_a_saved_model_holds_plain_optimizer_states(tmp_path):
    """Saved with cuda_graph=True, the optimizers' groups hold float learning rates and capturable=False: the file
    loads as one saved without it, with or without the option."""
    model = _trained(MaxEntSAC, "Pendulum-v1", {}, cuda_graph=True, calls=1)
    state = model.critic.optimizer.state_dict()
    assert all(isinstance(group["lr"], float) and group["capturable"] is False for group in state["param_groups"])
    assert isinstance(model.critic.optimizer.param_groups[0]["lr"], th.Tensor)  # the live groups are untouched
    model.save(tmp_path / "model")
    th.testing.assert_close(_parameters(MaxEntSAC.load(tmp_path / "model")), _parameters(model))
    for cuda_graph in (False, True):
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="cuda_graph=True on device cpu")
            loaded = MaxEntSAC.load(tmp_path / "model", env=gym.make("Pendulum-v1"), cuda_graph=cuda_graph)
            loaded.learn(40)
        assert loaded.cuda_graph is cuda_graph and (loaded._step_graph is not None) is cuda_graph
        assert th.isfinite(_parameters(loaded)).all()


def test_what_a_graph_cannot_replay_is_refused():
    with pytest.raises(ValueError, match="prioritized replay"):
        MaxEntSAC("MlpPolicy", "Pendulum-v1", cuda_graph=True, replay_buffer_class=PrioritizedReplayBuffer)
    with pytest.raises(ValueError, match="gSDE"):
        MaxEntSAC("MlpPolicy", "Pendulum-v1", cuda_graph=True, use_sde=True)
    policy_kwargs = dict(net_arch=[8], optimizer_class=th.optim.SGD)
    settings = tiny(buffer_size=500, learning_starts=32, policy_kwargs=policy_kwargs)
    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", cuda_graph=True, **settings)
    with pytest.raises(ValueError, match="SGD has none"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.learn(40)


def test_without_cuda_it_warns_once(monkeypatch):
    monkeypatch.setattr(step_graph, "_warned_no_cuda", False)
    with pytest.warns(UserWarning, match="nothing to capture without CUDA"):
        _ = step_graph.StepGraph(lambda batch: th.zeros(1), th.device("cpu"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _ = step_graph.StepGraph(lambda batch: th.zeros(1), th.device("cpu"))


@pytest.mark.skipif(not th.cuda.is_available(), reason="the capture needs a CUDA device")
@pytest.mark.parametrize("model_class, env_id, kwargs", MODELS, ids=IDS)
def test_on_cuda_the_captured_step_replays_what_the_plain_step_computes(model_class, env_id, kwargs):
    """On a GPU: after the warm-up steps the step is captured and replayed, and the weights after 12 gradient
    steps are those of the plain step, to float rounding (the random draws are the same: a replay reads the
    generator's offset as the eager step would)."""
    models = []
    for cuda_graph in (False, True):
        model = model_class(
            "MlpPolicy",
            env_id,
            seed=0,
            device="cuda",
            cuda_graph=cuda_graph,
            **tiny(buffer_size=500, learning_starts=32, **kwargs),
        )
        model.learn(40)
        th.manual_seed(1)
        th.cuda.manual_seed(1)
        for _ in range(3):
            model.train(gradient_steps=4, batch_size=8)
        models.append(model)
    plain, graphed = models
    assert graphed._step_graph.graph is not None  # captured, not only warmed up
    th.testing.assert_close(_parameters(graphed), _parameters(plain), rtol=1e-4, atol=1e-5)
    for key in ("train/ent_coef", "train/actor_loss" if model_class is not SoftDQN else "train/loss"):
        assert graphed.logger.name_to_value[key] == pytest.approx(plain.logger.name_to_value[key], rel=1e-3)
