"""Base class of the package's off-policy algorithms: SB3's loop plus the shared temperature."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.utils import get_parameters_by_name, polyak_update

from sb3_maxent.common.schedules import AnnealedValue, parse_annealed
from sb3_maxent.common.temperature import Temperature, check_ent_coef


class MaxEntOffPolicyAlgorithm(OffPolicyAlgorithm):
    """SB3's ``OffPolicyAlgorithm`` with the maximum-entropy pieces every algorithm here shares.

    A subclass passes ``ent_coef`` and ``target_entropy`` and implements :meth:`_default_target_entropy`
    and :meth:`_check_spaces`; its policy has ``actor``, ``critic`` and ``critic_target``. It gets:

    - ``self.temperature`` (:class:`~sb3_maxent.common.temperature.Temperature`), saved and loaded with
      the model (``log_ent_coef`` and its optimizer),
    - :meth:`_update_target_networks`, counting ``target_update_interval`` in gradient steps over the
      whole run (SB3's SAC counts within one ``train()`` call, so with ``gradient_steps=1`` its interval
      has no effect),
    - :meth:`_record_temperature` for the ``train/ent_coef``, ``train/entropy``,
      ``train/target_entropy`` and ``train/ent_coef_loss`` logger keys.

    :param ent_coef: temperature alpha: a float, ``"auto"``, ``"auto_<init>"`` or an annealing string
        (see :mod:`sb3_maxent.common.temperature`)
    :param target_entropy: target entropy of the automatic mode: ``"auto"`` (the algorithm's heuristic),
        a float, or an annealing string such as ``"lin_0.6_0.1"``
    :param target_update_interval: update the target networks every this many gradient steps
    :param kwargs: everything else goes to SB3's ``OffPolicyAlgorithm``
    """

    temperature: Temperature

    def __init__(
        self,
        *args: Any,
        ent_coef: float | str = "auto",
        target_entropy: float | str = "auto",
        target_update_interval: int = 1,
        **kwargs: Any,
    ):
        check_ent_coef(ent_coef)
        if not (isinstance(target_entropy, str) and target_entropy == "auto"):
            parse_annealed(target_entropy, "target_entropy")
        if int(target_update_interval) < 1:
            raise ValueError(f"target_update_interval must be >= 1, got {target_update_interval}")
        super().__init__(*args, **kwargs)
        self.ent_coef = ent_coef
        self.target_entropy = target_entropy
        self.target_update_interval = int(target_update_interval)

    # -- hooks for subclasses ---------------------------------------------------------------------
    def _default_target_entropy(self) -> float | str | AnnealedValue:
        """Target entropy used for ``target_entropy="auto"``: a documented function of the action space."""
        raise NotImplementedError

    def _check_spaces(self) -> None:
        """Raise a clear error for action or observation spaces the algorithm cannot handle."""

    # -- shared machinery -------------------------------------------------------------------------
    def _setup_model(self) -> None:
        self._check_spaces()
        super()._setup_model()
        self._create_aliases()
        self._batch_norm_stats = get_parameters_by_name(self.critic, ["running_"])
        self._batch_norm_stats_target = get_parameters_by_name(self.critic_target, ["running_"])
        self._setup_temperature()

    def _create_aliases(self) -> None:
        self.actor = self.policy.actor
        self.critic = self.policy.critic
        self.critic_target = self.policy.critic_target

    def _setup_temperature(self) -> None:
        target = self._default_target_entropy() if self.target_entropy == "auto" else self.target_entropy
        self.temperature = Temperature(
            self.ent_coef,
            target_entropy=target,
            learning_rate=self.lr_schedule(1),
            device=self.device,
        )

    def _optimizers(self) -> list[th.optim.Optimizer]:
        """Optimizers whose learning rate follows ``learning_rate`` (the temperature's included, as in SB3)."""
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.temperature.optimizer is not None:
            optimizers.append(self.temperature.optimizer)
        return optimizers

    def _update_target_networks(self) -> None:
        """Polyak update ``critic_target <- tau critic + (1 - tau) critic_target`` on schedule.

        Call once per gradient step, *after* incrementing ``self._n_updates``. ``tau=1`` with
        ``target_update_interval=N`` gives hard updates every N gradient steps.
        """
        if self._n_updates % self.target_update_interval == 0:
            polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
            # Running statistics (batch norm) are copied, not averaged (SB3 issue #996).
            polyak_update(self._batch_norm_stats, self._batch_norm_stats_target, 1.0)

    def _record_temperature(self, ent_coefs: list[float], entropies: list[float], ent_coef_losses: list[float]) -> None:
        self.logger.record("train/ent_coef", float(np.mean(ent_coefs)))
        self.logger.record("train/entropy", float(np.mean(entropies)))
        self.logger.record("train/target_entropy", self.temperature.target_entropy(self._current_progress_remaining))
        if ent_coef_losses:
            self.logger.record("train/ent_coef_loss", float(np.mean(ent_coef_losses)))

    def _excluded_save_params(self) -> list[str]:
        # The temperature is rebuilt from ``ent_coef`` on load; its tensors travel with ``th.save``.
        return [
            *super()._excluded_save_params(),
            "actor",
            "critic",
            "critic_target",
            "temperature",
            "_batch_norm_stats",
            "_batch_norm_stats_target",
        ]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "actor.optimizer", "critic.optimizer"]
        variables: list[str] = []
        if self.temperature.learned:
            state_dicts.append("temperature.optimizer")
            variables.append("temperature.log_ent_coef")
        return state_dicts, variables


def check_discrete_action_space(action_space: spaces.Space, algo: str, continuous_alternative: str) -> None:
    """Refuse anything but ``Discrete`` with a message that says what to use instead."""
    if isinstance(action_space, spaces.Discrete):
        return
    if isinstance(action_space, spaces.Box):
        raise ValueError(
            f"{algo} needs a Discrete action space, but the env has a continuous {action_space}. "
            f"Use {continuous_alternative} for Box action spaces."
        )
    if isinstance(action_space, spaces.MultiDiscrete):
        raise ValueError(
            f"{algo} does not support MultiDiscrete action spaces ({action_space}). Flatten the actions into "
            "one Discrete space (e.g. a wrapper mapping index -> tuple of sub-actions), or use an algorithm "
            "with MultiDiscrete support such as PPO."
        )
    raise ValueError(f"{algo} needs a Discrete action space, got {type(action_space).__name__}: {action_space}.")
