"""rl_zoo3's ``ParallelTrainCallback`` with the package's models: refused, with the reason, for a model that is not SAC.

The callback trains a copy of the model that it loads with SB3's ``SAC.load``, which keeps SAC's parts only: a
MaxEntSAC with another entropy, an ensemble, OAC or an annealed temperature (and DSPG, a subclass) would be trained
as SAC. :func:`refuse_parallel_training` is one of the core's
:data:`~sb3_maxent.common.off_policy.LEARN_CHECKS`, added by :func:`sb3_maxent.zoo.registry.register` (that is, by
``import sb3_maxent.zoo``), so that the core never looks for the zoo.
"""

from __future__ import annotations

from typing import Any

from rl_zoo3.callbacks import ParallelTrainCallback
from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_maxent.maxent_sac import MaxEntSAC


def _callbacks(callback: MaybeCallback) -> list[Any]:
    """Every callback in ``callback``: lists and ``CallbackList``s opened, to any depth."""
    found, stack = [], [callback]
    while stack:
        item = stack.pop()
        if isinstance(item, (list, tuple)):
            stack.extend(item)
        elif hasattr(item, "callbacks") and isinstance(item.callbacks, list):
            stack.extend(item.callbacks)
        elif item is not None:
            found.append(item)
    return found


def refuse_parallel_training(model: Any, callback: MaybeCallback) -> None:
    """Raise a ``ValueError`` when ``callback`` holds a ``ParallelTrainCallback`` and ``model`` is a MaxEntSAC that
    is not SAC (:meth:`~sb3_maxent.MaxEntSAC.sac_equivalent` says why)."""
    if not isinstance(model, MaxEntSAC):
        return
    if not any(isinstance(item, ParallelTrainCallback) for item in _callbacks(callback)):
        return
    reason = model.sac_equivalent()
    if reason is not None:
        raise ValueError(
            "rl_zoo3's ParallelTrainCallback trains a copy of the model loaded with SB3's SAC.load, "
            f"which would drop what makes this model differ from SAC ({reason}). Use it with a "
            "MaxEntSAC that is SAC (Shannon, one policy, constant or learned alpha), or train without it."
        )
