"""Maximum-entropy reinforcement learning as drop-in Stable-Baselines3 classes."""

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

# rl_zoo3's registries (ALGOS, HYPERPARAMS_SAMPLER, HYPERPARAMS_CONVERTER) learn the package's zoo keys
from sb3_maxent.zoo.registry import register as _register_with_rl_zoo3

_register_with_rl_zoo3()
