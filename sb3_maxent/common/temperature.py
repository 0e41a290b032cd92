"""The temperature (entropy coefficient) alpha: the only implementation in the package.

Every algorithm of ``sb3_maxent`` builds one :class:`Temperature` from its ``ent_coef`` and
``target_entropy`` arguments. Accepted ``ent_coef`` values:

=========================  ==========================================================================
``0.1`` or ``"0.1"``       constant alpha
``"auto"``                 learned alpha (Haarnoja et al. 2019, eq. 18), initial value 1.0
``"auto_0.1"``             learned alpha, initial value 0.1 (SB3's spelling)
``"lin_0.5_0.005"``        alpha annealed linearly from 0.5 to 0.005 over training
``"exp_0.5_0.005_0.8"``    alpha annealed geometrically from 0.5 to 0.005 over the first 80% of training
=========================  ==========================================================================

The target entropy of the automatic mode may itself be annealed with the same grammar (see
:mod:`sb3_maxent.common.schedules`).
"""

from __future__ import annotations

import math

import torch as th

from sb3_maxent.common.schedules import AnnealedValue, parse_annealed


def ent_coef_loss(log_ent_coef: th.Tensor, entropy: th.Tensor, target_entropy: float | th.Tensor) -> th.Tensor:
    """Temperature loss of automatic entropy adjustment (Haarnoja et al. 2019, arXiv 1812.05905, eq. 18).

    ``J(alpha) = E_s[alpha * (H(pi(.|s)) - target)]``, optimised in log space as SB3 does
    (``log alpha`` instead of ``alpha``, see rail-berkeley/softlearning#37): when the policy's
    entropy is above the target the gradient lowers alpha, below it alpha rises.

    :param log_ent_coef: log of alpha, shape (1,), requires grad
    :param entropy: entropy estimate per state, shape (batch,), no gradient is taken through it
    :param target_entropy: the target entropy
    :return: scalar loss
    """
    return (log_ent_coef * (entropy.detach() - target_entropy)).mean()


def _parse_auto(spec: str) -> float | None:
    """Initial alpha of an ``"auto"``/``"auto_<init>"`` string, ``None`` if ``spec`` is not one."""
    text = spec.strip().lower()
    if text == "auto":
        return 1.0
    if not text.startswith("auto_"):
        return None
    try:
        init_value = float(text[len("auto_") :])
    except ValueError:
        raise ValueError(f"ent_coef={spec!r}: write 'auto' or 'auto_<initial value>', e.g. 'auto_0.1'.") from None
    if not (init_value > 0.0 and math.isfinite(init_value)):
        raise ValueError(f"ent_coef={spec!r}: the initial value of a learned ent_coef must be > 0.")
    return init_value


class Temperature:
    """Owns alpha: constant, annealed, or learned against a (possibly annealed) target entropy.

    :param ent_coef: the user's ``ent_coef`` (see the module docstring)
    :param target_entropy: the target entropy, used when alpha is learned and logged in every mode; None for an
        algorithm whose alpha is never learned (it has no target)
    :param learning_rate: Adam learning rate for ``log_ent_coef`` (updated by the algorithm's lr schedule)
    :param device: torch device
    """

    def __init__(
        self,
        ent_coef: float | str,
        target_entropy: float | str | AnnealedValue | None,
        learning_rate: float,
        device: th.device | str = "cpu",
    ) -> None:
        self.device = th.device(device)
        init_value, self.schedule = _parse_ent_coef(ent_coef)
        if init_value is not None and target_entropy is None:
            raise ValueError(f"ent_coef={ent_coef!r} learns alpha, which needs a target entropy (got None).")
        self.target_schedule = None if target_entropy is None else parse_annealed(target_entropy, "target_entropy")
        self.log_ent_coef: th.Tensor | None = None
        self.optimizer: th.optim.Adam | None = None
        if init_value is not None:
            self.log_ent_coef = th.full((1,), math.log(init_value), device=self.device).requires_grad_(True)
            try:  # the fused kernel: one operation per step instead of about ten on a one-element tensor
                self.optimizer = th.optim.Adam([self.log_ent_coef], lr=learning_rate, fused=True)
            except RuntimeError:  # a device without fused Adam
                self.optimizer = th.optim.Adam([self.log_ent_coef], lr=learning_rate)
        else:
            self._constant = th.tensor([self.schedule.start], device=self.device) if self.schedule.is_constant else None

    @property
    def learned(self) -> bool:
        """Whether alpha is learned (``"auto"`` modes)."""
        return self.optimizer is not None

    @property
    def mode(self) -> str:
        """``"auto"``, ``"annealed"`` or ``"constant"``."""
        if self.schedule is None:
            return "auto"
        return "constant" if self.schedule.is_constant else "annealed"

    def value(self, progress_remaining: float) -> th.Tensor:
        """Alpha to use in this gradient step, shape (1,), detached from any graph."""
        if self.schedule is None:  # learned
            return th.exp(self.log_ent_coef.detach())  # type: ignore[union-attr]
        if self._constant is not None:
            return self._constant
        return th.tensor([self.schedule(progress_remaining)], device=self.device)

    def target_entropy(self, progress_remaining: float) -> float | None:
        """Target entropy at this point of training (None without a target)."""
        return None if self.target_schedule is None else self.target_schedule(progress_remaining)

    def update(
        self, entropy: th.Tensor, progress_remaining: float = 1.0, target_entropy: float | th.Tensor | None = None
    ) -> th.Tensor | None:
        """One Adam step on ``log_ent_coef`` (learned mode only).

        :param entropy: the policy's entropy per state on the current batch
        :param progress_remaining: SB3's progress (1 -> 0), to read an annealed target
        :param target_entropy: the target itself, instead of reading it at ``progress_remaining``: the training
            template reads it once per ``train()`` call, and a captured step reads it from a device buffer
        :return: the loss, detached (a tensor on the device: reading it is left to the caller, once per ``train()``),
            or ``None`` when alpha is not learned
        """
        if self.optimizer is None or self.log_ent_coef is None:
            return None
        if target_entropy is None:
            target_entropy = self.target_entropy(progress_remaining)
        loss = ent_coef_loss(self.log_ent_coef, entropy, target_entropy)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        return loss.detach()


def _parse_ent_coef(ent_coef: float | str) -> tuple[float | None, AnnealedValue | None]:
    """``(initial alpha, None)`` for a learned ``ent_coef``, ``(None, schedule)`` for a constant or annealed one."""
    init_value = _parse_auto(ent_coef) if isinstance(ent_coef, str) else None
    if init_value is not None:
        return init_value, None
    try:
        schedule = parse_annealed(ent_coef, "ent_coef")
    except (TypeError, ValueError) as error:
        raise ValueError(f"{error} For ent_coef, 'auto' and 'auto_<initial value>' are accepted as well.") from None
    if min(schedule.start, schedule.end) < 0.0:
        raise ValueError(f"ent_coef={ent_coef!r}: the temperature cannot be negative.")
    return None, schedule


def check_ent_coef(ent_coef: object) -> bool:
    """Validate an ``ent_coef`` argument early (in ``__init__``), so that a typo fails before training; return whether
    it asks for a learned alpha."""
    init_value, _ = _parse_ent_coef(ent_coef)  # type: ignore[arg-type]
    return init_value is not None
