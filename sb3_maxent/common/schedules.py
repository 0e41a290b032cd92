"""Annealing schedules written as plain strings, so that they work in YAML files.

Grammar (one rule for every annealed quantity of the package: the temperature ``ent_coef``,
the ``target_entropy`` and SACD's ``target_entropy_ratio``)::

    <value>                          a constant, e.g. ``0.1`` or ``"0.1"``
    lin_<start>_<end>                linear from start to end over the whole training run
    lin_<start>_<end>_<fraction>     ... reaching ``end`` after ``fraction`` of the run, then constant
    exp_<start>_<end>[_<fraction>]   the same, but geometric: start * (end / start) ** t

``t = min(progress / fraction, 1)`` where ``progress = 1 - progress_remaining`` is the fraction of
``total_timesteps`` done, exactly the quantity SB3 uses for its learning-rate schedules.
Example: ``"exp_0.5_0.005_0.8"`` divides the value by 100 over the first 80% of training.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

_GRAMMAR = (
    "expected a number or 'lin_<start>_<end>[_<fraction>]' / 'exp_<start>_<end>[_<fraction>]' "
    "(e.g. 'lin_0.5_0.005' or 'exp_0.5_0.005_0.8')"
)


@dataclass(frozen=True)
class AnnealedValue:
    """A value that moves from ``start`` to ``end`` over the first ``fraction`` of training.

    :param start: value at the start of training
    :param end: value once ``fraction`` of training is done
    :param fraction: fraction of ``total_timesteps`` over which to anneal, in (0, 1]
    :param kind: ``"constant"``, ``"lin"`` (linear) or ``"exp"`` (geometric interpolation)
    """

    start: float
    end: float
    fraction: float = 1.0
    kind: str = "lin"

    def __post_init__(self) -> None:
        if self.kind not in ("constant", "lin", "exp"):
            raise ValueError(f"Unknown schedule kind {self.kind!r}: use 'constant', 'lin' or 'exp'.")
        if not (0.0 < self.fraction <= 1.0):
            raise ValueError(f"The annealing fraction must lie in (0, 1], got {self.fraction}.")
        if not (math.isfinite(self.start) and math.isfinite(self.end)):
            raise ValueError(f"Schedule values must be finite, got start={self.start}, end={self.end}.")
        if self.kind == "exp" and (self.start <= 0.0 or self.end <= 0.0):
            raise ValueError(
                f"An exponential schedule needs positive start and end values, got {self.start} and "
                f"{self.end}; use 'lin_...' for values that are zero or negative."
            )

    @property
    def is_constant(self) -> bool:
        return self.kind == "constant" or self.start == self.end

    def __call__(self, progress_remaining: float) -> float:
        """Value at ``progress_remaining`` (1 at the start of training, 0 at the end, as in SB3)."""
        if self.is_constant:
            return self.start
        t = min(max(1.0 - progress_remaining, 0.0) / self.fraction, 1.0)
        if self.kind == "lin":
            return self.start + t * (self.end - self.start)
        return self.start * (self.end / self.start) ** t


def parse_annealed(spec: float | int | str | AnnealedValue, name: str = "value") -> AnnealedValue:
    """Read a constant or an annealing string (grammar in the module docstring).

    :param spec: the user's value
    :param name: the argument's name, used in error messages
    :return: the schedule
    """
    if isinstance(spec, AnnealedValue):
        return spec
    if isinstance(spec, bool):
        raise TypeError(f"{name}={spec!r}: {_GRAMMAR}.")
    if isinstance(spec, (int, float)):
        return AnnealedValue(float(spec), float(spec), kind="constant")
    if not isinstance(spec, str):
        raise TypeError(f"{name}={spec!r} has type {type(spec).__name__}: {_GRAMMAR}.")
    text = spec.strip().lower()
    try:
        return AnnealedValue(float(text), float(text), kind="constant")
    except ValueError:
        pass
    parts = text.split("_")
    if parts[0] not in ("lin", "exp") or len(parts) not in (3, 4):
        raise ValueError(f"{name}={spec!r} is not understood: {_GRAMMAR}.")
    try:
        numbers = [float(p) for p in parts[1:]]
    except ValueError:
        raise ValueError(f"{name}={spec!r} is not understood: {_GRAMMAR}.") from None
    try:
        return AnnealedValue(*numbers, kind=parts[0])  # type: ignore[misc]
    except ValueError as error:
        raise ValueError(f"{name}={spec!r}: {error}") from None
