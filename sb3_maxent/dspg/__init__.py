"""Deep soft policy gradient (DSPG)."""

from sb3_maxent.dspg.dspg import DSPG

__all__ = ["DSPG"]
