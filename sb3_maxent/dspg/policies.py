"""Policies of DSPG: MaxEntSAC's policies plus the target policy."""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor, NatureCNN
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.sac.policies import Actor

from sb3_maxent.maxent_sac.policies import MaxEntSACPolicy


class DSPGPolicy(MaxEntSACPolicy):
    """:class:`~sb3_maxent.maxent_sac.policies.MaxEntSACPolicy` with ``actor_target``, a copy of the actor that
    DSPG Polyak-averages and samples the soft target's next actions from. It is part of the policy's state dict,
    so ``save``/``load`` (of the model or of the policy alone) and ``.to(device)`` carry it."""

    actor_target: Actor

    def _build(self, lr_schedule: Schedule) -> None:
        super()._build(lr_schedule)
        self.actor_target = self.make_actor()
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.actor_target.set_training_mode(False)  # set_training_mode reaches the actor and critic only


MlpPolicy = DSPGPolicy


class CnnPolicy(DSPGPolicy):
    """:class:`DSPGPolicy` with SB3's NatureCNN features extractor (image observations)."""

    def __init__(self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN, **kwargs: Any):
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)


class MultiInputPolicy(DSPGPolicy):
    """:class:`DSPGPolicy` with SB3's CombinedExtractor (dict observations)."""

    def __init__(
        self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor, **kwargs: Any
    ):
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)
