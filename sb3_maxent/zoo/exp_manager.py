"""rl_zoo3's ``ExperimentManager`` with the package's rules: configs are data, trials fail cleanly.

Differences from rl_zoo3's class (everything else, the env creation, the evaluation and pruning
callbacks, the objective, is rl_zoo3's):

- the default config is ``zoo_configs/<algo>.yml``,
- hyperparameter files and ``--hyperparams`` values are read by :mod:`sb3_maxent.zoo.hyperparams`
  (safe YAML, literals only, allow-listed class names, unknown keys refused with a suggestion), so
  rl_zoo3's ``eval`` of strings never sees a string,
- every env is wrapped in :class:`~sb3_maxent.zoo.checks.VecCheckFinite` unless ``check_finite=False``,
- VecNormalize statistics are read only when the config normalizes and ``-i`` names a trained agent, from
  ``<dir of the agent>/<env>/vecnormalize.pkl``, through the package's safe loader (rl_zoo3 unpickles
  ``./<env>/vecnormalize.pkl`` with plain pickle whenever it exists, even when the config does not normalize),
- :meth:`objective` stores why a trial failed or was pruned on the trial (``fail_reason``), and turns a
  trial whose training diverged (rl_zoo3 prunes those) or whose result is NaN or infinite into a failure
  (reason ``diverged: ...``), so it can never become the best trial; it still counts toward
  ``--max-total-trials``.
"""

from __future__ import annotations

import math
import sys
from collections import OrderedDict
from typing import Any

import optuna
from rl_zoo3.exp_manager import ExperimentManager
from stable_baselines3.common.vec_env import VecEnv

from sb3_maxent.zoo.checks import VecCheckFinite
from sb3_maxent.zoo.hyperparams import (
    CONFIG_DIR,
    ConfigError,
    check_buffer_memory,
    check_entry,
    check_wrapper_paths,
    is_data,
    read_entry,
    to_plain,
)
from sb3_maxent.zoo.registry import algo_class, register
from sb3_maxent.zoo.samplers import with_base_policy_kwargs


class NonFiniteObjectiveError(RuntimeError):
    """A trial's evaluation return was NaN or infinite."""


class TrialDivergedError(RuntimeError):
    """A trial's training diverged (NaN or inf in the losses or actions): the trial fails, it is not pruned."""


def pruning_warmup(n_evaluations: int, n_timesteps: int, n_envs: int, learning_starts: int) -> int:
    """The median pruner's ``n_warmup_steps``: the first evaluation it may prune on is the later of rl_zoo3's
    (``n_evaluations // 3``) and the first one made after ``learning_starts``.

    Evaluation ``k`` (1, 2, ...) comes after ``k`` times rl_zoo3's ``int(n_timesteps / n_evaluations) // n_envs``
    calls of ``n_envs`` steps each; optuna prunes at report ``k`` only when ``k >= n_warmup_steps``.
    """
    steps_between = max(int(n_timesteps / n_evaluations) // n_envs, 1) * n_envs
    before_learning = learning_starts // steps_between  # evaluations at or before learning_starts
    return max(n_evaluations // 3, before_learning + 1)


def default_learning_starts(algo_class: type) -> int:
    """``learning_starts`` of ``algo_class``'s constructor (following ``**kwargs`` to the parent's, as DSPG's); 0
    when it takes none."""
    import inspect

    for klass in algo_class.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        parameter = inspect.signature(init).parameters.get("learning_starts")
        if parameter is not None and isinstance(parameter.default, int):
            return int(parameter.default)
    return 0


def check_tuning_budget(n_timesteps: int, learning_starts: int, source: str) -> None:
    """Refuse a trial budget at or below ``learning_starts``: no trial would take a gradient step, every evaluation
    would score the untrained policy, and an export would pick its "best" entry from noise.

    :param source: where ``learning_starts`` comes from (``--hyperparams``, the entry, the algorithm's default)
    :raises ConfigError: one line naming ``learning_starts``
    """
    if n_timesteps <= learning_starts:
        raise ConfigError(
            f"-n {n_timesteps} steps per trial is at or below learning_starts {learning_starts} ({source}): no trial "
            "would take a gradient step and the study would rank untrained policies; raise -n above it or lower "
            "learning_starts (--hyperparams learning_starts:N)"
        )


def learning_starts_warning(n_timesteps: int, learning_starts: int) -> str | None:
    """The warning for a ``learning_starts`` that leaves less than a tenth of a trial's steps for learning."""
    left = n_timesteps - learning_starts
    if n_timesteps > 0 and left < 0.1 * n_timesteps:
        share = max(left, 0) / n_timesteps
        return (
            f"learning_starts {learning_starts} leaves {max(left, 0)} of a trial's {n_timesteps} steps ({share:.0%}) "
            "for learning: the trials will rank barely trained policies"
        )
    return None


def tuning_budget_warnings(n_timesteps: int, learning_starts: int, n_evaluations: int, n_envs: int = 1) -> list[str]:
    """What makes a study's trials score little but noise, each as one line (the command goes on):
    ``learning_starts`` leaving less than a tenth of the steps for learning (:func:`learning_starts_warning`), more
    evaluations than steps, and evaluations made at or before ``learning_starts`` (rl_zoo3 evaluates every
    ``int(n_timesteps / n_evaluations)`` steps; they score the untrained policy, and are not pruned on:
    :func:`pruning_warmup`)."""
    warnings = [text for text in [learning_starts_warning(n_timesteps, learning_starts)] if text]
    if n_evaluations > n_timesteps:
        warnings.append(
            f"--n-evaluations {n_evaluations} is more than a trial's {n_timesteps} steps: each trial evaluates after "
            "every step; lower --n-evaluations"
        )
        return warnings
    steps_between = max(int(n_timesteps / n_evaluations) // n_envs, 1) * n_envs
    before = min(learning_starts // steps_between, n_evaluations)
    if before >= 1:
        warnings.append(
            f"--n-evaluations {n_evaluations}: an evaluation every {steps_between} steps puts {before} of the "
            f"{n_evaluations} evaluations at or before learning_starts {learning_starts}, where they score the "
            "untrained policy; lower --n-evaluations or learning_starts"
        )
    return warnings


class MaxEntExperimentManager(ExperimentManager):
    """:class:`rl_zoo3.exp_manager.ExperimentManager` for the package's algorithms.

    The other parameters are rl_zoo3's; ``hyperparams`` must be data, as parsed from ``--hyperparams``.

    :param check_finite: wrap every env in ``VecCheckFinite``
    :param trusted: allow paths outside ``log_folder`` in the kwargs of the entry's ``env_wrapper``,
        ``vec_env_wrapper`` and ``callback`` (:func:`~sb3_maxent.zoo.hyperparams.check_wrapper_paths`)
    """

    def __init__(
        self,
        args: Any,
        algo: str,
        env_id: str,
        log_folder: str,
        config: str | None = None,
        check_finite: bool = True,
        trusted: bool = False,
        **kwargs: Any,
    ):
        register()
        config = config or str(CONFIG_DIR / f"{algo}.yml")
        super().__init__(args, algo, env_id, log_folder, config=config, **kwargs)
        self.check_finite = check_finite
        self.trusted = trusted
        self.trained_agent_timesteps: int | None = None

    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        raw = read_entry(self.config, self.env_name.gym_id, is_atari=self._is_atari)
        if self.storage and self.study_name and self.trial_id is not None:
            raw.update(self.load_trial(self.storage, self.study_name, self.trial_id))
        raw.update(self.custom_hyperparams or {})
        raw.setdefault("policy", "MlpPolicy")  # as sb3-maxent train does
        source = f"the entry for {self.env_name.gym_id} in {self.config}"
        converted = check_entry(algo_class(self.algo), raw, self.n_timesteps, source=source)
        if "n_timesteps" not in converted:  # -n gives it (rl_zoo3 needs the key); config.yml records it
            raw["n_timesteps"] = converted["n_timesteps"] = self.n_timesteps
        if not self.trusted:
            check_wrapper_paths(raw, self.log_folder)
        saved = OrderedDict((key, raw[key]) for key in sorted(raw))
        self.saved_hyperparams = dict(saved)  # the entry as data: what a study records to export from
        if self.verbose > 0:
            print(f"Hyperparameters from {self.config} (tuned ones are overridden): {dict(saved)}")
        return converted, saved

    def load_trial(
        self, storage: str, study_name: str, trial_id: int | None = None, convert: bool = True
    ) -> dict[str, Any]:
        """rl_zoo3's ``load_trial``, with a missing study, a trial number the study does not have (rl_zoo3 indexes
        ``study.trials``, so -1 silently took the last trial) and a trial without parameters refused."""
        from sb3_maxent.zoo.storage import redact

        try:
            study = optuna.load_study(storage=storage, study_name=study_name)
        except KeyError:
            raise ConfigError(f"no study {study_name!r} in {redact(storage)}") from None
        if trial_id is not None:
            count = len(study.trials)
            if not (isinstance(trial_id, int) and 0 <= trial_id < count):
                numbers = f"trials 0 to {count - 1}" if count else "no trials"
                raise ConfigError(f"--trial-id {trial_id}: study {study_name!r} has {numbers}")
            trial = study.trials[trial_id]
            if not trial.params:
                raise ConfigError(
                    f"--trial-id {trial_id}: trial #{trial_id} of {study_name!r} ({trial.state.name.lower()}) "
                    "has no sampled parameters"
                )
        return super().load_trial(storage, study_name, trial_id, convert)

    def _preprocess_action_noise(
        self, hyperparams: dict[str, Any], saved_hyperparams: dict[str, Any], env: VecEnv
    ) -> dict[str, Any]:
        # the first moment the env's spaces are known and the model is not built yet: refuse a replay buffer
        # larger than the machine's memory
        check_buffer_memory(algo_class(self.algo), hyperparams, env.observation_space, env.action_space, env.num_envs)
        return super()._preprocess_action_noise(hyperparams, saved_hyperparams, env)

    def _save_config(self, saved_hyperparams: dict[str, Any]) -> None:
        """``config.yml`` as a ready ``zoo_configs`` entry (``{env_id: {...}}``, plain YAML: rl_zoo3 dumps an
        ``OrderedDict`` with Python tags that safe loaders refuse), ``args.yml`` and ``command.txt`` without
        the storage password."""
        from pathlib import Path

        import yaml

        from sb3_maxent.zoo.storage import redact

        folder = Path(self.params_path)
        entry = {self.env_name.gym_id: to_plain(dict(saved_hyperparams))}
        (folder / "config.yml").write_text(yaml.safe_dump(entry, sort_keys=True, default_flow_style=None))
        args = {key: to_plain(value) for key, value in sorted(vars(self.args).items()) if is_data(value)}
        for key in ("env_kwargs", "eval_env_kwargs", "hyperparams"):
            # mappings, None when not given: rl_zoo3's enjoy replaces the config's env_kwargs by any that are not None
            if key in args and not args[key]:
                args[key] = None
        if args.get("storage"):
            args["storage"] = redact(args["storage"])
        if self.trained_agent_timesteps is not None:
            args["trained_agent_timesteps"] = self.trained_agent_timesteps
        (folder / "args.yml").write_text(yaml.safe_dump(args, sort_keys=True))
        command = " ".join(redact(a) if "://" in a else a for a in sys.orig_argv)
        (folder / "command.txt").write_text(command + "\n")
        print(f"Log path: {self.save_path}")

    def _load_pretrained_agent(self, hyperparams: dict[str, Any], env: VecEnv) -> Any:
        """rl_zoo3's ``-i``, recording the steps the continued model had (``args.yml``'s ``trained_agent_timesteps``):
        rl_zoo3's ``learn`` counts the new run's steps from 0, and ``sb3-maxent plot`` continues the run's x axis from
        there."""
        model = super()._load_pretrained_agent(hyperparams, env)
        self.trained_agent_timesteps = int(model.num_timesteps)
        return model

    def create_log_folder(self) -> None:
        if not self.optimize_hyperparameters:  # trials keep no run folder of their own
            super().create_log_folder()

    @staticmethod
    def _preprocess_schedules(hyperparams: dict[str, Any]) -> dict[str, Any]:
        # convert_hyperparams has already turned schedule strings into callables
        return hyperparams

    def _maybe_normalize(self, env: VecEnv, eval_env: bool) -> VecEnv:
        """rl_zoo3's ``_maybe_normalize`` without its plain-pickle load of a file the config did not ask for."""
        from pathlib import Path

        from stable_baselines3.common.vec_env import VecNormalize

        from sb3_maxent.common.serialization import load_vec_normalize

        if not self.normalize:
            return env
        statistics = Path(self.trained_agent).parent / str(self.env_name) / "vecnormalize.pkl"
        if self.trained_agent and statistics.is_file():
            print(f"Loading saved VecNormalize stats from {statistics}")
            env = load_vec_normalize(statistics, env)
            if eval_env:
                env.training = False
                env.norm_reward = False
            return env
        local_normalize_kwargs = dict(self.normalize_kwargs)
        if eval_env:
            local_normalize_kwargs.update(norm_reward=False, training=False)
        return VecNormalize(env, **local_normalize_kwargs)

    def _create_pruner(self, pruner_method: str) -> optuna.pruners.BasePruner:
        """rl_zoo3's pruner, but the median pruner never prunes on an evaluation made before learning starts.

        rl_zoo3 lets it prune from evaluation ``n_evaluations // 3`` on, whatever ``learning_starts`` is: with 5
        evaluations of 50k steps and ``learning_starts`` 10k, the first evaluation is of the random policy, and
        trials were pruned on that noise (docs/guide/zoo.md). See :func:`pruning_warmup`.
        """
        if pruner_method != "median":
            return super()._create_pruner(pruner_method)
        learning_starts = int(self._hyperparams.get("learning_starts", 0))
        warmup = pruning_warmup(self.n_evaluations, self.n_timesteps, self.n_envs, learning_starts)
        return optuna.pruners.MedianPruner(n_startup_trials=self.n_startup_trials, n_warmup_steps=warmup)

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        # trials write no monitor files (they would fill a run folder per worker)
        no_log = no_log or self.optimize_hyperparameters
        env = super().create_envs(n_envs, eval_env=eval_env, no_log=no_log)
        return VecCheckFinite(env, env_id=self.env_name.gym_id) if self.check_finite else env

    def objective(self, trial: optuna.Trial) -> float:
        from rl_zoo3 import hyperparams_opt

        # a sampled policy_kwargs (net_arch) is merged into the entry's instead of replacing it
        sampler = hyperparams_opt.HYPERPARAMS_SAMPLER[self.algo]
        base_policy_kwargs = self._hyperparams.get("policy_kwargs")

        def merged_sampler(*args: Any) -> dict[str, Any]:
            sampled = with_base_policy_kwargs(base_policy_kwargs, sampler(*args))
            if "learning_starts" in sampled:  # a search space that samples it: the trial's own budget, warned of
                warning = learning_starts_warning(int(self.n_timesteps), int(sampled["learning_starts"]))
                if warning is not None:
                    trial.set_user_attr("budget_warning", warning)
                    print(f"sb3-maxent tune: warning: trial {trial.number}: {warning}", file=sys.stderr)
            return sampled

        hyperparams_opt.HYPERPARAMS_SAMPLER[self.algo] = merged_sampler
        try:
            value = super().objective(trial)
        except optuna.TrialPruned as pruned:
            cause = pruned.__cause__
            if cause is not None:
                # rl_zoo3 prunes a trial whose training raised ValueError or AssertionError (NaN in the losses,
                # a non-finite action): that trial diverged, and it fails with the reason instead
                reason = f"diverged: {type(cause).__name__}: {cause}"
                trial.set_user_attr("fail_reason", reason[:1000])
                raise TrialDivergedError(reason) from cause
            trial.set_user_attr("fail_reason", "pruned: pruned by the pruner")
            raise
        except Exception as error:
            trial.set_user_attr("fail_reason", f"{type(error).__name__}: {error}"[:1000])
            raise
        finally:
            hyperparams_opt.HYPERPARAMS_SAMPLER[self.algo] = sampler
        if not math.isfinite(value):
            trial.set_user_attr("fail_reason", f"diverged: the evaluation return was {value}")
            raise NonFiniteObjectiveError(f"trial {trial.number}: the evaluation return was {value}")
        return value
