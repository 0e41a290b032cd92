"""Soft Q-learning for continuous actions (Haarnoja et al. 2017, arXiv 1702.08165)."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy, ContinuousCritic
from stable_baselines3.common.type_aliases import GymEnv, ReplayBufferSamples, Schedule

from sb3_maxent.common.action_spaces import check_bounded_box_action_space
from sb3_maxent.common.critics import critic_q_values
from sb3_maxent.common.entropies import knn_entropy
from sb3_maxent.common.losses import importance_sampled_soft_value, soft_value_td_target
from sb3_maxent.common.observations import repeat_observations
from sb3_maxent.common.off_policy import MaxEntOffPolicyAlgorithm
from sb3_maxent.sql.policies import CnnPolicy, MlpPolicy, MultiInputPolicy, SQLPolicy, SVGDSampler
from sb3_maxent.sql.svgd import squashed_log_target, svgd_direction, svgd_surrogate_loss


def svgd_particle_split(n_particles: int, kernel_update_ratio: float) -> tuple[int, int]:
    """Fixed and updated particles per state: ``int(K * ratio)`` updated, the rest fixed, as the authors'
    ``kernel_update_ratio`` (github.com/haarnoja/softqlearning, ``algorithms/sql.py``).

    :return: ``(n_fixed, n_updated)``
    """
    n_updated = int(n_particles * kernel_update_ratio)
    return n_particles - n_updated, n_updated


class SQL(MaxEntOffPolicyAlgorithm):
    """Soft Q-learning with an amortised SVGD sampler as the policy, for bounded Box actions.

    The soft Q-function regresses on ``y = r + gamma (1 - d) Vbar(s')``. The soft value ``Vbar`` is estimated
    by importance sampling over ``n_value_particles`` actions drawn uniformly from the action box
    (:func:`~sb3_maxent.common.losses.importance_sampled_soft_value`, eq. 10). The sampler
    ``a = f(s, xi)`` follows the Stein variational direction towards ``exp(Q(s, a) / alpha)``
    (:func:`~sb3_maxent.sql.svgd.svgd_direction`, eq. 13). Of ``n_svgd_particles`` samples per state,
    a fraction ``kernel_update_ratio`` are the particles that are moved, and the rest are the fixed particles
    where the target's score is taken (the authors' meaning of the argument). The surrogate loss is
    ``-mean(sg(phi(a)) . f(s, xi))``. Choices, against the authors' code (github.com/haarnoja/softqlearning):

    - the temperature is ``ent_coef`` (constant or annealed, the shared layer); the authors scale the reward.
      The sampler has no density, so ``ent_coef="auto"`` is refused.
    - the score of the target is ``grad_a [Q(s, a) / alpha + sum log(1 - a^2 + eps)]``, with the tanh barrier
      of the authors' code.
    - the target Q-networks are Polyak-averaged (``tau``, SB3's convention); the authors copy them every 1000
      gradient steps (``tau=1, target_update_interval=1000`` gives that).
    - one Q-network by default, as the paper (``policy_kwargs=dict(n_critics=2)`` takes the minimum of two).
    - ``predict(deterministic=True)`` returns ``f(s, 0)``; the sampler has no mode to take.
    - the sampler's surrogate is a *mean* over the B * Ky moved particles (batch size times
      ``int(n_svgd_particles * kernel_update_ratio)``, 256 * 8 = 2048 at the defaults); the authors' is their
      *sum* (``tf.gradients`` of the particles with the Stein direction as ``grad_ys``). The gradient differs by
      that constant factor, which with plain SGD is the same factor on the learning rate; Adam (the default, and
      the authors') divides a constant factor out, up to its ``eps``, so Adam's learning rates carry over.

    :param policy: ``MlpPolicy``, ``CnnPolicy`` or ``MultiInputPolicy`` (:class:`~sb3_maxent.sql.policies.SQLPolicy`)
    :param env: the environment to learn from (if registered in Gymnasium, can be str)
    :param learning_rate: learning rate for Adam, the same for the sampler and the Q-networks (the sampler's on a
        surrogate averaged over its B * Ky particles, not summed as the authors': see above)
    :param buffer_size: size of the replay buffer
    :param learning_starts: steps collected with uniformly random actions before learning starts
    :param batch_size: minibatch size for each gradient update
    :param tau: soft update coefficient of the target Q-networks
    :param gamma: discount factor
    :param train_freq: update the model every ``train_freq`` steps, or a tuple such as ``(1, "episode")``
    :param gradient_steps: gradient steps after each rollout; ``-1`` does as many as environment steps
    :param action_noise: action noise added during collection
    :param replay_buffer_class: replay buffer class (e.g. ``PrioritizedReplayBuffer``)
    :param replay_buffer_kwargs: keyword arguments for the replay buffer
    :param optimize_memory_usage: memory-efficient replay buffer variant
    :param n_steps: n-step returns through SB3's ``NStepReplayBuffer`` when ``replay_buffer_class`` is None
    :param ent_coef: temperature alpha: a float or an annealing string (``"lin_0.5_0.05"``); not ``"auto"``
    :param target_update_interval: update the target Q-networks every this many gradient steps
    :param n_value_particles: M, uniform actions per next state for the soft value (the authors' 16)
    :param n_svgd_particles: K, sampler actions per state for SVGD (the authors' 16)
    :param kernel_update_ratio: fraction of the K particles that are updated (moved); the others are fixed
        (the authors' argument and default 0.5: ``int(K * ratio)`` updated, the rest fixed)
    :param precision: ``"fp32"`` (default) or ``"bf16"`` mixed precision for the gradient steps
    :param cuda_graph: capture each gradient step in a CUDA graph (:mod:`sb3_maxent.common.step_graph`);
        default ``False``
    :param matmul_precision: ``None`` or a ``torch.set_float32_matmul_precision`` value for the gradient steps
    :param stats_window_size: window size for the rollout logging, in episodes
    :param tensorboard_log: the log location for TensorBoard (if None, no logging)
    :param policy_kwargs: additional arguments for the policy on creation
    :param verbose: 0 no output, 1 info messages, 2 debug messages
    :param seed: seed for the pseudo random generators
    :param device: device on which the code should run
    :param _init_setup_model: whether to build the networks when the instance is created
    """

    LEARNABLE_TEMPERATURE = False
    FIXED_TEMPERATURE_REASON = (
        "its SVGD sampler has no density, so there is no entropy to match a target with. Use a constant "
        "(e.g. 0.1) or an annealed one ('lin_0.5_0.05')."
    )
    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    policy: SQLPolicy
    actor: SVGDSampler
    critic: ContinuousCritic
    critic_target: ContinuousCritic

    def __init__(
        self,
        policy: str | type[SQLPolicy],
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
        ent_coef: str | float = 0.1,
        target_update_interval: int = 1,
        n_value_particles: int = 16,
        n_svgd_particles: int = 16,
        kernel_update_ratio: float = 0.5,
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
        if int(n_value_particles) < 1:
            raise ValueError(f"n_value_particles must be >= 1, got {n_value_particles}")
        n_fixed, n_updated = svgd_particle_split(int(n_svgd_particles), float(kernel_update_ratio))
        if not (0.0 < kernel_update_ratio < 1.0) or n_fixed < 2 or n_updated < 1:
            raise ValueError(
                f"n_svgd_particles={n_svgd_particles} with kernel_update_ratio={kernel_update_ratio} gives "
                f"{n_updated} updated and {n_fixed} fixed particles: SVGD's median heuristic needs at least 2 fixed "
                "and 1 updated particle per state (e.g. n_svgd_particles=16, kernel_update_ratio=0.5)."
            )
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
            target_update_interval=target_update_interval,
            matmul_precision=matmul_precision,
            precision=precision,
            cuda_graph=cuda_graph,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            support_multi_env=True,
            sde_support=False,
            supported_action_spaces=None,  # checked in _check_action_space
        )
        self.n_value_particles = int(n_value_particles)
        self.n_svgd_particles = int(n_svgd_particles)
        self.kernel_update_ratio = float(kernel_update_ratio)
        if _init_setup_model:
            self._setup_model()

    def _check_action_space(self, action_space: spaces.Space) -> None:
        check_bounded_box_action_space(action_space, "SQL")

    def _gradient_step(
        self, replay_data: ReplayBufferSamples, ent_coef: th.Tensor, discounts: th.Tensor | float
    ) -> tuple[None, dict[str, float]]:
        batch_size = replay_data.rewards.shape[0]
        action_dim = replay_data.actions.shape[1]
        # Q-networks: importance-sampled soft value of s' with M uniform actions in [-1, 1]^D
        with th.no_grad():
            proposal = th.rand(batch_size, self.n_value_particles, action_dim, device=self.device) * 2.0 - 1.0
            next_q_values = (
                critic_q_values(
                    self.critic_target,
                    repeat_observations(replay_data.next_observations, self.n_value_particles, "interleaved"),
                    proposal.reshape(-1, action_dim),
                )
                .min(dim=1)
                .values
            )
            next_values = importance_sampled_soft_value(
                next_q_values.reshape(batch_size, self.n_value_particles).t(),  # (M, B)
                ent_coef,
                log_proposal=-action_dim * math.log(2.0),
            )
            target_q_values = soft_value_td_target(replay_data.rewards, replay_data.dones, discounts, next_values)
        current_q_values = critic_q_values(self.critic, replay_data.observations, replay_data.actions)
        loss_critic = self._critic_step(current_q_values, target_q_values, replay_data)

        # Sampler: amortised SVGD towards exp(Q / alpha) with the updated Q-networks
        actions = self.actor.sample(replay_data.observations, self.n_svgd_particles)  # (B, K, D)
        n_fixed, _ = svgd_particle_split(self.n_svgd_particles, self.kernel_update_ratio)
        fixed = actions[:, :n_fixed].detach().requires_grad_(True)
        updated = actions[:, n_fixed:]
        q_fixed = (
            critic_q_values(
                self.critic,
                repeat_observations(replay_data.observations, n_fixed, "interleaved"),
                fixed.reshape(-1, action_dim),
                frozen=True,
            )
            .min(dim=1)
            .values
        )
        log_p = squashed_log_target(q_fixed, ent_coef, fixed.reshape(-1, action_dim))  # (B * Kx,)
        (grad_log_p,) = th.autograd.grad(log_p.sum(), fixed)  # no parameter receives a gradient
        direction = svgd_direction(fixed.detach(), grad_log_p, updated.detach())  # (B, Ky, D)
        loss_actor = svgd_surrogate_loss(direction, updated)
        self.actor.optimizer.zero_grad()
        loss_actor.backward()
        self.actor.optimizer.step()
        # the sampler has no density, so no entropy drives alpha; its particles give a nearest-neighbour estimate
        entropy_knn = knn_entropy(actions.detach().float()).mean()
        return None, {
            "critic_loss": loss_critic.detach(),
            "actor_loss": loss_actor.detach(),
            "entropy_knn": entropy_knn,
        }
