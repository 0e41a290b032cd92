"""Soft Q-learning for continuous actions with an amortised SVGD sampler (SQL)."""

from sb3_maxent.sql.sql import SQL

__all__ = ["SQL"]
