"""Catch NaN and inf where they enter training: the env's observations and rewards, the model's actions.

SB3's ``VecCheckNan`` says *that* a value was not finite; :class:`VecCheckFinite` also says where:
the env id, the sub-env, the step number and the field, and raises at that step. The ``sb3-maxent``
commands wrap every env with it (``--no-check-finite`` turns it off for speed)::

    from sb3_maxent.zoo.checks import VecCheckFinite
    env = VecCheckFinite(make_vec_env("Pendulum-v1", n_envs=4))
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecCheckNan, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn


class NonFiniteValueError(ValueError):
    """An observation, reward or action was NaN or inf. ``field``, ``step`` and ``env_index`` say where."""

    def __init__(self, message: str, field: str, step: int, env_index: int):
        super().__init__(message)
        self.field, self.step, self.env_index = field, step, env_index


def _env_id(venv: VecEnv) -> str:
    try:
        spec = venv.get_attr("spec", indices=[0])[0]
    except (AttributeError, IndexError):
        spec = None
    return spec.id if spec is not None else type(venv.unwrapped).__name__


class VecCheckFinite(VecCheckNan):
    """Raise :class:`NonFiniteValueError` at the first step with a NaN or inf observation, reward or action.

    Steps are counted per call of ``step`` (one step of every sub-env), from 1, over the wrapper's life;
    a value seen at reset is reported as step 0.

    :param venv: the vectorized env to wrap
    :param env_id: name used in messages (default: the env's registered id)
    """

    def __init__(self, venv: VecEnv, env_id: str | None = None):
        super().__init__(venv, raise_exception=True, warn_once=False, check_inf=True)
        self.env_id = env_id or _env_id(venv)
        self.num_steps = 0

    def step_wait(self) -> VecEnvStepReturn:
        self.num_steps += 1
        observations, rewards, dones, infos = super().step_wait()
        for index, info in enumerate(infos):
            # the last observation of an episode never reaches step()'s return value
            if "terminal_observation" in info:
                self._check_val("terminal", terminal_observation=info["terminal_observation"], index=index)
        return observations, rewards, dones, infos

    def _check_val(self, event: str, index: int | None = None, **kwargs: Any) -> None:
        for field, value in kwargs.items():
            if field == "dones":
                continue
            items = value.items() if isinstance(value, dict) else [(None, value)]
            for key, item in items:
                array = np.asarray(item)
                if not np.issubdtype(array.dtype, np.number):
                    continue
                bad = ~np.isfinite(array)
                if bad.any():
                    self._raise(event, field if key is None else f"{field}[{key!r}]", array, bad, index)

    def _raise(self, event: str, field: str, array: np.ndarray, bad: np.ndarray, index: int | None) -> None:
        sub_env = int(np.argwhere(bad)[0][0]) if index is None and array.ndim > 0 else (index or 0)
        kind = "NaN" if np.isnan(array[bad]).any() else "inf"
        if event == "step_async":
            step, origin = (
                self.num_steps + 1,
                (
                    "the model produced it: its weights have diverged (try a lower learning rate, smaller rewards "
                    "or normalized observations)"
                ),
            )
        elif event == "reset":
            step, origin = self.num_steps, "the env returned it from reset()"
        else:
            step, origin = self.num_steps, "the env returned it from step()"
        raise NonFiniteValueError(
            f"{kind} in {field} of env {self.env_id!r} (sub-env {sub_env}) at step {step}: {origin}.",
            field=field,
            step=step,
            env_index=sub_env,
        )
