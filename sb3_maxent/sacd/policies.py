"""Policies of discrete SAC: a categorical actor and critics that map a state to one value per action."""

from __future__ import annotations

from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BaseModel, BasePolicy
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    NatureCNN,
    create_mlp,
)
from stable_baselines3.common.type_aliases import PyTorchObs
from torch import nn

from sb3_maxent.common.policies import ActorCriticTargetPolicy
from sb3_maxent.common.precision import float32_output_layer
from sb3_maxent.common.serialization import SafePolicyLoadMixin


class DiscreteActor(SafePolicyLoadMixin, BasePolicy):
    """Categorical policy ``pi(.|s) = softmax(logits(s))``.

    :param observation_space: observation space
    :param action_space: a ``Discrete`` action space
    :param net_arch: hidden layer sizes
    :param features_extractor: network that turns observations into features
    :param features_dim: number of features
    :param activation_fn: activation function
    :param normalize_images: whether to divide image observations by 255
    """

    action_space: spaces.Discrete

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        net_arch: list[int],
        features_extractor: nn.Module,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
    ):
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
        )
        self.net_arch = net_arch
        self.features_dim = features_dim
        self.activation_fn = activation_fn
        self.logits_net = nn.Sequential(*create_mlp(features_dim, int(action_space.n), net_arch, activation_fn))

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_arch,
                features_dim=self.features_dim,
                activation_fn=self.activation_fn,
                features_extractor=self.features_extractor,
            )
        )
        return data

    def logits(self, obs: PyTorchObs) -> th.Tensor:
        """Unnormalised log-probabilities, shape (B, A)."""
        return self.logits_net(self.extract_features(obs, self.features_extractor))

    def action_probs(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        """Probabilities and log-probabilities of every action, both (B, A).

        ``log_softmax`` keeps ``log pi`` finite where ``pi`` underflows to 0 (``log 0`` would be -inf
        and ``0 * -inf`` NaN in the losses).
        """
        # in float32 also under bf16 autocast, which CPU autocast does not promote log_softmax to (no-op at float32)
        log_probs = th.log_softmax(self.logits(obs).float(), dim=-1)
        return log_probs.exp(), log_probs

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        logits = self.logits(obs)
        if deterministic:
            return logits.argmax(dim=-1)
        return th.distributions.Categorical(logits=logits).sample()

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self(observation, deterministic)


class DiscreteCritic(BaseModel):
    """``n_critics`` independent Q-networks, each mapping a state to one value per action.

    :param observation_space: observation space
    :param action_space: a ``Discrete`` action space
    :param net_arch: hidden layer sizes of each Q-network
    :param features_extractor: network that turns observations into features
    :param features_dim: number of features
    :param activation_fn: activation function
    :param normalize_images: whether to divide image observations by 255
    :param n_critics: number of Q-networks (2 = the twin critics of SAC)
    :param share_features_extractor: whether the features extractor is the actor's
        (then only the actor loss trains it, as in SB3's SAC)
    """

    features_extractor: BaseFeaturesExtractor

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        net_arch: list[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        n_critics: int = 2,
        share_features_extractor: bool = False,
    ):
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
        )
        if n_critics < 1:
            raise ValueError(f"n_critics must be at least 1, got {n_critics}")
        self.share_features_extractor = share_features_extractor
        self.n_critics = n_critics
        n_actions = int(action_space.n)
        # each output layer in float32 also under bf16 autocast: float32 Q-values (the same numbers in float32)
        self.q_networks = nn.ModuleList(
            float32_output_layer(nn.Sequential(*create_mlp(features_dim, n_actions, net_arch, activation_fn)))
            for _ in range(n_critics)
        )

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        """Q-values of every action for every critic, shape (B, n_critics, A)."""
        # A shared features extractor is trained by the actor only (SB3's convention for SAC).
        with th.set_grad_enabled(not self.share_features_extractor):
            features = self.extract_features(obs, self.features_extractor)
        return th.stack([q_net(features) for q_net in self.q_networks], dim=1)


class SACDPolicy(ActorCriticTargetPolicy):
    """Actor, critics and target critics of discrete SAC: a :class:`DiscreteActor` and :class:`DiscreteCritic`
    networks. It acts with the actor's greedy (argmax) action when ``deterministic``, else with a sample from
    ``pi``.

    Its parameters are :class:`~sb3_maxent.common.policies.ActorCriticTargetPolicy`'s, with a ``Discrete``
    ``action_space`` (``n_critics`` 2, the twin critics of SAC, by default).
    """

    actor_class = DiscreteActor
    critic_class = DiscreteCritic
    actor: DiscreteActor
    critic: DiscreteCritic
    critic_target: DiscreteCritic

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(share_features_extractor=self.share_features_extractor)
        return data


MlpPolicy = SACDPolicy


class CnnPolicy(SACDPolicy):
    """:class:`SACDPolicy` with a ``NatureCNN`` features extractor, for image observations."""

    def __init__(self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN, **kwargs: Any):
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)


class MultiInputPolicy(SACDPolicy):
    """:class:`SACDPolicy` with a ``CombinedExtractor``, for ``Dict`` observations."""

    def __init__(
        self,
        *args: Any,
        features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor,
        **kwargs: Any,
    ):
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)


__all__ = ["CnnPolicy", "DiscreteActor", "DiscreteCritic", "MlpPolicy", "MultiInputPolicy", "SACDPolicy"]
