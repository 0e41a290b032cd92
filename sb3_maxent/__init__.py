"""Maximum-entropy reinforcement learning as drop-in Stable-Baselines3 classes.

The algorithms need only SB3, sb3-contrib, Gymnasium and torch; the zoo commands (``sb3_maxent.zoo``,
``sb3-maxent``) need the ``[zoo]`` extra, and register with rl_zoo3 when they are imported.
"""

from sb3_maxent import envs  # noqa: F401 (registers sb3_maxent/GridWorld-v0)
from sb3_maxent.common.buffers import (
    EREReplayBuffer,
    PrioritizedEREReplayBuffer,
    PrioritizedReplayBuffer,
    ReplayProgressCallback,
)
from sb3_maxent.common.temperature import Temperature
from sb3_maxent.dspg import DSPG
from sb3_maxent.maxent_sac import MaxEntSAC
from sb3_maxent.sacd import SACD
from sb3_maxent.soft_dqn import SoftDQN
from sb3_maxent.sql import SQL
from sb3_maxent.version import __version__

__all__ = [
    "DSPG",
    "SACD",
    "SQL",
    "EREReplayBuffer",
    "MaxEntSAC",
    "PrioritizedEREReplayBuffer",
    "PrioritizedReplayBuffer",
    "ReplayProgressCallback",
    "SoftDQN",
    "Temperature",
    "__version__",
]
