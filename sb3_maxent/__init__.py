"""Maximum-entropy reinforcement learning as drop-in Stable-Baselines3 classes."""

from sb3_maxent import envs  # noqa: F401 (registers sb3_maxent/GridWorld-v0)
from sb3_maxent.common.buffers import (
    EREReplayBuffer,
    PrioritizedEREReplayBuffer,
    PrioritizedReplayBuffer,
    ReplayProgressCallback,
)
from sb3_maxent.common.temperature import Temperature
from sb3_maxent.maxent_sac import MaxEntSAC
from sb3_maxent.sacd import SACD
from sb3_maxent.soft_dqn import SoftDQN
from sb3_maxent.version import __version__

__all__ = [
    "SACD",
    "EREReplayBuffer",
    "MaxEntSAC",
    "PrioritizedEREReplayBuffer",
    "PrioritizedReplayBuffer",
    "ReplayProgressCallback",
    "SoftDQN",
    "Temperature",
    "__version__",
]
