"""SB3's ``SAC`` surface for MaxEntSAC: the attributes and the file layout that code written for SAC reads.

``MaxEntSAC`` is a subclass of SB3's ``SAC`` (rl_zoo3 and other SB3 code test ``isinstance(model, (SAC, TQC))``) whose
temperature is the package's :class:`~sb3_maxent.common.temperature.Temperature`. :class:`SACAttributesMixin` gives
it SAC's names for that temperature, with SAC's meanings, and saves its parts under SAC's names, so that SB3's
``SAC.load`` reads a MaxEntSAC file and ``MaxEntSAC.load`` reads a SAC file (docs/modules/maxent_sac.md, "A SAC
where SB3 expects one"). ``target_entropy``, the target now as a float, is the template's already.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import torch as th


class SACAttributesMixin:
    """SAC's ``log_ent_coef``, ``ent_coef_optimizer`` and ``ent_coef_tensor``, and SAC's file layout; put it before
    :class:`~sb3_maxent.common.off_policy.MaxEntOffPolicyAlgorithm` in the bases."""

    @property
    def log_ent_coef(self) -> th.Tensor | None:
        """log alpha, the learned parameter (SAC's ``log_ent_coef``); None when alpha is not learned."""
        temperature = self.__dict__.get("temperature")
        return None if temperature is None else temperature.log_ent_coef

    @property
    def ent_coef_optimizer(self) -> th.optim.Optimizer | None:
        """The optimizer of ``log_ent_coef`` (SAC's ``ent_coef_optimizer``); None when alpha is not learned."""
        temperature = self.__dict__.get("temperature")
        return None if temperature is None else temperature.optimizer

    @property
    def ent_coef_tensor(self) -> th.Tensor | None:
        """alpha now when it is not learned (SAC's ``ent_coef_tensor``: constant, or annealed here); else None."""
        temperature = self.__dict__.get("temperature")
        if temperature is None or temperature.learned:
            return None
        return temperature.value(self._current_progress_remaining)  # type: ignore[attr-defined]

    #: SAC's names for the temperature's parts, so that SB3's ``SAC.load`` reads a MaxEntSAC file and back
    LEGACY_PARAMETER_NAMES: ClassVar[dict[str, str]] = {"ent_coef_optimizer": "temperature.optimizer"}

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, variables = super()._get_torch_save_params()  # type: ignore[misc]
        renamed = {"temperature.optimizer": "ent_coef_optimizer", "temperature.log_ent_coef": "log_ent_coef"}
        return [renamed.get(name, name) for name in state_dicts], [renamed.get(name, name) for name in variables]

    def _expected_variable_shapes(self) -> dict[str, tuple[int, ...]]:
        return {"log_ent_coef": (1,)} if self.temperature.learned else {}  # type: ignore[attr-defined]

    def _saved_values(self) -> dict[str, Any]:
        """SAC's ``target_entropy``, the float SB3's ``SAC.load`` reads (the constructor's value is
        ``target_entropy_spec``, saved as an attribute)."""
        return {**super()._saved_values(), "target_entropy": self.target_entropy}  # type: ignore[misc]

    def _adopt_saved_target_entropy(self, saved: Any) -> None:
        """A loaded file's ``target_entropy``: an earlier MaxEntSAC's constructor value (a string, or a float spec),
        SB3's SAC's float, or the float this class saves beside ``target_entropy_spec`` (what its spec gives)."""
        if saved is None:
            return
        if isinstance(saved, str):
            self.target_entropy_spec = saved
        elif isinstance(self.target_entropy_spec, str) and self.target_entropy_spec == "auto":
            default = float(self._default_target_entropy())  # type: ignore[attr-defined]
            if not math.isclose(float(saved), default, rel_tol=1e-6, abs_tol=1e-6):
                self.target_entropy_spec = float(saved)
