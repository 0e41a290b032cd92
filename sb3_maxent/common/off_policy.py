"""Base class of the package's off-policy algorithms: SB3's loop plus the shared temperature.

The training template alone: the temperature, the target networks and the loop over gradient steps. The
ensemble side lives in :mod:`sb3_maxent.common.ensembles`, loading in :mod:`sb3_maxent.common.model_loading`,
the graphed step in :mod:`sb3_maxent.common.step_graph`, the precision options in
:mod:`sb3_maxent.common.precision`.
"""

from __future__ import annotations

import contextlib
import warnings
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import maybe_make_env
from stable_baselines3.common.buffers import NStepReplayBuffer
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.type_aliases import MaybeCallback, ReplayBufferSamples
from stable_baselines3.common.utils import get_parameters_by_name

from sb3_maxent.common.buffers import (
    EREReplayBuffer,
    PrioritizedReplayBuffer,
    PrioritizedReplayBufferSamples,
    ProgressAwareReplayBuffer,
)
from sb3_maxent.common.ensembles import PolicyEnsembleMixin
from sb3_maxent.common.entropies import EntropyMeasure, make_entropy_measure
from sb3_maxent.common.losses import critic_loss
from sb3_maxent.common.model_loading import SafeLoadingMixin
from sb3_maxent.common.precision import (
    check_precision,
    clear_autocast_cache_after_steps,
    float32_matmul_precision,
    mixed_precision,
)
from sb3_maxent.common.schedules import AnnealedValue, parse_annealed
from sb3_maxent.common.step_graph import StepGraphMixin
from sb3_maxent.common.target_updates import polyak_update_foreach
from sb3_maxent.common.temperature import Temperature, check_ent_coef

SelfMaxEntAlgorithm = TypeVar("SelfMaxEntAlgorithm", bound="MaxEntOffPolicyAlgorithm")

#: ``check(model, callback)`` functions that :meth:`MaxEntOffPolicyAlgorithm.learn` calls before anything trains, to
#: refuse a callback the model cannot train with (a ``ValueError`` with the reason). The core registers none; a
#: layer above it adds its own (``sb3_maxent.zoo``: rl_zoo3's ``ParallelTrainCallback``), so the core knows none.
LEARN_CHECKS: list[Callable[[Any, MaybeCallback], None]] = []


def log_means(logs: dict[str, Sequence[th.Tensor | float]]) -> dict[str, float]:
    """The mean of each key's per-gradient-step values, read from the device in one transfer.

    The values of a key are tensors with one element (losses, alpha, entropies, left on the device by the
    gradient steps) or floats. A ``train()`` call thereby syncs with the device once, not once per value and step.
    """
    on_device = [key for key, values in logs.items() if values and all(isinstance(v, th.Tensor) for v in values)]
    floats = [key for key, values in logs.items() if values and key not in on_device]
    means = {key: float(np.mean([float(v) for v in logs[key]])) for key in floats}
    if on_device:
        stacked = th.stack([th.stack([v.detach().reshape(()).float() for v in logs[key]]).mean() for key in on_device])
        means.update(zip(on_device, stacked.tolist(), strict=True))
    return means


@contextlib.contextmanager
def distribution_validation(enabled: bool) -> Iterator[None]:
    """``torch.distributions``' argument checks on or off within the block (their previous default after it).

    The checks read a boolean back from the device for every distribution built and every ``log_prob`` taken:
    six host syncs per SAC gradient step. :meth:`MaxEntOffPolicyAlgorithm.train` turns them off (torch documents
    them as a debugging aid that may be expensive); data collection and ``predict`` keep them, so a policy whose
    weights went NaN during an update still raises SB3's ``ValueError`` at the next action it takes.
    """
    previous = th.distributions.Distribution._validate_args
    th.distributions.Distribution.set_default_validate_args(enabled)
    try:
        yield
    finally:
        th.distributions.Distribution.set_default_validate_args(previous)


class MaxEntOffPolicyAlgorithm(SafeLoadingMixin, PolicyEnsembleMixin, StepGraphMixin, OffPolicyAlgorithm):
    """SB3's ``OffPolicyAlgorithm`` with the maximum-entropy pieces every algorithm here shares.

    A subclass passes ``ent_coef`` and ``target_entropy`` and implements :meth:`_check_action_space`,
    :meth:`_gradient_step` and, where alpha can be learned, :meth:`_default_target_entropy`; its policy has
    ``actor``, ``critic`` and ``critic_target``. It gets:

    - ``self.temperature`` (:class:`~sb3_maxent.common.temperature.Temperature`), saved and loaded with
      the model (``log_ent_coef`` and its optimizer); ``target_entropy_spec`` keeps the constructor's
      ``target_entropy`` and :attr:`target_entropy` is the target now, a float,
    - the target networks' update, every ``target_update_interval`` gradient steps over the whole run (SB3's
      SAC counts within one ``train()`` call, so with ``gradient_steps=1`` its interval has no effect), or
      every ``target_update_interval`` environment steps as SB3's DQN (:attr:`TARGET_UPDATE_UNIT`),
    - :meth:`train`: the loop over gradient steps, the temperature update and the ``train/ent_coef``,
      ``train/entropy``, ``train/target_entropy``, ``train/ent_coef_loss`` logger keys; a subclass writes
      only :meth:`_gradient_step`.

    :param ent_coef: temperature alpha: a float, ``"auto"``, ``"auto_<init>"`` or an annealing string
        (see :mod:`sb3_maxent.common.temperature`)
    :param target_entropy: target entropy of the automatic mode: ``"auto"`` (the algorithm's heuristic),
        a float, or an annealing string such as ``"lin_0.6_0.1"``
    :param target_update_interval: update the target networks every this many gradient steps
    :param entropy: the entropy measure, ``"shannon"``, ``"tsallis"`` or ``"renyi"``
        (:mod:`sb3_maxent.common.entropies`)
    :param entropic_index: Tsallis' q (``entropy="tsallis"``)
    :param order: Rényi's order beta (``entropy="renyi"``)
    :param n_policies: K, the number of policies of an ensemble (Chen & Peng 2019); 1 is no ensemble.
        See :meth:`_setup_ensemble`.
    :param ensemble_predict: how :meth:`predict` acts outside data collection with an ensemble:
        ``"value"`` (the member whose deterministic action the critics value most, per state, acts) or
        ``"first"`` (member 0 acts)
    :param precision: ``"fp32"`` (default) or ``"bf16"``: the gradient steps' forward and backward passes under
        ``torch.autocast`` in bfloat16, with float32 weights, optimizer states and losses (docs/guide/performance.md)
    :param matmul_precision: ``None`` (default: leave torch's setting) or a value of
        ``torch.set_float32_matmul_precision`` (``"highest"``, ``"high"``, ``"medium"``) used during the
        gradient steps only. ``"medium"`` lets float32 matrix products run in bfloat16 where the hardware has
        it (AMX CPUs, recent GPUs): faster, less precise; opt in (docs/guide/performance.md)
    :param cuda_graph: **experimental** (its capture tests have not yet run on a GPU): capture each gradient step
        in a CUDA graph and replay it (:mod:`sb3_maxent.common.step_graph`): fewer kernel launches on a GPU;
        default ``False``. Not with prioritized replay or gSDE. Without CUDA it warns once and runs the same step
        uncaptured
    :param kwargs: everything else goes to SB3's ``OffPolicyAlgorithm``
    """

    temperature: Temperature
    entropy_measure: EntropyMeasure

    #: Whether alpha can be learned (``ent_coef="auto"``); a class that cannot says why in the next attribute, and
    #: has no target entropy (nor :meth:`_default_target_entropy`).
    LEARNABLE_TEMPERATURE: ClassVar[bool] = True
    FIXED_TEMPERATURE_REASON: ClassVar[str] = ""
    #: What ``target_update_interval`` counts: ``"gradient_step"`` (over the whole run) or ``"env_step"`` (as SB3's
    #: DQN, so that DQN's hyperparameters carry over).
    TARGET_UPDATE_UNIT: ClassVar[str] = "gradient_step"

    def __init__(
        self,
        policy: Any,
        env: Any,
        *args: Any,
        ent_coef: float | str = "auto",
        target_entropy: float | str = "auto",
        target_update_interval: int = 1,
        entropy: str = "shannon",
        entropic_index: float = 1.5,
        order: float = 2.0,
        n_policies: int = 1,
        ensemble_predict: str = "value",
        matmul_precision: str | None = None,
        precision: str = "fp32",
        cuda_graph: bool = False,
        **kwargs: Any,
    ):
        if check_ent_coef(ent_coef) and not self.LEARNABLE_TEMPERATURE:
            raise ValueError(
                f"{type(self).__name__} does not learn its temperature (ent_coef={ent_coef!r}): "
                f"{self.FIXED_TEMPERATURE_REASON}"
            )
        check_precision(precision, matmul_precision)
        self._init_ensemble(n_policies, ensemble_predict)
        make_entropy_measure(entropy, entropic_index, order)  # fails early on a bad measure (built in _setup_model)
        if not (isinstance(target_entropy, str) and target_entropy == "auto"):
            parse_annealed(target_entropy, "target_entropy")
        if int(target_update_interval) < 1:
            raise ValueError(f"target_update_interval must be >= 1, got {target_update_interval}")
        buffer_class = kwargs.get("replay_buffer_class")
        uses_package_buffer = isinstance(buffer_class, type) and issubclass(buffer_class, ProgressAwareReplayBuffer)
        if kwargs.get("n_steps", 1) > 1 and uses_package_buffer:
            # SB3 only warns and then ignores n_steps with a custom buffer (SB3 issue #2274)
            raise ValueError(
                f"n_steps={kwargs['n_steps']} cannot be combined with {buffer_class.__name__}: n-step returns need "
                "SB3's NStepReplayBuffer. Use n_steps=1 with this buffer, or drop replay_buffer_class."
            )
        self._init_step_graph(cuda_graph, buffer_class, kwargs.get("use_sde", False))
        # SB3 writes use_sde into policy_kwargs: copy it so that the caller's dict is left as it was
        kwargs["policy_kwargs"] = dict(kwargs.get("policy_kwargs") or {})
        if env is not None:
            # Check before SB3 does: its checks are bare asserts that do not say what to use instead
            env = maybe_make_env(env, kwargs.get("verbose", 0))
            self._check_action_space(env.action_space)
        # OffPolicyAlgorithm's __init__ by name, not super(): MaxEntSAC is also a subclass of SB3's SAC, whose
        # __init__ and _setup_model (next in its MRO) must not run; this class does their work
        OffPolicyAlgorithm.__init__(self, policy, env, *args, **kwargs)
        self.ent_coef = ent_coef
        self.target_entropy_spec = target_entropy
        self.target_update_interval = int(target_update_interval)
        if self.TARGET_UPDATE_UNIT == "env_step":
            self._n_calls = 0  # env steps (calls of _on_step), as SB3's DQN counts them
        self.entropy, self.entropic_index, self.order = entropy, entropic_index, order
        self.matmul_precision = matmul_precision
        self.precision = precision

    # -- hooks for subclasses ---------------------------------------------------------------------
    def _default_target_entropy(self) -> float | str | AnnealedValue:
        """Target entropy used for ``target_entropy="auto"``: a documented function of the action space. Only
        called where alpha can be learned (:attr:`LEARNABLE_TEMPERATURE`)."""
        raise NotImplementedError

    def _check_action_space(self, action_space: spaces.Space) -> None:
        """Raise a clear error (a ``ValueError`` naming what to use instead) for unsupported action spaces."""

    # -- shared machinery -------------------------------------------------------------------------
    def _setup_model(self) -> None:
        self._check_action_space(self.action_space)  # again: load() builds the model without an env
        self.entropy_measure = make_entropy_measure(self.entropy, self.entropic_index, self.order)
        self._adopt_saved_target_entropy(self.__dict__.pop("target_entropy", None))
        with warnings.catch_warnings():
            if self._n_step_buffer_is_set_up():  # a reloaded n-step model: SB3's warning would be false
                warnings.filterwarnings(
                    "ignore", message=r"`n_steps=\d+` is ignored because a custom", category=UserWarning
                )
            OffPolicyAlgorithm._setup_model(self)  # by name: see __init__
        self._create_aliases()
        self._setup_ensemble(self.actor)
        self._batch_norm_stats = get_parameters_by_name(self.critic, ["running_"])
        self._batch_norm_stats_target = get_parameters_by_name(self.critic_target, ["running_"])
        self._setup_temperature()
        for optimizer in self._optimizers():
            clear_autocast_cache_after_steps(optimizer)
        self._setup_step_graph(self._optimizers())

    def _n_step_buffer_is_set_up(self) -> bool:
        """Whether ``replay_buffer_class`` is SB3's ``NStepReplayBuffer`` with this model's ``n_steps`` and
        ``gamma``: what SB3 itself set up from ``n_steps``, and saved (SB3 then warns, wrongly, on load)."""
        kwargs = self.replay_buffer_kwargs or {}
        return (
            self.replay_buffer_class is NStepReplayBuffer
            and kwargs.get("n_steps") == self.n_steps
            and kwargs.get("gamma") == self.gamma
        )

    def _create_aliases(self) -> None:
        self.actor = self.policy.actor
        self.critic = self.policy.critic
        self.critic_target = self.policy.critic_target

    def _saved_values(self) -> dict[str, Any]:
        """The constructor's ``target_entropy`` also under that name, as files of earlier builds hold it (they read
        it from there); MaxEntSAC writes SAC's float there instead (``SACAttributesMixin``)."""
        return {**super()._saved_values(), "target_entropy": self.target_entropy_spec}

    def _adopt_saved_target_entropy(self, saved: Any) -> None:
        """A file saved before ``target_entropy_spec`` holds the constructor's ``target_entropy`` under that name."""
        if saved is not None:
            self.target_entropy_spec = saved

    def _setup_temperature(self) -> None:
        target = None  # alpha is never learned: no target
        if self.LEARNABLE_TEMPERATURE:
            spec = self.target_entropy_spec
            target = self._default_target_entropy() if isinstance(spec, str) and spec == "auto" else spec
        self.temperature = Temperature(
            self.ent_coef,
            target_entropy=target,
            learning_rate=self.lr_schedule(1),
            device=self.device,
        )

    @property
    def target_entropy(self) -> float | None:
        """The target entropy now, a float (SAC's ``target_entropy``): the temperature's target at the current
        progress; None before the model is set up, and where alpha is never learned. The constructor's
        ``target_entropy`` (``"auto"``, a float or an annealing string) is ``target_entropy_spec``."""
        temperature = self.__dict__.get("temperature")
        target = None if temperature is None else temperature.target_entropy(self._current_progress_remaining)
        return None if target is None else float(target)

    def _sample_replay(self, batch_size: int) -> ReplayBufferSamples | PrioritizedReplayBufferSamples:
        """A batch from the replay buffer; buffers that anneal (ERE's eta, PER's beta) get the progress first."""
        if isinstance(self.replay_buffer, ProgressAwareReplayBuffer):
            self.replay_buffer.set_progress(self._current_progress_remaining)
        return self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]

    def _update_priorities(self, replay_data: ReplayBufferSamples, td_errors: th.Tensor) -> None:
        """With prioritized replay, new priorities from the TD errors (B, n_critics): mean of |Q_i - y|."""
        if isinstance(replay_data, PrioritizedReplayBufferSamples):
            priorities = td_errors.abs().mean(dim=1).cpu().numpy()
            self.replay_buffer.update_priorities(replay_data.indices, priorities)  # type: ignore[union-attr]

    def _record_q_stats(self, current_q_values: th.Tensor, target_q_values: th.Tensor) -> None:
        """Diagnostics of the step's Q-values (all critics) and targets, logged as ``train/q_mean``, ``q_std``,
        ``q_min``, ``q_max`` and ``target_q_mean``: diverging critics show here before the return drops. Tensors on
        the device, averaged over a ``train()`` call's gradient steps like every logged value."""
        q = current_q_values.detach().float()
        self._q_stats = {
            "q_mean": q.mean(),
            "q_std": q.std() if q.numel() > 1 else th.zeros((), device=q.device),
            "q_min": q.min(),
            "q_max": q.max(),
            "target_q_mean": target_q_values.detach().float().mean(),
        }

    def _critic_step(
        self, current_q_values: th.Tensor, target_q_values: th.Tensor, replay_data: ReplayBufferSamples
    ) -> th.Tensor:
        """One optimizer step of the critics on :func:`~sb3_maxent.common.losses.critic_loss` (importance-weighted
        under prioritized replay, whose priorities it updates from the TD errors); returns the loss."""
        loss, td_errors = critic_loss(current_q_values, target_q_values, getattr(replay_data, "weights", None))
        self._record_q_stats(current_q_values, target_q_values)
        self._update_priorities(replay_data, td_errors)
        self.critic.optimizer.zero_grad()
        loss.backward()
        self.critic.optimizer.step()
        return loss

    def _optimizers(self) -> list[th.optim.Optimizer]:
        """Optimizers whose learning rate follows ``learning_rate`` (the temperature's included, as in SB3)."""
        optimizers = [*(actor.optimizer for actor in self.actors), self.critic.optimizer]
        if self.temperature.optimizer is not None:
            optimizers.append(self.temperature.optimizer)
        return optimizers

    def _target_networks(self) -> list[tuple[th.nn.Module, th.nn.Module]]:
        """(network, its target) pairs that :meth:`_update_target_networks` averages: the critics; DSPG adds
        its target policy."""
        return [(self.critic, self.critic_target)]

    def _update_target_networks(self) -> None:
        """Polyak update ``target <- tau net + (1 - tau) target`` of every :meth:`_target_networks` pair on schedule,
        when :attr:`TARGET_UPDATE_UNIT` is ``"gradient_step"``.

        Called once per gradient step, *after* incrementing ``self._n_updates``. ``tau=1`` with
        ``target_update_interval=N`` gives hard updates every N gradient steps.
        """
        if self.TARGET_UPDATE_UNIT == "gradient_step" and self._n_updates % self.target_update_interval == 0:
            self._polyak_update_targets()

    def _on_step(self) -> None:
        """After each environment step (SB3's hook): when :attr:`TARGET_UPDATE_UNIT` is ``"env_step"``, the target
        networks' update every ``target_update_interval`` env steps of all envs together, as SB3's DQN does."""
        if self.TARGET_UPDATE_UNIT == "env_step":
            self._n_calls += 1
            if self._n_calls % max(self.target_update_interval // self.n_envs, 1) == 0:
                self._polyak_update_targets()

    def _polyak_update_targets(self) -> None:
        """``target <- tau net + (1 - tau) target`` for every :meth:`_target_networks` pair, now."""
        pairs = self._target_networks()
        params = [param for network, _ in pairs for param in network.parameters()]
        target_params = [param for _, target in pairs for param in target.parameters()]
        polyak_update_foreach(params, target_params, self.tau)
        # Running statistics (batch norm) are copied, not averaged (SB3 issue #996).
        polyak_update_foreach(self._batch_norm_stats, self._batch_norm_stats_target, 1.0)

    def _gradient_step(
        self, replay_data: ReplayBufferSamples, ent_coef: th.Tensor, discounts: th.Tensor | float
    ) -> tuple[th.Tensor | None, dict[str, float]]:
        """One update of the critics and the actor on a batch: the algorithm's own maths.

        :param replay_data: the batch (with ``weights`` and ``indices`` under prioritized replay)
        :param ent_coef: alpha for this step (the temperature is updated after this call)
        :param discounts: gamma, or the per-sample discounts of n-step returns
        :return: the policy's entropy per state (B,), detached, for the temperature (``None`` for a policy without
            an entropy estimate, whose temperature is then constant or annealed); and the losses to log
        """
        raise NotImplementedError

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """``gradient_steps`` updates: the algorithm's :meth:`_gradient_step`, then alpha, then the targets."""
        with float32_matmul_precision(self.matmul_precision), distribution_validation(False):
            self._train(gradient_steps, batch_size)

    def _train(self, gradient_steps: int, batch_size: int) -> None:
        self.policy.set_training_mode(True)
        for actor in self.actors[1:]:
            actor.set_training_mode(True)
        self._update_learning_rate(self._optimizers())
        progress_remaining = self._current_progress_remaining
        # an annealed target moves between train() calls, not within one
        target_entropy = self.temperature.target_entropy(progress_remaining)
        graphed_step = None
        if self.cuda_graph:
            graphed_step = self._graphed_step(
                self._step, self.temperature, progress_remaining, target_entropy, self._optimizers()
            )
        # Per-step values stay tensors on the device; they are averaged and read once per train() call
        # (log_means), so the loop has no host sync (issue 21): only prioritized replay reads its TD errors.
        logs: dict[str, list[th.Tensor]] = defaultdict(list)
        for _ in range(gradient_steps):
            replay_data = self._sample_replay(batch_size)
            if graphed_step is None:
                # alpha of this step; a learned alpha is updated after the critic and actor steps
                ent_coef = self.temperature.value(progress_remaining)
                values = self._step(replay_data, ent_coef, target_entropy)
            else:
                values = graphed_step(replay_data)
            for key, value in values.items():
                logs[key].append(value)
            self._n_updates += 1
            self._update_target_networks()

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for key, value in log_means(logs).items():
            self.logger.record(f"train/{key}", value)
        if target_entropy is not None:  # None where alpha is never learned
            self.logger.record("train/target_entropy", target_entropy)
        self._record_buffer_state()

    def _record_buffer_state(self) -> None:
        """What the replay buffer decided last: ERE's window ``c_k`` (transitions), PER's beta and largest
        priority."""
        buffer = self.replay_buffer
        if isinstance(buffer, EREReplayBuffer):
            self.logger.record("train/ere_window", buffer.last_window)
        if isinstance(buffer, PrioritizedReplayBuffer):
            self.logger.record("train/per_beta", buffer.beta)
            self.logger.record("train/per_max_priority", buffer.max_priority)

    def _step(
        self, replay_data: ReplayBufferSamples, ent_coef: th.Tensor, target_entropy: float | th.Tensor | None
    ) -> dict[str, th.Tensor]:
        """One gradient step: the algorithm's :meth:`_gradient_step`, then alpha's; returns the values to log
        (tensors on the device)."""
        # n-step buffers give gamma**k per sample (k < n at episode ends)
        discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
        self._q_stats = None
        # one autocast context per step (precision="bf16"): its cached bf16 weights never outlive the step, and
        # every optimizer step clears them (clear_autocast_cache_after_steps, registered in _setup_model); a
        # graph capture takes no cache
        with mixed_precision(self.precision, self.device, cache_weights=not self.cuda_graph):
            entropy, losses = self._gradient_step(replay_data, ent_coef, discounts)
        values = dict(losses)
        if self._q_stats is not None:
            values.update(self._q_stats)
        values["ent_coef"] = ent_coef
        if entropy is not None:  # None: the policy has no entropy estimate (SQL), alpha is not learned
            values["entropy"] = entropy.mean()
            loss_ent_coef = self.temperature.update(entropy, target_entropy=target_entropy)
            if loss_ent_coef is not None:
                values["ent_coef_loss"] = loss_ent_coef
        return values

    def learn(
        self: SelfMaxEntAlgorithm,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str | None = None,
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfMaxEntAlgorithm:
        """SB3's ``learn``; TensorBoard runs are named after the class (``SACD_1``, ``MaxEntSAC_1``, ...). Each of
        :data:`LEARN_CHECKS` may refuse ``callback`` first."""
        for check in LEARN_CHECKS:
            check(self, callback)
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name or type(self).__name__,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _excluded_save_params(self) -> list[str]:
        # The temperature is rebuilt from ``ent_coef`` on load; its tensors travel with ``th.save``.
        return [
            *super()._excluded_save_params(),
            "_q_stats",
            "actor",
            "critic",
            "critic_target",
            "temperature",
            "entropy_measure",
            "_batch_norm_stats",
            "_batch_norm_stats_target",
        ]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "actor.optimizer", "critic.optimizer", *self._ensemble_save_params()]
        variables: list[str] = []
        if self.temperature.learned:
            state_dicts.append("temperature.optimizer")
            variables.append("temperature.log_ent_coef")
        return state_dicts, variables

    def _expected_variable_shapes(self) -> dict[str, tuple[int, ...]]:
        return {"temperature.log_ent_coef": (1,)} if self.temperature.learned else {}
