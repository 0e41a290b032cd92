"""Policies of SQL: an amortised SVGD sampler, soft Q-networks and their targets."""

from __future__ import annotations

from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy, ContinuousCritic
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
    create_mlp,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sb3_maxent.common.critics import BatchedContinuousCritic, float32_q_outputs
from sb3_maxent.common.policies import ActorCriticTargetPolicy
from sb3_maxent.common.serialization import SafePolicyLoadMixin


class SVGDSampler(SafePolicyLoadMixin, BasePolicy):
    """The amortised sampler ``a = f(s, xi)``, ``xi ~ N(0, I)``: an MLP of the state's features and the noise with
    a tanh output in [-1, 1] (Haarnoja et al. 2017, section 3.2). It is trained by SVGD towards
    ``pi(a|s) ~ exp(Q(s, a) / alpha)``; it has no tractable density.

    :param observation_space: observation space
    :param action_space: a bounded Box
    :param net_arch: hidden layer sizes
    :param features_extractor: network that turns observations into features
    :param features_dim: number of features
    :param activation_fn: activation function
    :param normalize_images: whether to divide image observations by 255
    :param noise_dim: dimension of ``xi`` (default: the action dimension)
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        noise_dim: int | None = None,
    ):
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
            squash_output=True,
        )
        self.net_arch, self.activation_fn, self.features_dim = net_arch, activation_fn, features_dim
        self.action_dim = get_action_dim(action_space)
        self.noise_dim = int(noise_dim or self.action_dim)
        layers = create_mlp(features_dim + self.noise_dim, self.action_dim, net_arch, activation_fn, squash_output=True)
        self.net = nn.Sequential(*layers)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            net_arch=self.net_arch,
            features_dim=self.features_dim,
            activation_fn=self.activation_fn,
            features_extractor=self.features_extractor,
            noise_dim=self.noise_dim,
        )
        return data

    def sample(self, obs: PyTorchObs, n_particles: int, deterministic: bool = False) -> th.Tensor:
        """``n_particles`` actions per state, shape (B, K, D), differentiable in the sampler's parameters.

        :param deterministic: use ``xi = 0`` (the documented rule of ``predict(deterministic=True)``)
        """
        features = self.extract_features(obs, self.features_extractor)  # (B, F)
        batch = features.shape[0]
        shape = (batch, n_particles, self.noise_dim)
        noise = features.new_zeros(shape) if deterministic else th.randn(shape, device=features.device)
        inputs = th.cat([features.unsqueeze(1).expand(-1, n_particles, -1), noise], dim=-1)
        # the net's last module (create_mlp's squash_output) is the tanh, applied here in float32: under bf16
        # autocast the layers' output is bfloat16, which rounds a particle near the bound to exactly +-1 (0.999
        # does), and SVGD's tanh barrier log(1 - a^2 + eps) and kernel read the particles (a no-op at float32)
        return th.tanh(self.net[:-1](inputs).float())

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self.sample(obs, 1, deterministic).squeeze(1)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self(observation, deterministic)


class SQLPolicy(ActorCriticTargetPolicy):
    """SVGD sampler (``actor``), soft Q-networks (``critic``) and target Q-networks (``critic_target``) of SQL.

    The Q-networks are SB3's ``ContinuousCritic`` (batched by default, as MaxEntSAC's). The parameters follow
    SB3's ``SACPolicy`` (``net_arch`` is ``[256, 256]`` by default also after a ``NatureCNN``, and the critics
    never share the sampler's features extractor); the others:

    :param n_critics: number of Q-networks (1, the paper's, by default; with more, their minimum is used)
    :param noise_dim: dimension of the sampler's noise (default: the action dimension)
    :param batched_critics: evaluate the Q-networks as one batched network (the same numbers)
    :param fused_optimizer: give Adam ``fused=True`` (the same update to float rounding)
    """

    actor_class = SVGDSampler
    actor: SVGDSampler
    critic: ContinuousCritic
    critic_target: ContinuousCritic

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 1,
        noise_dim: int | None = None,
        batched_critics: bool = True,
        fused_optimizer: bool = True,
    ):
        self.noise_dim, self.batched_critics = noise_dim, bool(batched_critics)
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=[256, 256] if net_arch is None else net_arch,
            activation_fn=activation_fn,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            n_critics=n_critics,
            share_features_extractor=False,
            fused_optimizer=fused_optimizer,
            squash_output=True,
            actor_kwargs={"noise_dim": noise_dim},
        )

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> ContinuousCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        critic_class = BatchedContinuousCritic if self.batched_critics else ContinuousCritic
        return float32_q_outputs(critic_class(**critic_kwargs)).to(self.device)  # float32 Q under bf16 autocast

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(noise_dim=self.noise_dim, batched_critics=self.batched_critics)
        return data


MlpPolicy = SQLPolicy


class CnnPolicy(SQLPolicy):
    """:class:`SQLPolicy` with SB3's NatureCNN features extractor (image observations)."""

    def __init__(self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN, **kwargs: Any):
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)


class MultiInputPolicy(SQLPolicy):
    """:class:`SQLPolicy` with SB3's CombinedExtractor (dict observations)."""

    def __init__(
        self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor, **kwargs: Any
    ):
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)
