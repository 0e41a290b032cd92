"""Target-network updates: SB3's ``polyak_update`` as two ``_foreach`` calls, the same numbers.

Checked against SB3's ``polyak_update`` in ``tests/test_critics.py``.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch as th


def polyak_update_foreach(params: Iterable[th.Tensor], target_params: Iterable[th.Tensor], tau: float) -> None:
    """``target <- (1 - tau) target + tau param`` for every pair, as SB3's ``polyak_update`` (same operations,
    ``mul_`` then ``add_``, in the same order), in two ``_foreach`` calls instead of a loop."""
    params, target_params = list(params), list(target_params)
    if len(params) != len(target_params):
        raise ValueError(f"{len(params)} parameters but {len(target_params)} target parameters")
    if not params:
        return
    with th.no_grad():
        th._foreach_mul_(target_params, 1.0 - tau)
        th._foreach_add_(target_params, params, alpha=tau)
