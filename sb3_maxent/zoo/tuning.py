"""Hyperparameter tuning with optuna, from one process on SQLite to many machines on one PostgreSQL study.

    sb3-maxent tune --algo sacd --env CartPole-v1 --n-trials 20 -n 20000            # SQLite in logs/
    sb3-maxent tune --algo sacd --env CartPole-v1 --n-trials 20 --n-jobs 4          # 4 worker processes
    sb3-maxent tune ... --storage postgresql://user@db-host/optuna --study-name sacd-cartpole   # any machine
    sb3-maxent export --algo sacd --env CartPole-v1 --storage ... --study-name ... -o tuned.yml

- **Storage.** ``--storage`` is an SQLAlchemy URL (``sqlite:///...``, ``postgresql://...``,
  ``mysql+pymysql://...``); without it, ``sqlite:///<log folder>/<algo>/optuna.db``. A password can be
  left out of the URL and given in the ``SB3_MAXENT_STORAGE_PASSWORD`` environment variable; the
  package never writes it to a file or to the study (URLs are printed and stored with ``***``).
- **Workers.** ``--n-jobs N`` starts N worker *processes* (not threads) on the study; more workers on
  other machines join with the same ``--storage`` and ``--study-name``. Re-running a command resumes
  the study.
- **Budget.** ``--n-trials`` trials per worker, as in rl_zoo3; ``--max-total-trials B`` stops every
  worker once B trials of the study are complete, pruned, running or failed by diverging (a trial started
  beyond B by a race between workers fails at once with the reason ``budget reached``).
- **Dead workers.** Heartbeats are on (``--heartbeat-interval``, ``--grace-period``): a trial whose
  worker stopped beating (killed, machine lost) is marked failed by the next worker and retried once
  with the same parameters.
- **Fixed parameters.** ``--fix-params entropy:shannon replay:ere`` holds raw search-space parameters
  (the names of ``sb3_maxent.zoo.samplers``) fixed, through optuna's ``PartialFixedSampler``; they are
  stored with each trial, so exports stay complete.
- **Sampling.** ``--seed S`` seeds the sampler of local worker i with S + i (reproducible on one
  machine); without it each process seeds from fresh entropy, so workers started with the same
  command on many machines never draw the same parameters.
- **Bad trials.** A trial that raises, or whose evaluation return is NaN or infinite, fails with the
  reason in its ``fail_reason`` user attribute, and the study goes on; failed trials are never the best.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import time
import warnings
from pathlib import Path
from typing import Any

import optuna
import yaml
from optuna.storages import RDBStorage
from optuna.trial import TrialState

from sb3_maxent.zoo.storage import (  # noqa: F401 (part of this module's interface)
    PASSWORD_ENV,
    StorageUnreachableError,
    check_reachable,
    redact,
    storage_url,
)

LIVE_STATES = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.RUNNING)


@dataclasses.dataclass(frozen=True)
class TuneOptions:
    """The options of ``sb3-maxent tune`` (and ``train -optimize``), named as the command's flags but
    ``fixed_params`` (``--fix-params``); their defaults are the command's (``sb3_maxent.cli``), stated there only.
    Each worker process receives them, and the experiment manager has them as its ``args``."""

    algo: str
    env: str
    log_folder: str
    conf_file: str | None
    hyperparams: dict[str, Any]
    n_timesteps: int
    eval_episodes: int
    seed: int | None
    verbose: int
    check_finite: bool
    trusted: bool
    num_threads: int
    progress: bool
    storage: str | None
    study_name: str | None
    n_trials: int
    max_total_trials: int | None
    n_jobs: int
    sampler: str
    pruner: str
    n_startup_trials: int
    n_evaluations: int
    heartbeat_interval: int
    grace_period: int
    vec_env: str
    fixed_params: dict[str, Any]
    optimization_log_path: str | None
    env_kwargs: dict[str, Any]
    eval_env_kwargs: dict[str, Any]
    n_eval_envs: int

    @classmethod
    def from_args(cls, args: argparse.Namespace, **parsed: Any) -> TuneOptions:
        """The options of the parsed command line ``args``, each the flag's value unless ``parsed`` gives it (the
        ``KEY:VALUE`` lists read as mappings)."""
        values = {**vars(args), **parsed}
        return cls(**{field.name: values[field.name] for field in dataclasses.fields(cls)})


def counted_trials(study: optuna.Study) -> list[optuna.trial.FrozenTrial]:
    """The trials that count toward ``--max-total-trials``: complete, pruned, running, and failed by diverging
    (a diverged trial spent its budget; a crashed or budget-refused one did not)."""
    trials = study.get_trials(deepcopy=False)
    return [
        t
        for t in trials
        if t.state in LIVE_STATES
        or (t.state == TrialState.FAIL and str(t.user_attrs.get("fail_reason", "")).startswith("diverged"))
    ]


class BudgetReached(RuntimeError):
    """The study already has ``max_total_trials`` live trials."""


def _retrying(make: Any, attempts: int = 10) -> Any:
    """``make()``, retried: workers that start together race to create the schema and the study."""
    from sqlalchemy.exc import IntegrityError, OperationalError

    for attempt in range(attempts):
        try:
            return make()
        except (IntegrityError, OperationalError, optuna.exceptions.DuplicatedStudyError):
            if attempt == attempts - 1:
                raise
            time.sleep(0.5 + 0.5 * attempt)
    raise AssertionError("unreachable")


def make_storage(url: str, heartbeat_interval: int, grace_period: int) -> RDBStorage:
    """An RDB storage with heartbeats and one retry of trials whose worker died."""
    return _retrying(lambda: _make_storage(url, heartbeat_interval, grace_period))


def _make_storage(url: str, heartbeat_interval: int, grace_period: int) -> RDBStorage:
    engine_kwargs = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {"pool_pre_ping": True}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if hasattr(optuna.storages, "RetryHeartbeatStaleTrialCallback"):  # optuna >= 4.9
            retry = {"heartbeat_stale_trial_callback": optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=1)}
        else:
            retry = {"failed_trial_callback": optuna.storages.RetryFailedTrialCallback(max_retry=1)}
        return RDBStorage(
            url,
            engine_kwargs=engine_kwargs,
            heartbeat_interval=heartbeat_interval,
            grace_period=grace_period,
            **retry,
        )


STALE_REASON = "its worker stopped sending heartbeats (killed or lost)"


def _options_manager(options: TuneOptions, url: str, worker: int) -> Any:
    from sb3_maxent.zoo.exp_manager import MaxEntExperimentManager

    manager = MaxEntExperimentManager(
        dataclasses.replace(options, storage=redact(url)),
        options.algo,
        options.env,
        options.log_folder,
        config=options.conf_file,
        check_finite=options.check_finite,
        trusted=options.trusted,
        n_timesteps=options.n_timesteps,
        eval_freq=-1,
        n_eval_episodes=options.eval_episodes,
        n_eval_envs=options.n_eval_envs,
        env_kwargs=options.env_kwargs or None,
        eval_env_kwargs=options.eval_env_kwargs or None,
        optimization_log_path=options.optimization_log_path,
        hyperparams=options.hyperparams,
        optimize_hyperparameters=True,
        storage=url,
        study_name=options.study_name,
        n_trials=options.n_trials,
        sampler=options.sampler,
        pruner=options.pruner,
        n_startup_trials=options.n_startup_trials,
        n_evaluations=options.n_evaluations,
        # the sampler's seed: workers must not draw the same parameters, so each local worker gets its own
        # seed, and without --seed every process draws from fresh entropy (many machines, same command)
        seed=None if options.seed is None else options.seed + worker,
        verbose=options.verbose,
        vec_env_type=options.vec_env,
        device="cpu",
    )
    manager.setup_experiment()
    # every trial evaluates on this env: a bad --eval-env-kwargs fails here, once, not in each trial
    manager.create_envs(manager.n_eval_envs, eval_env=True, no_log=True).close()
    return manager


def _sampler(manager: Any, options: TuneOptions) -> optuna.samplers.BaseSampler:
    """rl_zoo3's sampler, with ``--fix-params`` held fixed (optuna's ``PartialFixedSampler``)."""
    sampler = manager._create_sampler(manager.sampler)
    fixed = options.fixed_params
    if fixed:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            sampler = optuna.samplers.PartialFixedSampler(fixed, sampler)
    return sampler


def create_study(options: TuneOptions, url: str, manager: Any) -> optuna.Study:
    """Create (or load, when it exists) the study, recording the tuned config entry (``manager``'s) and the
    command."""
    storage = make_storage(url, options.heartbeat_interval, options.grace_period)
    study = _retrying(
        lambda: optuna.create_study(
            storage=storage,
            study_name=options.study_name,
            sampler=_sampler(manager, options),
            pruner=manager._create_pruner(manager.pruner),
            direction="maximize",
            load_if_exists=True,
        )
    )
    if "base_hyperparams" not in study.user_attrs:
        base = {**manager.saved_hyperparams, "n_timesteps": int(manager.n_timesteps)}
        study.set_user_attr("base_hyperparams", json.dumps(base))
        study.set_user_attr("algo", options.algo)
        study.set_user_attr("env_id", options.env)
        study.set_user_attr("storage", redact(url))
    return study


def run_worker(options: TuneOptions, worker: int = 0, manager: Any = None) -> int:
    """One worker: ``n_trials`` trials (fewer if the study's budget is reached). Returns trials run.

    :param manager: the worker's experiment manager, when the caller has already built it
    """
    import torch as th

    th.set_num_threads(options.num_threads)
    url = storage_url(options.storage, options.log_folder, options.algo)
    manager = manager or _options_manager(options, url, worker)
    storage = make_storage(url, options.heartbeat_interval, options.grace_period)
    study = optuna.load_study(
        study_name=options.study_name,
        storage=storage,
        sampler=_sampler(manager, options),
        pruner=manager._create_pruner(manager.pruner),
    )
    max_total = options.max_total_trials

    def objective(trial: optuna.Trial) -> float:
        retried = study._storage.get_trial(trial._trial_id).system_attrs.get("failed_trial")
        if retried is not None:
            # optuna does not let a finished trial be updated: the reason goes on its retry
            trial.set_user_attr("retry_of", retried)
            trial.set_user_attr("retry_reason", f"trial {retried} failed: {STALE_REASON}")
        if max_total is not None:
            earlier = [t for t in counted_trials(study) if t.number < trial.number]
            if len(earlier) >= max_total:
                trial.set_user_attr("fail_reason", f"budget reached: {max_total} trials already live")
                raise BudgetReached(f"the study already has {max_total} trials")
        return manager.objective(trial)

    ran = 0
    progress = _progress(options, manager.n_trials, worker)
    for _ in range(manager.n_trials):
        if max_total is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                optuna.storages.fail_stale_trials(study)  # a dead worker's trial must not hold the budget
            if len(counted_trials(study)) >= max_total:
                break
        study.optimize(objective, n_trials=1, catch=(Exception,), gc_after_trial=True)
        ran += 1
        if progress is not None:
            progress.update(1)
    if progress is not None:
        progress.close()
    return ran


def _progress(options: TuneOptions, total: int, worker: int) -> Any:
    if not options.progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=f"worker {worker} trials", position=worker)


def tune(options: TuneOptions) -> optuna.Study:
    """Create or resume the study, run ``n_jobs`` worker processes on it, print and write the report."""
    url = storage_url(options.storage, options.log_folder, options.algo)
    options = dataclasses.replace(options, study_name=options.study_name or f"{options.algo}-{options.env}")
    check_reachable(url)
    from sb3_maxent.zoo.hyperparams import ConfigError

    try:
        manager = _options_manager(options, url, worker=0)
    except (TypeError, ValueError) as error:  # the env or the entry refused by what it reaches (env kwargs...)
        if isinstance(error, ConfigError):
            raise
        raise ConfigError(f"bad hyperparameter or env kwargs for {options.algo}: {error}") from None
    check_budget(manager)
    print(f"Study {options.study_name!r} on {redact(url)}")
    study = create_study(options, url, manager)
    if options.n_jobs <= 1:
        run_worker(options, 0, manager)
    else:
        context = multiprocessing.get_context("spawn")
        workers = [context.Process(target=run_worker, args=(options, i)) for i in range(options.n_jobs)]
        for process in workers:
            process.start()
        for process in workers:
            process.join()
    study = optuna.load_study(study_name=options.study_name, storage=url)
    report = Path(options.log_folder, options.algo, f"report_{options.env}_{int(time.time())}.csv")
    report.parent.mkdir(parents=True, exist_ok=True)
    study.trials_dataframe().to_csv(report)
    print(summary(study))
    print(f"Report: {report}")
    return study


def check_budget(manager: Any) -> None:
    """Refuse a trial budget (``-n``) at or below the trials' ``learning_starts`` (that of ``--hyperparams``, else
    of the entry, else the algorithm's default), before the study is created; warn, one line each on stderr, of a
    budget that leaves little to learn or evaluations before learning starts
    (:func:`~sb3_maxent.zoo.exp_manager.tuning_budget_warnings`)."""
    import sys

    from sb3_maxent.zoo.exp_manager import check_tuning_budget, default_learning_starts, tuning_budget_warnings
    from sb3_maxent.zoo.registry import algo_class

    cls = algo_class(manager.algo)
    if "learning_starts" in (manager.custom_hyperparams or {}):
        source = "--hyperparams"
    elif "learning_starts" in manager._hyperparams:
        source = f"the entry for {manager.env_name.gym_id} in {manager.config}"
    else:
        source = f"{cls.__name__}'s default"
    learning_starts = int(manager._hyperparams.get("learning_starts", default_learning_starts(cls)))
    n_timesteps = int(manager.n_timesteps)
    check_tuning_budget(n_timesteps, learning_starts, source)
    for warning in tuning_budget_warnings(n_timesteps, learning_starts, int(manager.n_evaluations), manager.n_envs):
        print(f"sb3-maxent tune: warning: {warning}", file=sys.stderr)


def summary(study: optuna.Study) -> str:
    states = [trial.state.name for trial in study.trials]
    counts = ", ".join(f"{state.lower()}: {states.count(state)}" for state in sorted(set(states)))
    lines = [f"Trials: {len(states)} ({counts})"]
    complete = [t for t in study.trials if t.state == TrialState.COMPLETE]
    if complete:
        best = study.best_trial
        lines.append(f"Best trial #{best.number}: {best.value:.2f} with {best.params}")
    else:
        lines.append("No trial completed.")
    return "\n".join(lines)


def trial_entry(study: optuna.Study, trial: optuna.trial.FrozenTrial) -> dict[str, Any]:
    """The zoo_configs entry a trial trained: the study's base entry updated with the converted parameters."""
    from sb3_maxent.zoo.hyperparams import ConfigError, is_data, literal_text, parse_literal, to_plain
    from sb3_maxent.zoo.samplers import CONVERTERS, with_base_policy_kwargs

    algo = study.user_attrs.get("algo")
    if not isinstance(algo, str) or algo not in CONVERTERS:
        known = ", ".join(sorted(CONVERTERS))
        raise ConfigError(f"study {study.study_name!r} records algo {algo!r}, not one of {known}")
    try:
        base = json.loads(study.user_attrs.get("base_hyperparams", "{}"))
    except (TypeError, ValueError) as error:
        raise ConfigError(f"study {study.study_name!r}: its base_hyperparams are not JSON ({error})") from None
    if not isinstance(base, dict) or not is_data(base):
        raise ConfigError(f"study {study.study_name!r}: its base_hyperparams are not a mapping of data")
    validate_entry(algo, base)  # the study's own entry first: a code string there is refused, not merged away
    base_policy_kwargs = base.get("policy_kwargs")
    if isinstance(base_policy_kwargs, str):
        base_policy_kwargs = parse_literal(base_policy_kwargs)
    try:
        converted = CONVERTERS[algo](trial.params)
    except (KeyError, TypeError, ValueError) as error:
        raise ConfigError(
            f"trial #{trial.number} of {study.study_name!r} lacks a parameter of {algo} ({error})"
        ) from None
    entry = {**base, **with_base_policy_kwargs(base_policy_kwargs, converted)}
    if not is_data(entry.get("policy_kwargs")):  # it holds names such as nn.ReLU: written back as text
        entry["policy_kwargs"] = literal_text(entry["policy_kwargs"])
    entry = to_plain(entry)
    env_id = study.user_attrs.get("env_id")
    validate_entry(algo, entry, env_id if isinstance(env_id, str) else None)
    return entry


def validate_entry(algo: str, entry: dict[str, Any], env_id: str | None = None) -> None:
    """Read ``entry`` as ``sb3-maxent train`` will (:func:`~sb3_maxent.zoo.hyperparams.check_entry`: keys of the
    algorithm, ``n_timesteps``, values as data and in range, the keys rl_zoo3 evaluates or imports checked), and
    its replay buffer against this machine's memory: an export never writes what training from it would refuse
    or run.

    :param env_id: with a registered env id, the buffer is sized with that env's spaces when the entry wraps
        nothing (else with a lower bound); the id is looked up, never imported
    """
    from sb3_maxent.zoo.hyperparams import check_buffer_memory, check_entry
    from sb3_maxent.zoo.registry import algo_class

    converted = check_entry(algo_class(algo), entry, source=f"the entry for {env_id or 'the env'}")
    n_envs = converted.get("n_envs", 1)
    observation_space = action_space = None
    wrapped = any(converted.get(key) for key in ("env_wrapper", "vec_env_wrapper", "frame_stack", "env_kwargs"))
    if env_id is not None and not wrapped:
        import gymnasium as gym

        if env_id in gym.registry:  # a value from a file: never `module:Env`, which would import the module
            try:
                env = gym.make(env_id)
            except Exception:  # noqa: S110 (the env cannot be made here: the lower bound is checked)
                pass
            else:
                observation_space, action_space = env.observation_space, env.action_space
                env.close()
    check_buffer_memory(algo_class(algo), converted, observation_space, action_space, n_envs)


def export(study: optuna.Study, top: int = 1) -> list[str]:
    """The best ``top`` complete trials with a finite value, each as a ``zoo_configs``-style YAML file's text, best
    first. A trial whose value is NaN or infinite is never exported; each entry is checked as ``train`` checks it
    (:func:`validate_entry`).

    :raises ValueError: ``top`` < 1, or no complete trial with a finite value
    """
    import math

    if not (isinstance(top, int) and top >= 1):
        raise ValueError(f"--top must be an integer >= 1, got {top!r}")
    complete = [t for t in study.trials if t.state == TrialState.COMPLETE and t.value is not None]
    finite = [t for t in complete if math.isfinite(t.value)]
    if not finite:
        skipped = f" ({len(complete)} with a NaN or infinite value skipped)" if complete else ""
        raise ValueError(f"study {study.study_name!r} has no complete trial with a finite value to export{skipped}")
    finite.sort(key=lambda t: t.value, reverse=True)
    env_id = study.user_attrs.get("env_id")
    if not isinstance(env_id, str) or not env_id:
        raise ValueError(f"study {study.study_name!r} records no env id (env_id {env_id!r})")
    documents = []
    for trial in finite[:top]:
        entry = trial_entry(study, trial)
        header = (
            f"# tuned: optuna study {study.study_name!r}, trial #{trial.number}, mean evaluation return "
            f"{trial.value:.2f} after {entry.get('n_timesteps')} steps (sb3-maxent export)\n"
        )
        documents.append(header + yaml.safe_dump({env_id: entry}, sort_keys=True, default_flow_style=None))
    return documents
