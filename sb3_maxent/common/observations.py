"""Batches of observations repeated for several sampled actions per state: one function, two layouts.

- ``"blocks"``: the batch stacked ``times`` times, copy j in rows ``j*B .. (j+1)*B`` (``torch.cat``); a (M*B, ...)
  result reshapes to (M, B, ...). MaxEntSAC and DSPG sample M actions per state this way.
- ``"interleaved"``: each state repeated ``times`` times in a row (``repeat_interleave``); a (B*K, ...) result
  reshapes to (B, K, ...). SQL's particles per state are laid out this way.
"""

from __future__ import annotations

from typing import Any

import torch as th


def repeat_observations(observations: Any, times: int, layout: str = "blocks") -> Any:
    """``observations`` (a tensor or a dict of tensors, batch first) repeated ``times`` times in ``layout``."""
    if layout not in ("blocks", "interleaved"):
        raise ValueError(f"layout must be 'blocks' or 'interleaved', got {layout!r}")
    if times == 1:
        return observations

    def repeat(value: th.Tensor) -> th.Tensor:
        return th.cat([value] * times) if layout == "blocks" else value.repeat_interleave(times, dim=0)

    if isinstance(observations, dict):
        return {key: repeat(value) for key, value in observations.items()}
    return repeat(observations)
