"""Base class of the package's off-policy algorithms: SB3's loop plus the shared temperature."""

from __future__ import annotations

import contextlib
import copy
import io
import pathlib
import warnings
from collections import defaultdict
from collections.abc import Iterator
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import maybe_make_env
from stable_baselines3.common.buffers import DictReplayBuffer, NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.preprocessing import get_action_dim, get_obs_shape
from stable_baselines3.common.save_util import recursive_getattr
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, PyTorchObs, ReplayBufferSamples
from stable_baselines3.common.utils import get_device, get_parameters_by_name
from stable_baselines3.her.her_replay_buffer import HerReplayBuffer

from sb3_maxent.common.buffers import PrioritizedReplayBufferSamples, ProgressAwareReplayBuffer
from sb3_maxent.common.entropies import EntropyMeasure, make_entropy_measure
from sb3_maxent.common.losses import critic_loss
from sb3_maxent.common.optimizers import policy_optimizer_kwargs
from sb3_maxent.common.schedules import AnnealedValue, parse_annealed
from sb3_maxent.common.serialization import ModelArchive, ModelLoadError, check_finite_tensors, load_pickle
from sb3_maxent.common.target_updates import polyak_update_foreach
from sb3_maxent.common.temperature import Temperature, check_ent_coef

SelfMaxEntAlgorithm = TypeVar("SelfMaxEntAlgorithm", bound="MaxEntOffPolicyAlgorithm")

#: Rules of ``predict`` for an ensemble outside data collection.
ENSEMBLE_PREDICT_RULES = ("value", "first")
#: Accepted ``precision`` values.
PRECISIONS = ("fp32", "bf16")
_warned_bf16 = False


def bf16_is_fast(device: th.device) -> bool:
    """Whether bfloat16 products run on dedicated hardware: a CUDA device, or a CPU with AMX or AVX-512 BF16."""
    if device.type == "cuda":
        return True
    cpu = getattr(th, "cpu", None)
    checks = [getattr(cpu, name, None) for name in ("_is_amx_tile_supported", "_is_avx512_bf16_supported")]
    return any(check() for check in checks if check is not None)


@contextlib.contextmanager
def mixed_precision(precision: str, device: th.device) -> Iterator[None]:
    """``torch.autocast`` in bfloat16 for ``precision="bf16"`` where the hardware runs it fast; elsewhere (a CPU
    without AMX or AVX-512 BF16, where bf16 is slower) it warns once and keeps float32."""
    global _warned_bf16
    if precision != "bf16":
        yield
        return
    if not bf16_is_fast(device):
        if not _warned_bf16:
            message = "precision='bf16': this CPU has neither AMX nor AVX-512 BF16; training stays in float32"
            warnings.warn(message, stacklevel=3)
            _warned_bf16 = True
        yield
        return
    with th.autocast(device_type=device.type, dtype=th.bfloat16):
        yield


#: Accepted ``matmul_precision`` values: None leaves torch's global setting alone.
MATMUL_PRECISIONS = (None, "highest", "high", "medium")


@contextlib.contextmanager
def float32_matmul_precision(precision: str | None) -> Iterator[None]:
    """``torch.set_float32_matmul_precision(precision)`` within the block, the previous setting after it."""
    if precision is None:
        yield
        return
    previous = th.get_float32_matmul_precision()
    th.set_float32_matmul_precision(precision)
    try:
        yield
    finally:
        th.set_float32_matmul_precision(previous)


class MaxEntOffPolicyAlgorithm(OffPolicyAlgorithm):
    """SB3's ``OffPolicyAlgorithm`` with the maximum-entropy pieces every algorithm here shares.

    A subclass passes ``ent_coef`` and ``target_entropy`` and implements :meth:`_default_target_entropy`,
    :meth:`_check_action_space` and :meth:`_gradient_step`; its policy has ``actor``, ``critic`` and
    ``critic_target``. It gets:

    - ``self.temperature`` (:class:`~sb3_maxent.common.temperature.Temperature`), saved and loaded with
      the model (``log_ent_coef`` and its optimizer),
    - :meth:`_update_target_networks`, counting ``target_update_interval`` in gradient steps over the
      whole run (SB3's SAC counts within one ``train()`` call, so with ``gradient_steps=1`` its interval
      has no effect),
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
    :param kwargs: everything else goes to SB3's ``OffPolicyAlgorithm``
    """

    temperature: Temperature
    entropy_measure: EntropyMeasure

    #: Whether alpha can be learned (``ent_coef="auto"``); a class that cannot says why in the next attribute.
    LEARNABLE_TEMPERATURE: ClassVar[bool] = True
    FIXED_TEMPERATURE_REASON: ClassVar[str] = ""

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
        **kwargs: Any,
    ):
        check_ent_coef(ent_coef)
        if not self.LEARNABLE_TEMPERATURE and isinstance(ent_coef, str) and ent_coef.strip().lower().startswith("auto"):
            raise ValueError(
                f"{type(self).__name__} does not learn its temperature (ent_coef={ent_coef!r}): "
                f"{self.FIXED_TEMPERATURE_REASON}"
            )
        if matmul_precision not in MATMUL_PRECISIONS:
            raise ValueError(
                f"matmul_precision={matmul_precision!r}: use None (torch's setting) or one of {MATMUL_PRECISIONS[1:]}"
            )
        if precision not in PRECISIONS:
            raise ValueError(f"precision={precision!r}: use 'fp32' (the default) or 'bf16' (mixed precision)")
        if int(n_policies) != n_policies or n_policies < 1:
            raise ValueError(f"n_policies must be a positive integer (1: no ensemble), got {n_policies!r}")
        if ensemble_predict not in ENSEMBLE_PREDICT_RULES:
            raise ValueError(f"ensemble_predict={ensemble_predict!r}: use one of {ENSEMBLE_PREDICT_RULES}")
        make_entropy_measure(entropy, entropic_index, order)  # fails early on a bad measure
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
        self.target_entropy = target_entropy
        self.target_update_interval = int(target_update_interval)
        self.entropy, self.entropic_index, self.order = entropy, entropic_index, order
        self.n_policies, self.ensemble_predict = int(n_policies), ensemble_predict
        self.matmul_precision = matmul_precision
        self.precision = precision
        self._episode_members: np.ndarray | None = None
        self._collecting = False

    # -- hooks for subclasses ---------------------------------------------------------------------
    def _default_target_entropy(self) -> float | str | AnnealedValue:
        """Target entropy used for ``target_entropy="auto"``: a documented function of the action space."""
        raise NotImplementedError

    def _check_action_space(self, action_space: spaces.Space) -> None:
        """Raise a clear error (a ``ValueError`` naming what to use instead) for unsupported action spaces."""

    # -- shared machinery -------------------------------------------------------------------------
    def _setup_model(self) -> None:
        self._check_action_space(self.action_space)  # again: load() builds the model without an env
        self.entropy_measure = make_entropy_measure(self.entropy, self.entropic_index, self.order)
        with warnings.catch_warnings():
            if self._n_step_buffer_is_set_up():  # a reloaded n-step model: SB3's warning would be false
                warnings.filterwarnings(
                    "ignore", message=r"`n_steps=\d+` is ignored because a custom", category=UserWarning
                )
            OffPolicyAlgorithm._setup_model(self)  # by name: see __init__
        self._create_aliases()
        self._setup_ensemble()
        self._batch_norm_stats = get_parameters_by_name(self.critic, ["running_"])
        self._batch_norm_stats_target = get_parameters_by_name(self.critic_target, ["running_"])
        self._setup_temperature()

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

    # -- ensembles of policies (Chen & Peng 2019, arXiv 1902.05551, after bootstrapped DQN) ----------
    def _setup_ensemble(self) -> None:
        """With ``n_policies = K > 1``: K actors, one replay buffer, shared critics and temperature.

        Member 0 is the policy's ``actor``; members 1..K-1 live in ``policy.extra_actors`` (so the policy's
        state dict and ``save`` hold them all), each with its own optimizer. Every gradient step updates
        every member on the same batch against the shared critics, whose soft target averages the
        members' soft values (the uniform mixture of the members, which is what collects the data). Each
        episode of each env is played by one member drawn uniformly with a generator seeded by ``seed``.
        """
        self.actors = [self.actor] if hasattr(self, "actor") else []  # SoftDQN has no actor
        if self.n_policies == 1:
            return
        if getattr(self, "exploration", None) is not None:
            raise ValueError(f"exploration={self.exploration!r} does not combine with n_policies > 1 (yet)")
        extra = []
        for _ in range(self.n_policies - 1):
            actor = self.policy.make_actor()
            actor.optimizer = self.policy.optimizer_class(  # type: ignore[call-arg]
                actor.parameters(), lr=self.lr_schedule(1), **policy_optimizer_kwargs(self.policy)
            )
            extra.append(actor)
        self.policy.extra_actors = th.nn.ModuleList(extra)
        self.actors = [self.actor, *extra]
        # load() restores the generator saved with the model before it calls _setup_model
        self._ensemble_rng = getattr(self, "_ensemble_rng", None) or np.random.default_rng(self.seed)

    def _draw_members(self, env_indices: np.ndarray) -> None:
        """Draw the member that plays the next episode of each env in ``env_indices``."""
        if self._episode_members is None or len(self._episode_members) != self.n_envs:
            self._episode_members = self._ensemble_rng.integers(self.n_policies, size=self.n_envs)
        else:
            self._episode_members[env_indices] = self._ensemble_rng.integers(self.n_policies, size=len(env_indices))

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> Any:
        result = super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)
        if self.n_policies > 1 and (reset_num_timesteps or self._episode_members is None):
            self._draw_members(np.arange(self.n_envs))  # the env was reset: new episodes
        return result

    def _store_transition(
        self,
        replay_buffer: Any,
        buffer_action: np.ndarray,
        new_obs: Any,
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        if self.n_policies > 1 and dones.any():
            self._draw_members(np.flatnonzero(dones))

    def _sample_action(
        self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        self._collecting = True  # predict() acts with each env's member of the episode
        try:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        finally:
            self._collecting = False

    def _ensemble_score(self, observations: PyTorchObs, actions: th.Tensor) -> th.Tensor:
        """Value of ``actions`` (in the policy's action format) under the critics, shape (B,): min over critics."""
        raise NotImplementedError

    def _best_members(self, observation: Any) -> np.ndarray:
        """Per state, the member whose deterministic action has the highest :meth:`_ensemble_score`."""
        self.policy.set_training_mode(False)
        for actor in self.actors[1:]:  # the policy's set_training_mode reaches member 0 only
            actor.set_training_mode(False)
        obs_tensor, _ = self.policy.obs_to_tensor(observation)
        with th.no_grad():
            scores = th.stack([self._ensemble_score(obs_tensor, actor(obs_tensor, True)) for actor in self.actors])
        return scores.argmax(dim=0).cpu().numpy()

    def _members_predict(self, observation: Any, members: np.ndarray, deterministic: bool, **kwargs: Any) -> Any:
        """SB3's ``predict`` with member ``members[i]`` acting on row i (each distinct member runs once)."""
        per_member = {}
        try:
            for k in np.unique(members):
                self.policy.actor = self.actors[k]
                per_member[k] = super().predict(observation, deterministic=deterministic, **kwargs)
        finally:
            self.policy.actor = self.actors[0]
        first = per_member[members[0]]
        if len(per_member) == 1:
            return first
        actions = np.stack([per_member[k][0][i] for i, k in enumerate(members)])
        return actions, first[1]

    def predict(
        self,
        observation: Any,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's ``predict``; with an ensemble, the acting member follows ``ensemble_predict``.

        During data collection each env's member of the episode acts. Otherwise ``"first"`` lets member
        0 act and ``"value"`` the member whose deterministic action the (shared) critics value most at that
        state, which then acts deterministically or samples as asked (EAC's value-based selection).
        """
        kwargs = dict(state=state, episode_start=episode_start)
        if self.n_policies == 1 or (not self._collecting and self.ensemble_predict == "first"):
            return super().predict(observation, deterministic=deterministic, **kwargs)
        if self._collecting:
            if self._episode_members is None:
                self._draw_members(np.arange(self.n_envs))
            members = self._episode_members
        else:
            members = self._best_members(observation)
        return self._members_predict(observation, members, deterministic, **kwargs)

    def _setup_temperature(self) -> None:
        target = self._default_target_entropy() if self.target_entropy == "auto" else self.target_entropy
        self.temperature = Temperature(
            self.ent_coef,
            target_entropy=target,
            learning_rate=self.lr_schedule(1),
            device=self.device,
        )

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

    def _critic_step(
        self, current_q_values: th.Tensor, target_q_values: th.Tensor, replay_data: ReplayBufferSamples
    ) -> th.Tensor:
        """One optimizer step of the critics on :func:`~sb3_maxent.common.losses.critic_loss` (importance-weighted
        under prioritized replay, whose priorities it updates from the TD errors); returns the loss."""
        loss, td_errors = critic_loss(current_q_values, target_q_values, getattr(replay_data, "weights", None))
        # diagnostics (train/q_mean, train/target_q_mean): diverging critics show here before the return drops
        self._q_stats = (current_q_values.detach().mean(), target_q_values.detach().mean())
        self._update_priorities(replay_data, td_errors)
        self.critic.optimizer.zero_grad()
        loss.backward()
        self.critic.optimizer.step()
        return loss

    def _actors_step(self, losses: list[th.Tensor]) -> float:
        """One optimizer step of every actor (the ensemble's members, or the one actor) on its own loss: the
        losses are summed for one backward pass, each reaching only its own member's parameters. Returns their mean.
        """
        for actor in self.actors:
            actor.optimizer.zero_grad()
        total = th.stack(losses)
        total.sum().backward()
        for actor in self.actors:
            actor.optimizer.step()
        return total.mean().item()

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
        """Polyak update ``target <- tau net + (1 - tau) target`` of every :meth:`_target_networks` pair on schedule.

        Call once per gradient step, *after* incrementing ``self._n_updates``. ``tau=1`` with
        ``target_update_interval=N`` gives hard updates every N gradient steps.
        """
        if self._n_updates % self.target_update_interval == 0:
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
        with float32_matmul_precision(self.matmul_precision), mixed_precision(self.precision, self.device):
            self._train(gradient_steps, batch_size)

    def _train(self, gradient_steps: int, batch_size: int) -> None:
        self.policy.set_training_mode(True)
        for actor in self.actors[1:]:
            actor.set_training_mode(True)
        self._update_learning_rate(self._optimizers())
        progress_remaining = self._current_progress_remaining
        logs: dict[str, list[float]] = defaultdict(list)
        q_stats: list[th.Tensor] = []
        for _ in range(gradient_steps):
            replay_data = self._sample_replay(batch_size)
            # n-step buffers give gamma**k per sample (k < n at episode ends)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
            # alpha of this step; a learned alpha is updated after the critic and actor steps
            ent_coef = self.temperature.value(progress_remaining)
            self._q_stats = None
            entropy, losses = self._gradient_step(replay_data, ent_coef, discounts)
            for key, value in losses.items():
                logs[key].append(value)
            if self._q_stats is not None:  # kept as tensors: read once per train() call, not once per step
                q_stats.append(th.stack(self._q_stats))
            logs["ent_coef"].append(ent_coef.item())
            if entropy is not None:  # None: the policy has no entropy estimate (SQL), alpha is not learned
                logs["entropy"].append(entropy.mean().item())
                loss_ent_coef = self.temperature.update(entropy, progress_remaining)
                if loss_ent_coef is not None:
                    logs["ent_coef_loss"].append(loss_ent_coef)
            self._n_updates += 1
            self._update_target_networks()

        if q_stats:
            q_mean, target_q_mean = th.stack(q_stats).mean(dim=0).tolist()
            logs["q_mean"], logs["target_q_mean"] = [q_mean], [target_q_mean]
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for key, values in logs.items():
            self.logger.record(f"train/{key}", float(np.mean(values)))
        if self.LEARNABLE_TEMPERATURE:  # no target is logged where alpha is never learned
            self.logger.record("train/target_entropy", self.temperature.target_entropy(progress_remaining))

    def learn(
        self: SelfMaxEntAlgorithm,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str | None = None,
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfMaxEntAlgorithm:
        """SB3's ``learn``; TensorBoard runs are named after the class (``SACD_1``, ``MaxEntSAC_1``, ...)."""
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
            "actors",
            "critic",
            "critic_target",
            "temperature",
            "entropy_measure",
            "_batch_norm_stats",
            "_batch_norm_stats_target",
        ]

    # -- safe loading (docs/guide/security.md) ----------------------------------------------------
    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfMaxEntAlgorithm],
        path: str | pathlib.Path | io.BufferedIOBase,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        trusted: bool = False,
        **kwargs: Any,
    ) -> SelfMaxEntAlgorithm:
        """SB3's ``load``, without running code from the file: pickled parts go through an allow-list.

        The zip is read once and checked before the model is built: members present, CRCs right, tensors
        readable and finite, every pickled entry of ``data`` a known data type. Any failure raises
        :class:`~sb3_maxent.common.serialization.ModelLoadError` naming the file and the part.

        The other parameters are SB3's.

        :param trusted: unpickle with cloudpickle as SB3 does (only for files you made yourself: it can
            run code from the file)
        :param custom_objects: as in SB3: entries of ``data`` to replace instead of decoding them
        """
        archive = ModelArchive(path, device=get_device(device), trusted=trusted, custom_objects=custom_objects)
        if isinstance(kwargs.get("policy_kwargs"), dict):
            kwargs["policy_kwargs"] = cls._with_added_policy_kwargs(kwargs["policy_kwargs"], archive)
        try:
            model = super().load(
                io.BytesIO(archive.raw),
                env=env,
                device=device,
                custom_objects=archive.sb3_custom_objects(),
                print_system_info=print_system_info,
                force_reset=force_reset,
                **kwargs,
            )
        except ModelLoadError as error:
            raise ModelLoadError(path, error.part, error.reason) from error
        except (KeyError, ValueError, RuntimeError, TypeError, AttributeError, AssertionError) as error:
            if isinstance(error.__context__, ModelLoadError):  # SB3's legacy-DQN patch failed on our error
                context = error.__context__
                raise ModelLoadError(path, context.part, context.reason) from error
            raise ModelLoadError(path, "model", f"{type(error).__name__}: {error}") from error
        model._check_variables(path)
        return model

    #: keys the algorithm writes into its own copy of ``policy_kwargs`` (SB3's OffPolicyAlgorithm adds ``use_sde``)
    ADDED_POLICY_KWARGS: ClassVar[tuple[str, ...]] = ("use_sde",)

    @classmethod
    def _with_added_policy_kwargs(cls, given: dict[str, Any], archive: ModelArchive) -> dict[str, Any]:
        """The caller's ``policy_kwargs`` plus the keys the algorithm added itself when it was saved, so that SB3's
        ``load`` does not report them as a difference (SB3 writes them into the caller's own dict; the package
        copies it first, so the caller's dict never has them)."""
        stored = archive.entries.get("policy_kwargs", archive.data.get("policy_kwargs"))
        if not isinstance(stored, dict):
            return given
        merged = dict(given)
        for key in cls.ADDED_POLICY_KWARGS:
            if key in stored and key not in merged:
                merged[key] = stored[key]
        return merged

    def _expected_variable_shapes(self) -> dict[str, tuple[int, ...]]:
        """Shapes of the plain tensors saved beside the state dicts (SB3 assigns them without a check)."""
        return {"temperature.log_ent_coef": (1,)} if self.temperature.learned else {}

    def _check_variables(self, path: Any) -> None:
        for name, shape in self._expected_variable_shapes().items():
            value = recursive_getattr(self, name)
            if tuple(value.shape) != shape:
                raise ModelLoadError(
                    path, "pytorch_variables.pth", f"{name} has shape {tuple(value.shape)}, not {shape}."
                )

    def set_parameters(
        self,
        load_path_or_dict: str | pathlib.Path | io.BufferedIOBase | dict[str, Any],
        exact_match: bool = True,
        device: th.device | str = "auto",
    ) -> None:
        """SB3's ``set_parameters``, all or nothing: on any failure the model keeps its previous parameters.

        Raises :class:`~sb3_maxent.common.serialization.ModelLoadError` for damaged files, missing
        objects, tensors of the wrong shape and NaN or inf values.
        """
        if isinstance(load_path_or_dict, dict):
            where: Any = "<parameters dict>"
            params = load_path_or_dict
            check_finite_tensors(params, where, "parameters")
        else:
            where = load_path_or_dict
            params = ModelArchive(load_path_or_dict, device=get_device(device), decode_data=False).params
        params = self._renamed_parameters(params)
        backup = copy.deepcopy(self.get_parameters())
        try:
            super().set_parameters(params, exact_match=exact_match, device=device)
            self._check_optimizer_states(where)
        except Exception as error:
            for name, state in backup.items():
                recursive_getattr(self, name).load_state_dict(state)
            if isinstance(error, ModelLoadError):
                raise
            if isinstance(error, (KeyError, ValueError, RuntimeError, TypeError, IndexError)):
                raise ModelLoadError(where, "parameters", f"{type(error).__name__}: {error}") from error
            raise

    #: names an earlier file may use for a part this class saves under another name (new name -> old name)
    LEGACY_PARAMETER_NAMES: ClassVar[dict[str, str]] = {}

    def _renamed_parameters(self, params: dict[str, Any]) -> dict[str, Any]:
        """``params`` with parts saved under an old name (:attr:`LEGACY_PARAMETER_NAMES`) under the current one."""
        expected = set(self._get_torch_save_params()[0])
        renamed = dict(params)
        for new, old in self.LEGACY_PARAMETER_NAMES.items():
            if new in expected and new not in renamed and old in renamed:
                renamed[new] = renamed.pop(old)
        return renamed

    def _check_optimizer_states(self, where: Any) -> None:
        """Adam's moments must match their parameters (``load_state_dict`` of an optimizer does not check)."""
        for name in self._get_torch_save_params()[0]:
            optimizer = recursive_getattr(self, name)
            if not isinstance(optimizer, th.optim.Optimizer):
                continue
            for group in optimizer.param_groups:
                for param in group["params"]:
                    for key, value in optimizer.state.get(param, {}).items():
                        if isinstance(value, th.Tensor) and value.dim() > 0 and value.shape != param.shape:
                            raise ModelLoadError(
                                where,
                                f"{name}.pth",
                                f"optimizer state {key!r} has shape {tuple(value.shape)} for a parameter of "
                                f"shape {tuple(param.shape)}.",
                            )

    def load_replay_buffer(
        self,
        path: str | pathlib.Path | io.BufferedIOBase,
        truncate_last_traj: bool = True,
        trusted: bool = False,
    ) -> None:
        """SB3's ``load_replay_buffer`` through the allow-list unpickler, checked before it replaces anything.

        The buffer must be a ``ReplayBuffer`` whose observation and action shapes and number of envs
        match this model, with finite contents; otherwise
        :class:`~sb3_maxent.common.serialization.ModelLoadError` is raised and the current buffer stays.

        The other parameters are SB3's.

        :param trusted: unpickle with cloudpickle as SB3 does (only for files you made yourself)
        """
        buffer = load_pickle(path, "replay buffer", trusted)
        self._check_replay_buffer(buffer, path)
        previous = self.replay_buffer
        self.replay_buffer = buffer
        try:
            if isinstance(buffer, HerReplayBuffer):
                if self.env is None:
                    raise ModelLoadError(path, "replay buffer", "a HerReplayBuffer needs the model to have an env.")
                buffer.set_env(self.env)
                if truncate_last_traj:
                    buffer.truncate_last_trajectory()
            # the saved device may not exist here (SB3 GH#1561)
            buffer.device = self.device
        except Exception:
            self.replay_buffer = previous
            raise

    def _check_replay_buffer(self, buffer: Any, path: Any) -> None:
        part = "replay buffer"
        if not isinstance(buffer, ReplayBuffer):
            raise ModelLoadError(path, part, f"the file holds a {type(buffer).__name__}, not a ReplayBuffer.")
        expected_obs = get_obs_shape(self.observation_space)
        if isinstance(buffer, DictReplayBuffer) != isinstance(expected_obs, dict) or (buffer.obs_shape != expected_obs):
            raise ModelLoadError(
                path, part, f"its observations have shape {buffer.obs_shape}, the model's have {expected_obs}."
            )
        if buffer.action_dim != get_action_dim(self.action_space) or buffer.n_envs != self.n_envs:
            raise ModelLoadError(
                path,
                part,
                f"it was filled with action_dim={buffer.action_dim}, n_envs={buffer.n_envs}; the model has "
                f"action_dim={get_action_dim(self.action_space)}, n_envs={self.n_envs}.",
            )
        arrays = (
            dict(buffer.observations) if isinstance(buffer, DictReplayBuffer) else {"observations": buffer.observations}
        )
        arrays.update(actions=buffer.actions, rewards=buffer.rewards)
        self._check_replay_buffer_layout(buffer, path)
        filled = buffer.buffer_size if buffer.full else buffer.pos
        for name, array in arrays.items():
            if np.issubdtype(array.dtype, np.floating) and not np.isfinite(array[:filled]).all():
                raise ModelLoadError(path, f"{part}/{name}", "it contains NaN or inf values.")

    def _check_replay_buffer_layout(self, buffer: ReplayBuffer, path: Any) -> None:
        """Every array of the buffer has the shape ``(buffer_size, n_envs, ...)`` and a numeric dtype that its
        space implies, and ``pos``/``full`` fit ``buffer_size``: a buffer that looks right outside but not inside
        would fail later in ``learn`` with a bare ``IndexError`` or ``ValueError``."""
        part = "replay buffer"
        size = buffer.buffer_size
        if not (isinstance(size, int) and size >= 1 and isinstance(buffer.full, (bool, np.bool_))):
            raise ModelLoadError(path, part, f"buffer_size={size!r} and full={buffer.full!r} are not valid.")
        if not (isinstance(buffer.pos, (int, np.integer)) and 0 <= buffer.pos < size):
            raise ModelLoadError(path, part, f"its position pos={buffer.pos!r} is outside [0, buffer_size={size}).")
        lead = (size, buffer.n_envs)
        expected: dict[str, tuple[Any, tuple[int, ...]]] = {}
        obs_shape = get_obs_shape(self.observation_space)
        names = ["observations"] + ([] if buffer.optimize_memory_usage else ["next_observations"])
        for name in names:
            if isinstance(obs_shape, dict):
                for key, shape in obs_shape.items():
                    space = self.observation_space[key]  # type: ignore[index]
                    expected[f"{name}/{key}"] = (getattr(buffer, name, {}).get(key), (*lead, *shape), space.dtype)
            else:
                expected[name] = (getattr(buffer, name, None), (*lead, *obs_shape), self.observation_space.dtype)
        expected["actions"] = (buffer.actions, (*lead, get_action_dim(self.action_space)), None)
        for name in ("rewards", "dones", "timeouts"):
            expected[name] = (getattr(buffer, name, None), lead, np.float32)
        for name, (array, shape, dtype) in expected.items():
            if not isinstance(array, np.ndarray) or array.shape != shape:
                found = array.shape if isinstance(array, np.ndarray) else type(array).__name__
                raise ModelLoadError(path, f"{part}/{name}", f"it has shape {found}, expected {shape}.")
            if array.dtype.kind not in "biuf" or (dtype is not None and array.dtype != np.dtype(dtype)):
                want = np.dtype(dtype) if dtype is not None else "a numeric dtype"
                raise ModelLoadError(path, f"{part}/{name}", f"it has dtype {array.dtype}, expected {want}.")

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "actor.optimizer", "critic.optimizer"]
        state_dicts += [f"policy.extra_actors.{i}.optimizer" for i in range(self.n_policies - 1)]
        variables: list[str] = []
        if self.temperature.learned:
            state_dicts.append("temperature.optimizer")
            variables.append("temperature.log_ent_coef")
        return state_dicts, variables
