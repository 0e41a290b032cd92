"""The policy skeleton of SACD and SQL: an actor, critics and target critics, as SB3's ``SACPolicy`` builds them."""

from __future__ import annotations

from typing import Any, ClassVar

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BaseModel, BasePolicy
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    FlattenExtractor,
    NatureCNN,
    get_actor_critic_arch,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sb3_maxent.common.optimizers import policy_optimizer_kwargs
from sb3_maxent.common.serialization import SafePolicyLoadMixin


class ActorCriticTargetPolicy(SafePolicyLoadMixin, BasePolicy):
    """An actor (``actor``), ``n_critics`` Q-networks (``critic``) and their target (``critic_target``), the actor
    and the critics each with its optimizer. A subclass names its networks (``actor_class``, ``critic_class``, or
    its own :meth:`make_actor` and :meth:`make_critic`) and stores its own constructor parameters
    (``_get_constructor_parameters``).

    :param observation_space: observation space
    :param action_space: action space
    :param lr_schedule: learning-rate schedule (could be constant)
    :param net_arch: hidden layers, a list shared by actor and critics or ``dict(pi=[...], qf=[...])``;
        default ``[256, 256]`` (``[]`` after a ``NatureCNN``, as SB3's ``SACPolicy``)
    :param activation_fn: activation function
    :param features_extractor_class: features extractor to use
    :param features_extractor_kwargs: keyword arguments for the features extractor
    :param normalize_images: whether to divide image observations by 255
    :param optimizer_class: optimizer, ``th.optim.Adam`` by default
    :param optimizer_kwargs: optimizer keyword arguments, excluding the learning rate
    :param n_critics: number of critics
    :param share_features_extractor: share the actor's features extractor with the critics (then only the actor's
        optimizer trains it, as in SB3's SAC); the target never shares it
    :param fused_optimizer: give Adam/AdamW ``fused=True`` unless ``optimizer_kwargs`` chooses an implementation
        (:func:`~sb3_maxent.common.optimizers.policy_optimizer_kwargs`); not stored in ``optimizer_kwargs``
    :param squash_output: whether the actor's actions are squashed to [-1, 1] (SB3's ``BasePolicy``)
    :param actor_kwargs: keyword arguments of the actor besides the common ones
    """

    #: the classes :meth:`make_actor` and :meth:`make_critic` build
    actor_class: ClassVar[type[BasePolicy]]
    critic_class: ClassVar[type[BaseModel]]
    actor: BasePolicy
    critic: BaseModel
    critic_target: BaseModel

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 2,
        share_features_extractor: bool = False,
        fused_optimizer: bool = True,
        *,
        squash_output: bool = False,
        actor_kwargs: dict[str, Any] | None = None,
    ):
        self.fused_optimizer = bool(fused_optimizer)
        super().__init__(
            observation_space,
            action_space,
            features_extractor_class,
            features_extractor_kwargs,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            squash_output=squash_output,
            normalize_images=normalize_images,
        )
        if net_arch is None:
            net_arch = [] if features_extractor_class == NatureCNN else [256, 256]
        actor_arch, critic_arch = get_actor_critic_arch(net_arch)
        self.net_arch = net_arch
        self.activation_fn = activation_fn
        self.share_features_extractor = share_features_extractor
        self.n_critics = n_critics
        common = {
            "observation_space": self.observation_space,
            "action_space": self.action_space,
            "activation_fn": activation_fn,
            "normalize_images": normalize_images,
        }
        self.actor_kwargs = {**common, "net_arch": actor_arch, **(actor_kwargs or {})}
        self.critic_kwargs = {
            **common,
            "net_arch": critic_arch,
            "n_critics": n_critics,
            "share_features_extractor": share_features_extractor,
        }
        self._build(lr_schedule)

    def _build(self, lr_schedule: Schedule) -> None:
        self.actor = self.make_actor()
        self.actor.optimizer = self.optimizer_class(
            self.actor.parameters(),
            lr=lr_schedule(1),  # type: ignore[call-arg]
            **policy_optimizer_kwargs(self),
        )
        if self.share_features_extractor:
            self.critic = self.make_critic(features_extractor=self.actor.features_extractor)
            critic_parameters = [p for name, p in self.critic.named_parameters() if "features_extractor" not in name]
        else:
            self.critic = self.make_critic()
            critic_parameters = list(self.critic.parameters())
        # The target never shares the features extractor: it is a full copy, updated by Polyak averaging.
        self.critic_target = self.make_critic()
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.critic_target.set_training_mode(False)
        self.critic.optimizer = self.optimizer_class(
            critic_parameters,
            lr=lr_schedule(1),  # type: ignore[call-arg]
            **policy_optimizer_kwargs(self),
        )

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> BasePolicy:
        """An ``actor_class`` of ``self.actor_kwargs``, with ``features_extractor`` or a new one."""
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return self.actor_class(**actor_kwargs).to(self.device)

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> BaseModel:
        """A ``critic_class`` of ``self.critic_kwargs``, with ``features_extractor`` or a new one."""
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return self.critic_class(**critic_kwargs).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            net_arch=self.net_arch,
            activation_fn=self.activation_fn,
            n_critics=self.n_critics,
            fused_optimizer=self.fused_optimizer,
            lr_schedule=self._dummy_schedule,
            optimizer_class=self.optimizer_class,
            optimizer_kwargs=self.optimizer_kwargs,
            features_extractor_class=self.features_extractor_class,
            features_extractor_kwargs=self.features_extractor_kwargs,
        )
        return data

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self._predict(obs, deterministic=deterministic)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        """The actor's action: its deterministic one when ``deterministic``, else a sample."""
        return self.actor(observation, deterministic)

    def set_training_mode(self, mode: bool) -> None:
        self.actor.set_training_mode(mode)
        self.critic.set_training_mode(mode)
        self.training = mode
