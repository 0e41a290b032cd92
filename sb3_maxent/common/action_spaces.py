"""The action-space checks of the algorithms, in one place: each refuses a space with a message saying what to use."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces


def check_bounded_box_action_space(action_space: spaces.Space, algo: str) -> None:
    """Refuse anything but a bounded ``Box``: the policy squashes its actions with tanh into the bounds."""
    if isinstance(action_space, spaces.Discrete):
        raise ValueError(f"{algo} needs a continuous (Box) action space, got {action_space}: use sb3_maxent.SACD.")
    if not isinstance(action_space, spaces.Box):
        raise ValueError(f"{algo} needs a Box action space, got {type(action_space).__name__}: {action_space}.")
    if not (np.all(np.isfinite(action_space.low)) and np.all(np.isfinite(action_space.high))):
        raise ValueError(
            f"{algo} squashes actions into the Box bounds, but {action_space} is unbounded: give the action "
            "space finite low/high (e.g. wrap the env with gymnasium.wrappers.ClipAction on a bounded space)."
        )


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
