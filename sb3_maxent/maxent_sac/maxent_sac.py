"""Soft Actor-Critic for continuous actions on the package's shared temperature layer (MaxEntSAC)."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.distributions import TanhBijector
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy, ContinuousCritic
from stable_baselines3.common.type_aliases import GymEnv, PyTorchObs, ReplayBufferSamples, Schedule
from stable_baselines3.sac import SAC
from stable_baselines3.sac.policies import Actor, SACPolicy

from sb3_maxent.common.action_spaces import check_bounded_box_action_space
from sb3_maxent.common.critics import critic_q_values
from sb3_maxent.common.entropies import (
    EntropyMeasure,
    gaussian_entropy,
    make_entropy_measure,
    tsallis_clamped_fraction,
)
from sb3_maxent.common.losses import actor_loss, soft_target
from sb3_maxent.common.observations import repeat_observations
from sb3_maxent.common.off_policy import MaxEntOffPolicyAlgorithm
from sb3_maxent.maxent_sac.exploration import oac_shifted_mean, q_upper_bound
from sb3_maxent.maxent_sac.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_maxent.maxent_sac.sac_compat import SACAttributesMixin


def continuous_target_entropy(action_dim: int, measure: EntropyMeasure) -> float:
    """Target entropy for ``action_dim`` continuous actions: ``-action_dim`` for Shannon (SB3's heuristic), and
    for Tsallis and Rényi the value of the same measure for ``N(0, sigma^2 I)`` with ``sigma`` chosen so that its
    Shannon entropy is ``-action_dim`` (``log(2 pi e sigma^2) = -2``). The tanh squashing is ignored, as in the
    Shannon heuristic."""
    if measure.is_shannon:
        return -float(action_dim)
    std = math.sqrt(math.exp(-2.0) / (2.0 * math.pi * math.e))
    return gaussian_entropy(std, action_dim, measure)


def squashed_log_prob_per_dimension(actor: Actor, actions: th.Tensor) -> th.Tensor:
    """``log pi_d(a_d | s)`` of each dimension of tanh-squashed Gaussian actions, (N, D): the Gaussian's log-density
    of ``u_d`` minus ``log(1 - tanh(u_d)^2 + 1e-6)``, SB3's correction; its sum over d is SB3's ``log_prob``.

    Reads the distribution that ``actor.action_log_prob`` has just built (``actions`` are its output).
    """
    distribution = actor.action_dist
    gaussian_actions = getattr(distribution, "gaussian_actions", None)
    if actor.use_sde or gaussian_actions is None:
        gaussian_actions = TanhBijector.inverse(actions)
    return distribution.distribution.log_prob(gaussian_actions) - th.log(1.0 - actions.pow(2) + 1e-6)


def check_entropy_samples(measure: EntropyMeasure, n_entropy_samples: int) -> None:
    """Refuse Renyi's estimate (beta != 1) from one sample: there ``log(pi^(beta-1)) / (1 - beta)`` is ``-log pi``,
    the Shannon estimate."""
    if measure.name == "renyi" and not measure.is_shannon and int(n_entropy_samples) < 2:
        raise ValueError(
            "entropy='renyi' needs n_entropy_samples >= 2: from one sample its estimate "
            "log(pi^(beta-1)) / (1 - beta) is -log pi, the Shannon estimate. Pass e.g. n_entropy_samples=8."
        )


class MaxEntSAC(SACAttributesMixin, MaxEntOffPolicyAlgorithm, SAC):
    """Soft Actor-Critic (Haarnoja et al. 2018, https://arxiv.org/abs/1801.01290 and 1812.05905) for Box actions.

    SB3's SAC, step for step (same policy class, losses, update order and defaults), on the package's
    shared pieces: the temperature layer (constant, ``"auto"``, annealed alpha, annealed target entropy),
    the losses of :mod:`sb3_maxent.common.losses`, and the replay buffers of
    :mod:`sb3_maxent.common.buffers` (prioritized replay weights the critic loss and gets new priorities
    from the TD errors). Differences from SB3's SAC:

    - ``target_update_interval`` counts gradient steps over the whole run (SB3 counts within one
      ``train()`` call); with the default 1 both update every step,
    - ``train/entropy`` (``-log pi`` of the sampled actions, a one-sample estimate) and
      ``train/target_entropy`` are logged.

    SAC's attributes and file layout come from :class:`~sb3_maxent.maxent_sac.sac_compat.SACAttributesMixin`.

    :param policy: the policy model to use (``MlpPolicy``, ``CnnPolicy``, ``MultiInputPolicy``: SB3's SACPolicy)
    :param env: the environment to learn from (if registered in Gymnasium, can be str)
    :param learning_rate: learning rate for Adam, the same for actor, critics and temperature
    :param buffer_size: size of the replay buffer
    :param learning_starts: steps collected with uniformly random actions before learning starts
    :param batch_size: minibatch size for each gradient update
    :param tau: soft update coefficient of the target critics
    :param gamma: discount factor
    :param train_freq: update the model every ``train_freq`` steps, or a tuple such as ``(1, "episode")``
    :param gradient_steps: gradient steps after each rollout; ``-1`` does as many as environment steps
    :param action_noise: action noise added during collection (rarely useful with SAC)
    :param replay_buffer_class: replay buffer class, e.g. ``EREReplayBuffer``, ``PrioritizedReplayBuffer``
    :param replay_buffer_kwargs: keyword arguments for the replay buffer (``eta0``, ``alpha``, ...)
    :param optimize_memory_usage: memory-efficient replay buffer variant (SB3 issue #37)
    :param n_steps: n-step returns through SB3's ``NStepReplayBuffer`` when ``replay_buffer_class`` is None
    :param ent_coef: temperature alpha: a float, ``"auto"``, ``"auto_<init>"``, or an annealing string
    :param target_update_interval: update the target critics every this many gradient steps
    :param target_entropy: target entropy of the automatic temperature: ``"auto"`` (``-dim(A)``), a float,
        or an annealing string such as ``"lin_-1_-6"``
    :param use_sde: generalized State-Dependent Exploration instead of independent Gaussian noise
    :param sde_sample_freq: sample a new gSDE noise matrix every n steps (-1: once per rollout)
    :param use_sde_at_warmup: use gSDE instead of uniform sampling before learning starts
    :param exploration: ``None`` (sample the policy) or ``"oac"``: collect data with Optimistic Actor-Critic's
        exploration policy (Ciosek et al. 2019); evaluation and ``predict`` are unchanged
    :param oac_beta_ub: OAC's optimism beta_UB (the paper's MuJoCo value by default)
    :param oac_delta: OAC's KL radius delta of the mean shift (the paper's MuJoCo value by default)
    :param entropy: the entropy measure: ``"shannon"`` (default), ``"tsallis"`` or ``"renyi"``, estimated from
        ``n_entropy_samples`` reparameterised actions per state (:mod:`sb3_maxent.common.entropies`)
    :param entropic_index: Tsallis' q (``entropy="tsallis"``)
    :param order: Rényi's order beta (``entropy="renyi"``, needs ``n_entropy_samples >= 2``)
    :param n_entropy_samples: actions sampled per state for the entropy estimate and the expected Q-value
        (1, SB3's, by default)
    :param n_policies: K > 1 trains an ensemble of K actors with shared critics, one member acting per episode
        (Chen & Peng 2019; see docs/guide/entropies.md, "Ensembles of policies")
    :param ensemble_predict: ``predict`` rule of an ensemble: ``"value"`` (the critics choose the member per
        state) or ``"first"`` (member 0)
    :param precision: ``"fp32"`` (default) or ``"bf16"`` mixed precision for the gradient steps
    :param cuda_graph: capture each gradient step in a CUDA graph (:mod:`sb3_maxent.common.step_graph`);
        default ``False``
    :param matmul_precision: ``None`` (torch's setting) or ``"highest"``/``"high"``/``"medium"`` for the
        gradient steps; ``"medium"`` runs float32 matrix products in bfloat16 where the hardware has it (faster,
        less precise, opt-in: docs/guide/performance.md)
    :param stats_window_size: window size for the rollout logging, in episodes
    :param tensorboard_log: the log location for TensorBoard (if None, no logging)
    :param policy_kwargs: additional arguments for the policy on creation
    :param verbose: 0 no output, 1 info messages, 2 debug messages
    :param seed: seed for the pseudo random generators
    :param device: device on which the code should run
    :param _init_setup_model: whether to build the networks when the instance is created
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    policy: SACPolicy
    actor: Actor
    critic: ContinuousCritic
    critic_target: ContinuousCritic

    def __init__(
        self,
        policy: str | type[SACPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        ent_coef: str | float = "auto",
        target_update_interval: int = 1,
        target_entropy: str | float = "auto",
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        use_sde_at_warmup: bool = False,
        exploration: str | None = None,
        oac_beta_ub: float = 4.66,
        oac_delta: float = 23.53,
        entropy: str = "shannon",
        entropic_index: float = 1.5,
        order: float = 2.0,
        n_entropy_samples: int = 1,
        n_policies: int = 1,
        ensemble_predict: str = "value",
        matmul_precision: str | None = None,
        precision: str = "fp32",
        cuda_graph: bool = False,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ):
        super().__init__(
            policy=policy,
            env=env,
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            ent_coef=ent_coef,
            target_entropy=target_entropy,
            target_update_interval=target_update_interval,
            entropy=entropy,
            entropic_index=entropic_index,
            order=order,
            n_policies=n_policies,
            ensemble_predict=ensemble_predict,
            matmul_precision=matmul_precision,
            precision=precision,
            cuda_graph=cuda_graph,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            use_sde=use_sde,
            sde_sample_freq=sde_sample_freq,
            use_sde_at_warmup=use_sde_at_warmup,
            support_multi_env=True,
            supported_action_spaces=None,  # checked in _check_action_space, with a message saying what to use
        )
        if exploration not in (None, "oac"):
            raise ValueError(f"exploration={exploration!r}: use None (sample the policy) or 'oac'")
        if exploration == "oac" and use_sde:
            raise ValueError("exploration='oac' shifts the Gaussian's mean; it does not combine with use_sde=True")
        if exploration == "oac" and (oac_delta < 0 or oac_beta_ub < 0):
            raise ValueError(f"oac_beta_ub and oac_delta must be >= 0, got {oac_beta_ub} and {oac_delta}")
        if exploration is not None and self.n_policies > 1:
            raise ValueError(f"exploration={exploration!r} does not combine with n_policies > 1 (yet)")
        self.exploration, self.oac_beta_ub, self.oac_delta = exploration, oac_beta_ub, oac_delta
        if int(n_entropy_samples) < 1:
            raise ValueError(f"n_entropy_samples must be >= 1, got {n_entropy_samples}")
        # early; _setup_model checks a file's values too
        check_entropy_samples(make_entropy_measure(entropy, entropic_index, order), n_entropy_samples)
        self.n_entropy_samples = int(n_entropy_samples)
        self._entropy_clamped: list[th.Tensor] = []  # per gradient step, for train/entropy_clamped (Tsallis)
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        super()._setup_model()
        check_entropy_samples(self.entropy_measure, self.n_entropy_samples)
        if self.exploration is not None and self.n_policies > 1:  # again: load() builds with the defaults
            raise ValueError(f"exploration={self.exploration!r} does not combine with n_policies > 1 (yet)")
        if self.exploration == "oac" and self.critic.n_critics < 2:
            raise ValueError("exploration='oac' needs at least two critics for its upper bound (n_critics >= 2)")

    def _check_action_space(self, action_space: spaces.Space) -> None:
        check_bounded_box_action_space(action_space, "MaxEntSAC")

    def sac_equivalent(self) -> str | None:
        """None when this model computes SB3's SAC (Shannon entropy, one policy, no OAC, one entropy sample, a
        constant or learned alpha with a constant target, a replay buffer SAC samples the same way); else why not.

        rl_zoo3's ``ParallelTrainCallback`` trains a copy loaded with SB3's ``SAC.load``: the zoo refuses it for a
        model that is not SAC (:mod:`sb3_maxent.zoo.parallel_training`)."""
        from sb3_maxent.common.buffers import PrioritizedReplayBuffer

        reasons = []
        if type(self) is not MaxEntSAC:
            reasons.append(f"{type(self).__name__} is not SAC")
        if not self.entropy_measure.is_shannon:
            reasons.append(f"entropy={self.entropy!r}")
        if self.n_policies != 1:
            reasons.append(f"n_policies={self.n_policies}")
        if self.exploration is not None:
            reasons.append(f"exploration={self.exploration!r}")
        if self.n_entropy_samples != 1:
            reasons.append(f"n_entropy_samples={self.n_entropy_samples}")
        if not self.temperature.learned and not self.temperature.schedule.is_constant:
            reasons.append(f"ent_coef={self.ent_coef!r} (annealed)")
        if not self.temperature.target_schedule.is_constant:
            reasons.append(f"target_entropy={self.target_entropy_spec!r} (annealed)")
        if isinstance(self.replay_buffer, PrioritizedReplayBuffer):
            reasons.append(f"{type(self.replay_buffer).__name__} (SAC reads no importance weights)")
        return "; ".join(reasons) or None

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_entropy_clamped"]

    def _default_target_entropy(self) -> float:
        """``-dim(A)`` for Shannon (Haarnoja et al. 2019, section 5), SB3's heuristic; for the other measures, their
        value for the Gaussian whose Shannon entropy is ``-dim(A)`` (:func:`continuous_target_entropy`)."""
        return continuous_target_entropy(int(np.prod(self.action_space.shape)), self.entropy_measure)  # type: ignore[arg-type]

    def _oac_actions(self, observations: th.Tensor) -> th.Tensor:
        """Squashed exploration actions of OAC: a sample of N(mu_E, Sigma) through tanh, shape (B, D)."""
        with th.no_grad():
            mean, log_std, _ = self.actor.get_action_dist_params(observations)
        pre_tanh_mean = mean.detach().requires_grad_(True)
        q_values = self._q_values(self.critic, observations, th.tanh(pre_tanh_mean), frozen=True)
        bound = q_upper_bound(q_values, self.oac_beta_ub)
        (grad,) = th.autograd.grad(bound.sum(), pre_tanh_mean)  # no parameter receives a gradient
        std = log_std.exp()
        shifted = oac_shifted_mean(pre_tanh_mean.detach(), std, grad, self.oac_delta)
        return th.tanh(shifted + std * th.randn_like(std))

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        """Collection actions after the warm-up: OAC's exploration policy when ``exploration="oac"``, else a
        sample of the policy drawn directly from the actor (:meth:`_collection_sample`) where SB3's ``predict``
        would only add bookkeeping (one actor, array observations; with or without gSDE)."""
        if self.num_timesteps < learning_starts:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        if self.exploration == "oac":
            observations, _ = self.policy.obs_to_tensor(self._last_obs)
            scaled_action = self._oac_actions(observations).cpu().numpy()  # tanh output: already in [-1, 1]
        elif self.n_policies > 1 or not isinstance(self._last_obs, np.ndarray):
            return super()._sample_action(learning_starts, action_noise, n_envs)
        else:
            # SB3 stores scale(unscale(a)): the same float round trip keeps the stored actions bit for bit SB3's;
            # the actor's output is flat, (n_envs, D), and SB3's predict gives the space's shape, e.g. (n, 2, 2)
            sample = self._collection_sample(self._last_obs).reshape((-1, *self.action_space.shape))  # type: ignore[misc]
            unscaled_action = self.policy.unscale_action(sample)
            scaled_action = self.policy.scale_action(unscaled_action)
        scaled_action = scaled_action.reshape((-1, *self.action_space.shape))  # type: ignore[misc]
        if action_noise is not None:
            scaled_action = np.clip(scaled_action + action_noise(), -1, 1)
        return self.policy.unscale_action(scaled_action), scaled_action

    def _collection_sample(self, observation: np.ndarray) -> np.ndarray:
        """A sample of the squashed policy, in [-1, 1]: ``tanh(mu + sigma * eps)``, ``eps ~ N(0, I)``, or with gSDE
        ``tanh(mu + z @ E)``, z the actor's latent features and E the exploration matrix drawn at the last
        ``reset_noise`` (Raffin et al. 2022; SB3's ``StateDependentNoiseDistribution.sample``, which draws nothing).

        What SB3's ``predict(deterministic=False)`` samples, with the same operations and random draws, without
        building a distribution (with gSDE its variance, an extra product), re-checking the observation and
        converting the action twice per step.
        """
        self.policy.set_training_mode(False)
        observations = th.as_tensor(observation, device=self.device)
        with th.no_grad():
            mean, log_std, kwargs = self.actor.get_action_dist_params(observations)
            if not bool(th.isfinite(mean).all()):  # SB3's predict fails here too (its distribution's checks)
                raise ValueError("The actor's mean action is NaN or infinite: the policy has diverged.")
            if self.use_sde:
                distribution = self.actor.action_dist
                actions = mean + distribution.get_noise(kwargs["latent_sde"])
                if distribution.bijector is not None:  # SAC's actor squashes (squash_output=True)
                    actions = distribution.bijector.forward(actions)
            else:
                actions = th.tanh(mean + log_std.exp() * th.randn_like(mean))
        return actions.cpu().numpy()

    def _q_values(
        self, critic: ContinuousCritic, observations: PyTorchObs, actions: th.Tensor, frozen: bool = False
    ) -> th.Tensor:
        """All critics at (s, a), shape (B, n_critics); ``frozen``: no graph to their parameters."""
        return critic_q_values(critic, observations, actions, frozen)

    def _repeat(self, observations: PyTorchObs, times: int | None = None) -> PyTorchObs:
        """The batch stacked ``times`` (default: ``n_entropy_samples``) times, copy j in rows ``j*B .. (j+1)*B``."""
        return repeat_observations(observations, self.n_entropy_samples if times is None else times, "blocks")

    def _sample_policy(self, observations: PyTorchObs, actor: Actor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """``n_entropy_samples`` reparameterised actions per state: actions (M*B, D), log pi (M, B), H (B, 1).

        Tsallis takes each dimension's log-density (:attr:`EntropyMeasure.per_dimension`, the authors' TAC code);
        the other measures the joint one."""
        # SB3's Actor.action_log_prob, with the distribution in float32: under bf16 autocast the actor's outputs are
        # bfloat16, and CPU autocast runs tanh, exp and log in the input's dtype; a squashed action near +-1 then
        # rounds to 1, where SB3's correction log(1 - a^2 + 1e-6) is off by several nats (a no-op at float32)
        mean, log_std, kwargs = actor.get_action_dist_params(self._repeat(observations))
        kwargs = {key: value.float() for key, value in kwargs.items()}
        actions, log_prob = actor.action_dist.log_prob_from_params(mean.float(), log_std.float(), **kwargs)
        log_prob = log_prob.reshape(self.n_entropy_samples, -1)  # (M, B)
        if not self.entropy_measure.per_dimension:
            return actions, log_prob, self.entropy_measure.sampled(log_prob).unsqueeze(-1)
        per_dim = squashed_log_prob_per_dimension(actor, actions).reshape(self.n_entropy_samples, -1, actions.shape[-1])
        self._entropy_clamped.append(tsallis_clamped_fraction(per_dim.detach(), self.entropy_measure.parameter))
        return actions, log_prob, self.entropy_measure.sampled(per_dim).unsqueeze(-1)

    def _ensemble_score(self, observations: PyTorchObs, actions: th.Tensor) -> th.Tensor:
        return self._q_values(self.critic, observations, actions).min(dim=1).values

    def _gradient_step(
        self, replay_data: ReplayBufferSamples, ent_coef: th.Tensor, discounts: th.Tensor | float
    ) -> tuple[th.Tensor, dict[str, float]]:
        if self.use_sde:  # log_std may have changed since the last gradient step
            for actor in self.actors:
                actor.reset_noise()
        batch_size = replay_data.rewards.shape[0]
        n_samples = self.n_entropy_samples * len(self.actors)  # K members x M samples per state
        self._entropy_clamped = []
        # Reparameterised actions at s (drawn first, as SB3 does); the actors do not change before their step
        samples = [self._sample_policy(replay_data.observations, actor) for actor in self.actors]

        # Critic: soft Bellman target with sampled next actions; with an ensemble, the members' soft values
        # are averaged (K*M samples of min_i Q and the mean of the members' entropies)
        with th.no_grad():
            next_samples = [self._sample_policy(replay_data.next_observations, actor) for actor in self.actors]
            next_q_values = self._q_values(
                self.critic_target,
                self._repeat(replay_data.next_observations, n_samples),
                th.cat([actions for actions, _, _ in next_samples]),
            )
            target_q_values = soft_target(
                replay_data.rewards,
                replay_data.dones,
                discounts,
                next_q_values.reshape(n_samples, batch_size, -1),  # (K*M, B, N)
                th.stack([entropy for _, _, entropy in next_samples]).mean(dim=0),
                ent_coef,
            )
        current_q_values = self._q_values(self.critic, replay_data.observations, replay_data.actions)
        loss_critic = self._critic_step(current_q_values, target_q_values, replay_data)

        # Actors: against the updated critics; each member's loss reaches only its own parameters (the critics
        # are frozen: their weight gradients, which SB3 computes and discards, are not computed)
        q_values_pi = self._q_values(
            self.critic,
            self._repeat(replay_data.observations, n_samples),
            th.cat([actions for actions, _, _ in samples]),
            frozen=True,
        ).reshape(len(self.actors), self.n_entropy_samples, batch_size, -1)  # (K, M, B, N)
        losses_actor = [actor_loss(q_values_pi[k], entropy, ent_coef) for k, (_, _, entropy) in enumerate(samples)]
        loss_actor = self._actors_step(losses_actor)

        # the entropy estimate (Shannon, one sample: -log pi(a~|s)), members averaged, for the temperature
        entropy = th.stack([entropy for _, _, entropy in samples]).mean(dim=0)
        losses = {"critic_loss": loss_critic.detach(), "actor_loss": loss_actor}
        if self._entropy_clamped:  # Tsallis: the fraction of per-dimension terms at the authors' density bounds
            losses["entropy_clamped"] = th.stack(self._entropy_clamped).mean()
        return entropy.detach().flatten(), losses
