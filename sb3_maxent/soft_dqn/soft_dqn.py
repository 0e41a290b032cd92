"""Soft Q-learning for discrete actions (SoftDQN)."""

from __future__ import annotations

from typing import Any, ClassVar

import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, ReplayBufferSamples, Schedule
from stable_baselines3.dqn.policies import QNetwork

from sb3_maxent.common.action_spaces import check_discrete_action_space
from sb3_maxent.common.entropies import shannon_categorical
from sb3_maxent.common.losses import huber_td_loss, soft_q_target
from sb3_maxent.common.off_policy import MaxEntOffPolicyAlgorithm
from sb3_maxent.soft_dqn.policies import CnnPolicy, MlpPolicy, MultiInputPolicy, SoftDQNPolicy


class SoftDQN(MaxEntOffPolicyAlgorithm):
    """Soft Q-learning with a Q-network for discrete actions (Haarnoja et al. 2017, https://arxiv.org/abs/1702.08165).

    The critic learns soft Q-values towards ``r + gamma (1 - d) alpha log sum_a exp(Qbar(s', a) / alpha)``
    (:func:`~sb3_maxent.common.losses.soft_q_target`), and the agent acts with the Boltzmann policy
    ``pi(a|s) = exp((Q(s, a) - V(s)) / alpha)``; ``predict(deterministic=True)`` is ``argmax_a Q``. The
    network, its Huber loss and its gradient clipping are SB3's DQN. Differences from the paper:

    - the loss is SB3 DQN's Huber loss with ``max_grad_norm`` clipping rather than the squared error,
    - the target network is Polyak-averaged (``tau``) or copied (``tau=1``) every ``target_update_interval``
      environment steps, as in SB3's DQN (updated in ``_on_step``), so DQN's hyperparameters carry over.

    The temperature may be constant or annealed (``"lin_..."``/``"exp_..."``), not learned: here alpha *is*
    the policy's only knob of its entropy (``pi = softmax(Q / alpha)``), so the automatic mode's constraint
    has no separate policy to act on; ``ent_coef="auto"`` is refused. ``train/entropy`` logs the Boltzmann
    policy's entropy on the training batches.

    :param policy: the policy model to use (``MlpPolicy``, ``CnnPolicy``, ``MultiInputPolicy``)
    :param env: the environment to learn from (if registered in Gymnasium, can be str)
    :param learning_rate: learning rate for Adam
    :param buffer_size: size of the replay buffer
    :param learning_starts: steps collected with uniformly random actions before learning starts
    :param batch_size: minibatch size for each gradient update
    :param tau: soft update coefficient of the target network (1 = hard copy)
    :param gamma: discount factor
    :param train_freq: update the model every ``train_freq`` steps, or a tuple such as ``(1, "episode")``
    :param gradient_steps: gradient steps after each rollout; ``-1`` does as many as environment steps
    :param replay_buffer_class: replay buffer class (``PrioritizedReplayBuffer`` weights the loss)
    :param replay_buffer_kwargs: keyword arguments for the replay buffer
    :param optimize_memory_usage: memory-efficient replay buffer variant (SB3 issue #37)
    :param n_steps: n-step returns through SB3's ``NStepReplayBuffer`` when ``replay_buffer_class`` is None
    :param ent_coef: temperature alpha > 0: a float or an annealing string such as ``"exp_1_0.01"``
    :param target_update_interval: update the target network every this many environment steps (DQN's convention)
    :param max_grad_norm: the maximum value for gradient clipping
    :param precision: ``"fp32"`` (default) or ``"bf16"`` mixed precision for the gradient steps
    :param cuda_graph: capture each gradient step in a CUDA graph (:mod:`sb3_maxent.common.step_graph`);
        default ``False``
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
        "its policy is softmax(Q / alpha), so alpha itself sets the entropy. Use a constant (e.g. 0.1) or an "
        "annealed temperature (e.g. 'exp_1_0.01'), or SACD for a learned one."
    )
    TARGET_UPDATE_UNIT = "env_step"
    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    policy: SoftDQNPolicy
    q_net: QNetwork
    q_net_target: QNetwork

    def __init__(
        self,
        policy: str | type[SoftDQNPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-4,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 32,
        tau: float = 1.0,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 4,
        gradient_steps: int = 1,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        ent_coef: float | str = 0.1,
        target_update_interval: int = 10000,
        max_grad_norm: float = 10,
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
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            ent_coef=ent_coef,
            target_update_interval=target_update_interval,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            precision=precision,
            cuda_graph=cuda_graph,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            support_multi_env=True,
            sde_support=False,
            supported_action_spaces=None,  # checked in _check_action_space, with a message saying what to use
        )
        self.max_grad_norm = max_grad_norm
        if _init_setup_model:
            self._setup_model()

    def _check_action_space(self, action_space: spaces.Space) -> None:
        check_discrete_action_space(action_space, "SoftDQN", "sb3_maxent.MaxEntSAC")

    def _setup_model(self) -> None:
        super()._setup_model()
        schedule = self.temperature.schedule
        if min(schedule.start, schedule.end) <= 0:
            raise ValueError(
                f"SoftDQN needs a temperature > 0 (got ent_coef={self.ent_coef!r}): with alpha = 0 soft Q-learning "
                "is Q-learning; use stable_baselines3.DQN for it."
            )
        self._sync_policy_temperature()

    def _create_aliases(self) -> None:
        self.actor = None  # no actor: the Boltzmann policy of the Q-network acts
        self.q_net = self.policy.q_net
        self.q_net_target = self.policy.q_net_target
        # the shared machinery updates "critic_target" from "critic"
        self.critic, self.critic_target = self.q_net, self.q_net_target

    def _optimizers(self) -> list[th.optim.Optimizer]:
        return [self.policy.optimizer]

    def _sync_policy_temperature(self) -> None:
        # a float from the schedule (alpha is never learned here): no tensor, no device sync per env step
        self.policy.temperature = float(self.temperature.schedule(self._current_progress_remaining))

    def _on_step(self) -> None:
        """Called after each environment step: the target network's update every ``target_update_interval`` env
        steps, as SB3's DQN does (the template's, ``TARGET_UPDATE_UNIT = "env_step"``), and the Boltzmann policy
        follows an annealed temperature."""
        super()._on_step()
        self._sync_policy_temperature()

    def _gradient_step(
        self, replay_data: ReplayBufferSamples, ent_coef: th.Tensor, discounts: th.Tensor | float
    ) -> tuple[th.Tensor, dict[str, float]]:
        with th.no_grad():
            next_q_values = self.q_net_target(replay_data.next_observations)  # (B, A)
            target_q_values = soft_q_target(replay_data.rewards, replay_data.dones, discounts, next_q_values, ent_coef)
        q_values = self.q_net(replay_data.observations)  # (B, A)
        current_q_values = th.gather(q_values, dim=1, index=replay_data.actions.long())  # (B, 1)
        loss, td_errors = huber_td_loss(current_q_values, target_q_values, getattr(replay_data, "weights", None))
        self._record_q_stats(current_q_values, target_q_values)
        self._update_priorities(replay_data, td_errors)
        self.policy.optimizer.zero_grad()
        loss.backward()
        th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
        self.policy.optimizer.step()

        # entropy of the Boltzmann policy on the batch, for the logs
        log_probs = th.log_softmax(q_values.detach() / ent_coef, dim=1)
        return shannon_categorical(log_probs), {"loss": loss.detach()}

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "q_net", "q_net_target"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.optimizer"], []
