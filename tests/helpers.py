"""What the test files share: every algorithm of the registry with a small env it supports, and the small settings
the tests train with (SB3's tests' tiny runs)."""

from __future__ import annotations

import copy
from typing import Any

import sb3_maxent
from sb3_maxent.registry import ALGO_CLASSES

#: the small env of each algorithm's action space: CartPole-v1 (Discrete) or Pendulum-v1 (Box)
_ENV_IDS = {
    "SACD": "CartPole-v1",
    "MaxEntSAC": "Pendulum-v1",
    "SoftDQN": "CartPole-v1",
    "DSPG": "Pendulum-v1",
    "SQL": "Pendulum-v1",
}
if set(_ENV_IDS) != set(ALGO_CLASSES.values()):
    raise AssertionError(f"give each algorithm of sb3_maxent.registry a test env: {sorted(set(ALGO_CLASSES.values()))}")

#: (algorithm class, env id) of each algorithm of the registry, in the registry's order
ALGORITHMS: list[tuple[type, str]] = [
    (getattr(sb3_maxent, name), _ENV_IDS[name]) for name in dict.fromkeys(ALGO_CLASSES.values())
]

_SMALL: dict[str, Any] = dict(buffer_size=500, learning_starts=50, batch_size=16, policy_kwargs=dict(net_arch=[16]))
_TINY: dict[str, Any] = dict(buffer_size=200, learning_starts=20, batch_size=8, policy_kwargs=dict(net_arch=[8]))


def small(**changes: Any) -> dict[str, Any]:
    """Settings of a model that trains a few hundred steps, with ``changes``: a fresh dict each call (SB3 keeps and
    writes to the ``policy_kwargs`` it is given)."""
    return {**copy.deepcopy(_SMALL), **changes}


def tiny(**changes: Any) -> dict[str, Any]:
    """Settings of a model that is saved, loaded or trained a few steps (the loader's and the contracts' tests),
    with ``changes``: a fresh dict each call."""
    return {**copy.deepcopy(_TINY), **changes}
