"""Optimizer settings that take the fast kernels (docs/guide/performance.md).

- :func:`fused_optimizer_kwargs`: Adam's single fused kernel per step instead of one loop over the parameters
  (the same update to float rounding); :func:`policy_optimizer_kwargs` applies it to a policy's optimizer.

Checked against the plain computation in ``tests/test_critics.py``.
"""

from __future__ import annotations

from typing import Any

import torch as th

#: Optimizers that have a fused kernel (CPU and CUDA) in the torch versions this package supports.
_FUSED_OPTIMIZERS = (th.optim.Adam, th.optim.AdamW)

#: Options of an optimizer that choose its implementation: when the user sets one, it is left alone.
_IMPLEMENTATION_KEYS = ("fused", "foreach", "differentiable", "capturable")


def fused_optimizer_kwargs(optimizer_class: type[th.optim.Optimizer], optimizer_kwargs: dict[str, Any]) -> dict:
    """``optimizer_kwargs`` plus ``fused=True`` for Adam and AdamW, unless the user chose an implementation.

    The fused kernel runs one pass over all parameters per step instead of about ten tensor operations
    per parameter; the update is the same to float rounding. Any other optimizer is left as it is.
    """
    if not (isinstance(optimizer_class, type) and issubclass(optimizer_class, _FUSED_OPTIMIZERS)):
        return dict(optimizer_kwargs)
    if any(key in optimizer_kwargs for key in _IMPLEMENTATION_KEYS):
        return dict(optimizer_kwargs)
    return {**optimizer_kwargs, "fused": True}


def policy_optimizer_kwargs(policy: Any) -> dict[str, Any]:
    """The keyword arguments for every optimizer of ``policy``: its ``optimizer_kwargs``, plus ``fused=True``
    when the policy has ``fused_optimizer=True`` (the package's policies; SB3's have no such attribute)."""
    if getattr(policy, "fused_optimizer", False):
        return fused_optimizer_kwargs(policy.optimizer_class, policy.optimizer_kwargs)
    return dict(policy.optimizer_kwargs)
