"""The ``sb3-maxent`` command.

    sb3-maxent train --algo sacd --env CartPole-v1 -P

``train`` uses rl-baselines3-zoo's flag names: it reads ``zoo_configs/<algo>.yml`` (or
``--conf-file``), trains with a progress bar when ``-P`` is given, saves the model to
``<log folder>/<algo>/<env>_<n>/<env>.zip`` as the zoo does, and prints the return of
``--eval-episodes`` deterministic evaluation episodes.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import shutil
import sys
import tempfile
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from sb3_maxent.common.serialization import ModelLoadError
from sb3_maxent.zoo.checks import NonFiniteValueError
from sb3_maxent.zoo.hyperparams import (
    ConfigError,
    is_data,
    parse_literal,
)
from sb3_maxent.zoo.registry import ALGO_CLASSES

#: Zoo keys (as in rl_zoo3's ALGOS) of the package's algorithms.
ALGOS: dict[str, str] = {key: f"sb3_maxent.{name}" for key, name in ALGO_CLASSES.items()}


class UsageError(Exception):
    """Bad command-line input: reported on one line, exit status 2."""


def _algo_class(name: str) -> Any:
    import sb3_maxent

    if name not in ALGOS:
        raise UsageError(f"unknown --algo {name!r}; choose from {', '.join(sorted(ALGOS))}")
    return getattr(sb3_maxent, ALGOS[name].rsplit(".", 1)[1])


def _key_values(pairs: list[str]) -> dict[str, Any]:
    """``--hyperparams learning_rate:1e-3 policy_kwargs:"dict(net_arch=[32])"`` read as data."""
    values: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition(":")
        if not sep or not key:
            raise UsageError(f"--hyperparams {pair!r}: write key:value, e.g. learning_rate:0.001")
        try:
            value = parse_literal(text)
        except ConfigError:
            value = text  # a bare word such as auto or lin_0.5_0.005
        # names such as nn.ReLU stay text: hyperparameters are saved (config.yml, the study) as data and
        # converted when the model is built
        values[key] = value if is_data(value) else text
    return values


def key_values(pairs: list[str]) -> dict[str, Any]:
    """``KEY:VALUE`` pairs read as ``--hyperparams`` reads them, for scripts beside the CLI (the benchmarks)."""
    return _key_values(pairs)


def train(args: argparse.Namespace) -> int:
    """rl_zoo3's training loop (``MaxEntExperimentManager``): zoo layout, evaluation and checkpoint callbacks,
    wrappers and frame stacking from the config, VecNormalize statistics; then a final evaluation."""
    from stable_baselines3.common.evaluation import evaluate_policy

    from sb3_maxent.zoo.exp_manager import MaxEntExperimentManager

    _algo_class(args.algo)
    _check_timesteps(args.n_timesteps)
    _set_threads(args.num_threads)
    args.env = _check_env(args.env, args.gym_packages)
    if getattr(args, "optimize_hyperparameters", False):
        return tune(args)
    if args.trained_agent and not (args.trained_agent.endswith(".zip") and Path(args.trained_agent).is_file()):
        # rl_zoo3 trains from scratch, silently, when -i names no .zip file
        raise UsageError(f"-i/--trained-agent {args.trained_agent!r}: no such model file (a .zip saved by train)")
    custom = _key_values(args.hyperparams)
    storage = _reachable_storage(args) if args.trial_id is not None else None
    if args.trial_id is not None and not args.study_name:
        raise UsageError("--trial-id needs --study-name (and --storage, unless the study is the local SQLite one)")
    seed = int(np.random.randint(2**31 - 1)) if args.seed is None else args.seed  # rl_zoo3 draws one too
    # args.yml holds the env kwargs and hyperparameters as mappings (None when not given), as rl_zoo3's does: its
    # enjoy and push_to_hub read args["env_kwargs"] as a mapping
    saved_args = {k: v for k, v in vars(args).items() if k != "func"}
    saved_args.update(
        env_kwargs=_key_values(args.env_kwargs) or None,
        eval_env_kwargs=_key_values(args.eval_env_kwargs) or None,
        hyperparams=custom or None,
    )
    manager = MaxEntExperimentManager(
        argparse.Namespace(**saved_args),
        args.algo,
        args.env,
        args.log_folder,
        config=args.conf_file,
        check_finite=args.check_finite,
        trusted=args.trusted,
        tensorboard_log=args.tensorboard_log or "",
        n_timesteps=args.n_timesteps,
        eval_freq=args.eval_freq,
        n_eval_episodes=max(args.eval_episodes, 1),
        save_freq=args.save_freq,
        hyperparams=custom,
        trained_agent=args.trained_agent,
        seed=seed,
        verbose=args.verbose,
        vec_env_type=args.vec_env,
        device=args.device,
        show_progress=args.progress,
        log_interval=args.log_interval,
        env_kwargs=_key_values(args.env_kwargs),
        eval_env_kwargs=_key_values(args.eval_env_kwargs),
        save_replay_buffer=args.save_replay_buffer,
        n_eval_envs=args.n_eval_envs,
        truncate_last_trajectory=args.truncate_last_trajectory,
        uuid_str=f"_{uuid.uuid4()}" if args.uuid else "",
        storage=storage,
        study_name=args.study_name,
        trial_id=args.trial_id,
    )
    run_folder = Path(manager.save_path)
    new_run = not run_folder.exists()
    try:
        try:
            model, _ = manager.setup_experiment()
        except (TypeError, ValueError) as error:
            if isinstance(error, (ConfigError, NonFiniteValueError, ModelLoadError)):
                raise
            raise UsageError(f"bad hyperparameter for {args.algo}: {error}") from None
        # the final evaluation's env, made before training so that a bad --eval-env-kwargs stops the command now
        eval_env = _final_eval_env(manager, args)
    except BaseException:
        if new_run:  # the run folder this command made (monitor files, config): nothing of the user's
            shutil.rmtree(run_folder, ignore_errors=True)
        raise
    print(f"Training {args.algo} on {args.env} for {manager.n_timesteps} steps; saving to {manager.save_path}")
    manager.learn(model)
    manager.save_trained_model(model)
    if args.eval_episodes > 0:
        from stable_baselines3.common.vec_env import sync_envs_normalization

        # evaluate on the true reward (the eval env does not normalize it) with the training statistics
        sync_envs_normalization(model.get_env(), eval_env)
        mean, std = evaluate_policy(model, eval_env, n_eval_episodes=args.eval_episodes, deterministic=True)
        print(f"Evaluation over {args.eval_episodes} deterministic episodes: mean return {mean:.1f} +/- {std:.1f}")
    print(f"Saved {Path(manager.save_path) / f'{args.env}.zip'}")
    return 0


def _final_eval_env(manager: Any, args: argparse.Namespace) -> Any:
    """The env of the final evaluation (None with ``--eval-episodes 0``, after checking that it can be made)."""
    import gymnasium as gym

    flag = "--eval-env-kwargs" if args.eval_env_kwargs else "--env-kwargs"
    try:
        env = manager.create_envs(1, eval_env=True, no_log=True)
    except (TypeError, ValueError, gym.error.Error) as error:
        if isinstance(error, ConfigError):
            raise
        raise UsageError(f"{flag}: the evaluation env of {args.env} cannot be made: {error}") from None
    if args.eval_episodes > 0:
        return env
    env.close()
    return None


def _check_timesteps(n_timesteps: int) -> None:
    """``-n``: steps >= 1, or rl_zoo3's -1 (the config's ``n_timesteps``)."""
    if n_timesteps != -1 and n_timesteps < 1:
        raise UsageError(f"-n/--n-timesteps must be an integer >= 1 (or -1: the config's), got {n_timesteps}")


def _set_threads(num_threads: int) -> None:
    if num_threads > 0:
        import torch as th

        th.set_num_threads(num_threads)


def _import_gym_packages(packages: list[str]) -> None:
    """``--gym-packages``: modules that register envs, named by the user on the command line (never from a file)."""
    import importlib

    for name in packages:
        try:
            importlib.import_module(name)
        except ImportError as error:
            raise UsageError(f"--gym-packages {name!r} cannot be imported: {error}") from None


def _check_env(env_id: str, gym_packages: list[str] | None = None) -> str:
    """The env id to use: ``--env`` after ``--gym-packages`` are imported; ``module:EnvId`` imports ``module``
    (named on the command line, as Gymnasium's ``make`` does) and gives ``EnvId``."""
    import gymnasium as gym

    from sb3_maxent.envs import register_env_package

    _import_gym_packages(list(gym_packages or []))
    if ":" in env_id:
        module, _, env_id = env_id.partition(":")
        _import_gym_packages([module])
    register_env_package(env_id)
    try:
        gym.spec(env_id)
    except gym.error.Error:
        raise UsageError(f"unknown --env {env_id!r}: not a registered Gymnasium id") from None
    return env_id


def tune(args: argparse.Namespace) -> int:
    from sb3_maxent.zoo import tuning

    _algo_class(args.algo)
    _check_timesteps(args.n_timesteps)
    if args.trained_agent:
        raise UsageError("tuning trains new models only: drop -i/--trained-agent")
    if args.trial_id is not None:
        raise UsageError("--trial-id is for train without -optimize (it trains one trial's parameters)")
    args.env = _check_env(args.env, args.gym_packages)
    _reachable_storage(args)
    options = tuning.TuneOptions.from_args(
        args,
        hyperparams=_key_values(args.hyperparams),
        fixed_params=_key_values(args.fix_params),
        env_kwargs=_key_values(args.env_kwargs),
        eval_env_kwargs=_key_values(args.eval_env_kwargs),
        num_threads=max(args.num_threads, 1),  # -1 (torch's default) is one thread per worker
    )
    # bad keys and values raise ConfigError when the study's entry is read: one line, exit 2
    tuning.tune(options)
    return 0


def _reachable_storage(args: argparse.Namespace) -> str:
    """The storage URL of ``--storage`` (or SQLite in the log folder), connected to once: exit 2 with one line
    when it is malformed or unreachable. The URL is never echoed with its password."""
    from sb3_maxent.zoo import tuning

    try:
        url = tuning.storage_url(args.storage, args.log_folder, args.algo)
        tuning.check_reachable(url)
    except tuning.StorageUnreachableError as error:
        raise UsageError(str(error)) from None
    except Exception as error:  # SQLAlchemy's URL parser: the URL itself is malformed (not echoed: secrets)
        raise UsageError(f"--storage is not a valid database URL ({type(error).__name__})") from None
    return url


def export(args: argparse.Namespace) -> int:
    import optuna

    from sb3_maxent.zoo import tuning

    out = Path(args.output)
    if args.top == 1 and out.is_dir():
        raise UsageError(f"-o {out} is a folder: name a file (or give --top N > 1 to write N files into it)")
    if args.top > 1 and out.exists() and not out.is_dir():
        raise UsageError(f"-o {out} is a file: with --top {args.top} it must be a folder")
    url = _reachable_storage(args)
    name = args.study_name or f"{args.algo}-{args.env}"
    if url.startswith("sqlite"):
        from sqlalchemy.engine import make_url

        database = make_url(url).database
        if database and database != ":memory:" and not Path(database).is_file():
            # optuna would create an empty database there
            raise UsageError(f"no study database {database}: run tune first, or pass --storage")
    try:
        study = optuna.load_study(study_name=name, storage=url)
    except KeyError:
        raise UsageError(f"no study {name!r} in {tuning.redact(url)}") from None
    try:
        texts = tuning.export(study, top=args.top)
    except ValueError as error:
        raise UsageError(str(error)) from None
    if args.top == 1:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(texts[0])
        print(f"Wrote {out}")
    else:
        out.mkdir(parents=True, exist_ok=True)
        for rank, text in enumerate(texts, start=1):
            path = out / f"{args.algo}_{args.env}_rank{rank}.yml"
            path.write_text(text)
            print(f"Wrote {path}")
    return 0


def _load(args: argparse.Namespace, render_mode: str | None) -> tuple[Any, Any, Any]:
    from sb3_maxent.zoo.agents import AgentNotFoundError, checkpoint_file, find_run, load_agent

    _algo_class(args.algo)
    args.env = _check_env(args.env, args.gym_packages)
    env_kwargs = _key_values(args.env_kwargs) if args.env_kwargs else None
    if args.pretrained:
        from sb3_maxent import pretrained

        try:
            env = pretrained.load_env(
                args.algo, args.env, seed=args.seed, render_mode=render_mode, env_kwargs=env_kwargs
            )
            return pretrained.agent_folder(args.algo, args.env), pretrained.load(args.algo, args.env, env=env), env
        except KeyError as error:
            raise UsageError(str(error.args[0])) from None
    try:
        run = find_run(args.log_folder, args.algo, args.env, args.exp_id)
        model_file = checkpoint_file(run, args.load_checkpoint, args.load_last_checkpoint)
        # the env the run trained on: its config's wrappers and statistics, its env kwargs (args.yml), --env-kwargs
        model, env = load_agent(
            run,
            args.algo,
            args.env,
            args.load_best,
            render_mode,
            args.seed,
            args.trusted,
            model_file=model_file,
            env_kwargs=env_kwargs,
            log_folder=args.log_folder,
        )
    except AgentNotFoundError as error:
        raise UsageError(str(error)) from None
    return run, model, env


def enjoy(args: argparse.Namespace) -> int:
    from sb3_maxent.zoo.agents import run_episodes

    run, model, env = _load(args, None if args.no_render else "human")
    returns = run_episodes(model, env, args.n_timesteps, deterministic=not args.stochastic, render=not args.no_render)
    env.close()
    print(f"{args.algo} on {args.env} from {run}: {len(returns)} episodes in {args.n_timesteps} steps")
    if returns:
        print(f"Mean return {np.mean(returns):.1f} +/- {np.std(returns):.1f} (episode returns: {returns})")
    return 0


def record_video(args: argparse.Namespace) -> int:
    from sb3_maxent.zoo.agents import record_video as record

    run, model, env = _load(args, "rgb_array")
    folder = Path(args.output_folder or run / "videos")
    video = record(model, env, folder, args.n_timesteps, f"{args.algo}-{args.env}", deterministic=not args.stochastic)
    print(f"Wrote {video}")
    return 0


def package(args: argparse.Namespace) -> int:
    """rl_zoo3's ``push_to_hub`` without the upload: a run of ``-f``/``--exp-id`` (or, with ``--pretrained``, a
    shipped agent) evaluated with the safe loader, recorded, and written in the hub layout
    (:mod:`sb3_maxent.pretrained.hub`)."""
    from stable_baselines3.common.evaluation import evaluate_policy

    from sb3_maxent.pretrained import hub
    from sb3_maxent.zoo.agents import AgentNotFoundError, read_args, read_config_entry

    out = Path(args.output)
    name = hub.model_name(args.algo, args.env)
    _check_no_symlinks(out, [f"{name}.zip", name, *hub.HUB_FILES])
    _algo_class(args.algo)
    args.env = _check_env(args.env, args.gym_packages)
    try:
        source = _package_source(args)
    except AgentNotFoundError as error:
        raise UsageError(str(error)) from None
    deterministic = not args.stochastic
    env = source["settings"].make_env(seed=source["seed"], trusted=args.trusted)
    model = source["load"](env)
    mean, std = evaluate_policy(model, env, n_eval_episodes=source["episodes"], deterministic=deterministic)
    env.close()
    results = {
        "mean_reward": float(mean),
        "std_reward": float(std),
        "is_deterministic": deterministic,
        "n_eval_episodes": source["episodes"],
        "eval_datetime": datetime.datetime.now().isoformat(),
        "eval_seed": source["seed"],
    }
    print(f"Evaluation over {source['episodes']} episodes: mean return {mean:.2f} +/- {std:.2f}")
    params = source["params"]
    entry = read_config_entry(params / "config.yml", args.env) if (params / "config.yml").is_file() else {}
    saved_args = read_args(params / "args.yml") if (params / "args.yml").is_file() else None
    command = (params / "command.txt").read_text() if (params / "command.txt").is_file() else source["command"]
    card = hub.model_card(
        args.algo,
        type(model).__name__,
        args.env,
        results,
        entry,
        source["settings"].env_kwargs,
        command=command,
        shipped=args.pretrained,
    )
    with tempfile.TemporaryDirectory() as scratch:
        video = None if args.no_video else _replay(model, source, args, Path(scratch), deterministic)
        try:
            out = hub.package(
                out,
                args.algo,
                args.env,
                source["model"],
                results=results,
                card=card,
                config={args.env: entry},
                env_kwargs=source["settings"].env_kwargs,
                args=saved_args,
                statistics=source["settings"].statistics,
                video=video,
                metrics=source["metrics"],
            )
        except hub.HubWriteError as error:
            raise UsageError(f"-o {args.output}: {error}") from None
    print(f"Wrote the hub folder {out} (upload it with huggingface_hub; not done here)")
    return 0


def _package_source(args: argparse.Namespace) -> dict[str, Any]:
    """What ``package`` writes from: the model file, its env settings, the folder of its config, how to load it
    (the safe loader; a shipped agent's checksum first), the seed and episodes of the evaluation, the metrics."""
    from sb3_maxent.zoo.agents import AgentEnvSettings, checkpoint_file, find_run, run_env_settings
    from sb3_maxent.zoo.registry import algo_class

    env_kwargs = _key_values(args.env_kwargs) if args.env_kwargs else None
    if args.pretrained:
        from sb3_maxent import pretrained

        try:
            info = pretrained.entry(args.algo, args.env)
        except KeyError as error:
            raise UsageError(str(error.args[0])) from None
        folder = pretrained.agent_folder(args.algo, args.env)
        statistics = folder / "vecnormalize.pkl"
        settings = AgentEnvSettings(
            args.env, env_kwargs=env_kwargs or {}, statistics=statistics if statistics.is_file() else None
        )
        return {
            "model": folder / info["model"],
            "settings": settings,
            "params": folder,
            "load": lambda env: pretrained.load(args.algo, args.env, env=env),
            "seed": info["eval_seed"] if args.seed is None else args.seed,
            "episodes": args.eval_episodes or info["eval_episodes"],
            "command": info["command"],
            "metrics": [],
        }
    try:
        run = find_run(args.log_folder, args.algo, args.env, args.exp_id)
    except FileNotFoundError as error:
        shipped = ""
        try:
            from sb3_maxent import pretrained

            pretrained.entry(args.algo, args.env)
            shipped = "; or pass --pretrained for the agent shipped with the package"
        except KeyError:
            pass
        raise UsageError(f"{error}{shipped}") from None
    model_path = checkpoint_file(run, args.load_checkpoint, args.load_last_checkpoint)
    model_path = model_path or run / ("best_model.zip" if args.load_best else f"{args.env}.zip")
    if not model_path.is_file():
        raise UsageError(f"no model file {model_path}" + ("" if args.load_best else " (try --load-best)"))
    settings = run_env_settings(
        run / args.env,
        args.env,
        env_kwargs,
        log_folder=args.log_folder,
        trusted=args.trusted,
        statistics_folders=(run,),
    )
    metrics = [p for p in [run / "evaluations.npz"] if p.is_file()] + sorted(run.glob("*.csv"))
    return {
        "model": model_path,
        "settings": settings,
        "params": run / args.env,
        "load": lambda env: algo_class(args.algo).load(model_path, env=env, trusted=args.trusted),
        "seed": 0 if args.seed is None else args.seed,
        "episodes": args.eval_episodes or 10,
        "command": None,
        "metrics": metrics,
    }


def _replay(model: Any, source: dict[str, Any], args: argparse.Namespace, scratch: Path, deterministic: bool) -> Any:
    """``replay.mp4`` of ``-n`` steps, by ``record-video``'s path; None, with one line on stderr, where a video
    cannot be made here (moviepy or ffmpeg missing, an env that cannot render)."""
    from sb3_maxent.zoo.agents import record_video

    try:
        env = source["settings"].make_env(seed=source["seed"], render_mode="rgb_array", trusted=args.trusted)
        try:
            return record_video(model, env, scratch, args.n_timesteps, "replay", deterministic=deterministic)
        finally:
            env.close()
    except Exception as error:  # an optional file: huggingface_sb3 goes on without it too
        reason = " ".join(f"{type(error).__name__}: {error}".split())[:300]
        print(
            f"sb3-maxent package: warning: no replay.mp4 ({reason}); install moviepy (with its ffmpeg) to record one; "
            "the other files are written",
            file=sys.stderr,
        )
        return None


def _check_no_symlinks(out: Path, names: list[str]) -> None:
    """``-o`` of ``package``: never write through a link, which could point at any file of the user's."""
    if out.is_symlink():
        raise UsageError(f"-o {out} is a symbolic link: name a real folder")
    if out.exists() and not out.is_dir():
        raise UsageError(f"-o {out} is a file, not a folder")
    for name in names:
        if (out / name).is_symlink():
            raise UsageError(f"-o {out}: {name} there is a symbolic link; remove it, or name another folder")


def plot(args: argparse.Namespace) -> int:
    from sb3_maxent.zoo.agents import AgentNotFoundError, plot_runs

    try:
        out = plot_runs(args.log_folder, args.algo, args.env, args.output, window=args.window)
    except AgentNotFoundError as error:
        raise UsageError(str(error)) from None
    print(f"Wrote {out}")
    return 0


def gridworld(args: argparse.Namespace) -> int:
    from sb3_maxent.tabular.demo import TEMPERATURE_EXPERIMENTS, draw, summary_table, train_agent

    common = dict(size=args.size, gamma=args.gamma, learning_rate=args.learning_rate, epsilon=args.epsilon)
    try:
        if args.experiment == "temperatures":
            runs = [
                train_agent("soft", episodes, args.seed, temperature=temperature, label=label, **common)
                for label, temperature, episodes in TEMPERATURE_EXPERIMENTS
            ]
        else:
            names = [name.strip() for name in args.agents.split(",") if name.strip()]
            runs = [
                train_agent(name, args.episodes, args.seed, temperature=args.temperature, **common) for name in names
            ]
    except (TypeError, ValueError) as error:
        raise UsageError(str(error)) from None
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    draw(runs, args.out)
    print(summary_table(runs))
    print(f"Wrote {args.out}")
    return 0


def _add_train_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--algo", required=True, help=f"algorithm ({', '.join(sorted(ALGOS))})")
    p.add_argument("--env", required=True, help="Gymnasium environment id")
    p.add_argument("-n", "--n-timesteps", type=int, default=-1, help="overrides n_timesteps of the config")
    p.add_argument("-f", "--log-folder", default="logs", help="where to save the model")
    p.add_argument("-conf", "--conf-file", default=None, help="YAML file instead of zoo_configs/<algo>.yml")
    p.add_argument(
        "-params", "--hyperparams", nargs="+", default=[], metavar="KEY:VALUE", help="override hyperparameters"
    )
    p.add_argument(
        "--env-kwargs", nargs="+", default=[], metavar="KEY:VALUE", help="keyword arguments of the env (as data)"
    )
    p.add_argument(
        "--eval-env-kwargs", nargs="+", default=[], metavar="KEY:VALUE", help="keyword arguments of the eval env"
    )
    p.add_argument(
        "--gym-packages", nargs="+", default=[], metavar="MODULE", help="modules to import that register envs"
    )
    p.add_argument("--n-eval-envs", type=int, default=1, help="environments for the evaluations")
    p.add_argument("--save-replay-buffer", action="store_true", help="save the replay buffer beside the model")
    p.add_argument(
        "--truncate-last-trajectory",
        type=_boolean,
        default=True,
        metavar="true|false",
        help="with -i and a saved HER buffer: truncate its last, unfinished trajectory (rl_zoo3's default)",
    )
    p.add_argument("-uuid", "--uuid", action="store_true", help="give the run folder a unique id")
    p.add_argument("--seed", type=int, default=None, help="random seed")
    p.add_argument("--eval-episodes", type=int, default=10, help="deterministic episodes to evaluate at the end")
    p.add_argument("--eval-freq", type=int, default=25_000, help="evaluate every n steps during training (-1: never)")
    p.add_argument("--save-freq", type=int, default=-1, help="save a checkpoint every n steps (-1: never)")
    p.add_argument("-i", "--trained-agent", default="", help="continue training this model zip")
    p.add_argument("--device", default="auto", help="torch device: auto, cpu, cuda")
    p.add_argument("--log-interval", type=int, default=-1, help="episodes between logs (-1: the algorithm's default)")
    p.add_argument("-tb", "--tensorboard-log", default=None, help="TensorBoard log folder")
    p.add_argument("-P", "--progress", action="store_true", help="show a progress bar")
    p.add_argument(
        "--verbose",
        type=int,
        default=1,
        help="verbosity: 1 (the zoo's default) prints SB3's logs and the hyperparameters",
    )
    p.add_argument(
        "--num-threads",
        type=int,
        default=1,
        help="torch threads (-1: torch's default); 1 by default: small networks on a few cores train faster on one",
    )
    p.add_argument(
        "--no-check-finite",
        dest="check_finite",
        action="store_false",
        help="do not check observations, rewards and actions for NaN/inf at every step (a little faster)",
    )
    p.add_argument(
        "--trusted",
        action="store_true",
        help="allow paths outside the log folder in the config's env_wrapper/callback kwargs (a config of your own)",
    )


def _add_tuning_flags(p: argparse.ArgumentParser) -> None:
    """rl_zoo3's tuning flags, plus the heartbeat settings."""
    p.add_argument(
        "-optimize", "--optimize-hyperparameters", action="store_true", help="tune instead of train (as the zoo)"
    )
    p.add_argument("--storage", default=None, help="optuna storage URL (default: SQLite in the log folder)")
    p.add_argument("--study-name", default=None, help="study to create or join (default: <algo>-<env>)")
    p.add_argument("--n-trials", type=int, default=10, help="trials run by each worker")
    p.add_argument("--max-total-trials", type=int, default=None, help="budget of the whole study, over all workers")
    p.add_argument("--n-jobs", type=int, default=1, help="worker processes on this machine")
    p.add_argument("--sampler", default="tpe", choices=["random", "tpe", "cmaes"], help="optuna sampler")
    p.add_argument("--pruner", default="median", choices=["halving", "median", "none"], help="optuna pruner")
    p.add_argument("--n-startup-trials", type=int, default=5, help="random trials before the sampler starts")
    p.add_argument("--n-evaluations", type=int, default=2, help="evaluations per trial, for pruning")
    p.add_argument("--heartbeat-interval", type=int, default=60, help="seconds between a worker's heartbeats")
    p.add_argument("--grace-period", type=int, default=120, help="seconds without heartbeat before a trial is failed")
    p.add_argument(
        "--fix-params",
        nargs="+",
        default=[],
        metavar="NAME:VALUE",
        help="hold search-space parameters fixed, e.g. entropy:shannon replay:ere",
    )
    p.add_argument("--vec-env", default="dummy", choices=["dummy", "subproc"], help="VecEnv type")
    p.add_argument(
        "--optimization-log-path", default=None, help="save each trial's best model under this folder (trial_<n>/)"
    )
    p.add_argument(
        "--no-optim-plots", action="store_true", help="(accepted for rl_zoo3's commands; the package draws no plots)"
    )
    p.add_argument("--trial-id", type=int, default=None, help="train: use this trial's parameters from --study-name")


def _boolean(text: str) -> bool:
    """``true``/``false`` (any case) or ``1``/``0``, as data."""
    value = text.strip().lower()
    if value in ("true", "1", "yes"):
        return True
    if value in ("false", "0", "no"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sb3-maxent", description="Maximum-entropy RL with Stable-Baselines3")
    commands = parser.add_subparsers(dest="command", required=True)
    p = commands.add_parser("train", help="train an agent from zoo_configs/<algo>.yml (-optimize: tune)")
    _add_train_flags(p)
    _add_tuning_flags(p)
    p.set_defaults(func=train)

    p = commands.add_parser("tune", help="tune hyperparameters with optuna (SQLite, or --storage for many machines)")
    _add_train_flags(p)
    _add_tuning_flags(p)
    p.set_defaults(func=tune)

    p = commands.add_parser("export", help="write the best trial(s) of a study as zoo_configs entries")
    p.add_argument("--algo", required=True, help=f"algorithm ({', '.join(sorted(ALGOS))})")
    p.add_argument("--env", required=True, help="Gymnasium environment id")
    p.add_argument("-f", "--log-folder", default="logs", help="where the default SQLite study lives")
    p.add_argument("--storage", default=None, help="optuna storage URL (default: SQLite in the log folder)")
    p.add_argument("--study-name", default=None, help="default: <algo>-<env>")
    p.add_argument("--top", type=int, default=1, help="export the best N trials (N > 1: -o is a folder)")
    p.add_argument("-o", "--output", default="tuned.yml", help="file to write (a folder with --top > 1)")
    p.set_defaults(func=export)

    for name, func, help_text, default_steps in (
        ("enjoy", enjoy, "run a trained agent (rendered unless --no-render), print its episode returns", 1000),
        ("record-video", record_video, "record a trained agent to an mp4 (offscreen rendering)", 500),
    ):
        p = commands.add_parser(name, help=help_text)
        p.add_argument("--algo", required=True, help=f"algorithm ({', '.join(sorted(ALGOS))})")
        p.add_argument("--env", required=True, help="Gymnasium environment id")
        p.add_argument("-f", "--folder", "--log-folder", dest="log_folder", default="logs", help="the log folder")
        p.add_argument("--exp-id", type=int, default=0, help="run number (0: the latest)")
        p.add_argument("-n", "--n-timesteps", type=int, default=default_steps, help="steps to run")
        p.add_argument("--load-best", action="store_true", help="load best_model.zip instead of <env>.zip")
        p.add_argument(
            "--load-checkpoint", type=int, default=None, metavar="N", help="load the checkpoint of step N (--save-freq)"
        )
        p.add_argument("--load-last-checkpoint", action="store_true", help="load the latest checkpoint of the run")
        p.add_argument(
            "--gym-packages", nargs="+", default=[], metavar="MODULE", help="modules to import that register envs"
        )
        p.add_argument("--stochastic", action="store_true", help="sample actions instead of the deterministic ones")
        p.add_argument(
            "--env-kwargs",
            nargs="+",
            default=[],
            metavar="KEY:VALUE",
            help="keyword arguments of the env, over those the run was trained with (args.yml, config.yml)",
        )
        p.add_argument("--seed", type=int, default=0, help="seed of the env")
        p.add_argument(
            "--trusted",
            action="store_true",
            help="load with plain (cloud)pickle: only for files you made yourself (docs/guide/security.md)",
        )
        p.add_argument(
            "--pretrained", action="store_true", help="the agent shipped with the package (checksum verified)"
        )
        if name == "enjoy":
            p.add_argument("--no-render", action="store_true", help="do not render the env")
        else:
            p.add_argument("-o", "--output-folder", default=None, help="video folder (default: <run>/videos)")
        p.set_defaults(func=func)

    p = commands.add_parser("package", help="write a run (or a shipped agent) as a Hugging Face hub folder")
    p.add_argument("--algo", required=True, help=f"algorithm ({', '.join(sorted(ALGOS))})")
    p.add_argument("--env", required=True, help="Gymnasium environment id")
    p.add_argument("-f", "--folder", "--log-folder", dest="log_folder", default="logs", help="the log folder")
    p.add_argument("--exp-id", type=int, default=0, help="run number (0: the latest)")
    p.add_argument("--load-best", action="store_true", help="package best_model.zip instead of <env>.zip")
    p.add_argument(
        "--load-checkpoint", type=int, default=None, metavar="N", help="package the checkpoint of step N (--save-freq)"
    )
    p.add_argument("--load-last-checkpoint", action="store_true", help="package the latest checkpoint of the run")
    p.add_argument("--pretrained", action="store_true", help="package the agent shipped with the package instead")
    p.add_argument("-o", "--output", required=True, help="folder to write")
    p.add_argument("-n", "--n-timesteps", type=int, default=1000, help="steps of the replay video (as push_to_hub)")
    p.add_argument("--no-video", action="store_true", help="write no replay.mp4")
    p.add_argument(
        "--eval-episodes", type=int, default=None, help="episodes of the evaluation (10; a shipped agent's index's)"
    )
    p.add_argument("--seed", type=int, default=None, help="seed of the evaluation env (0; a shipped agent's index's)")
    p.add_argument("--stochastic", action="store_true", help="evaluate and record with sampled actions")
    p.add_argument(
        "--env-kwargs", nargs="+", default=[], metavar="KEY:VALUE", help="keyword arguments of the env, over the run's"
    )
    p.add_argument(
        "--gym-packages", nargs="+", default=[], metavar="MODULE", help="modules to import that register envs"
    )
    p.add_argument(
        "--trusted",
        action="store_true",
        help="load with plain (cloud)pickle: only for files you made yourself (docs/guide/security.md)",
    )
    p.set_defaults(func=package)

    p = commands.add_parser("plot", help="plot episode returns of the runs of an algorithm (monitor files)")
    p.add_argument("--algo", required=True, help=f"algorithm ({', '.join(sorted(ALGOS))})")
    p.add_argument("--env", required=True, nargs="+", help="one or more Gymnasium environment ids")
    p.add_argument("-f", "--log-folder", default="logs", help="the log folder")
    p.add_argument("-o", "--output", default="plot.png", help="PNG file to write")
    p.add_argument("--window", type=int, default=20, help="moving-average window, in episodes")
    p.set_defaults(func=plot)

    p = commands.add_parser("gridworld", help="tabular demonstration of how entropy changes exploration")
    p.add_argument("--agents", default="egreedy,softmax,soft", help="comma-separated: egreedy, softmax, soft")
    p.add_argument("--temperature", default="0.05", help="tau of softmax/soft: a number or e.g. exp_0.5_0.005_0.5")
    p.add_argument(
        "--experiment",
        choices=["temperatures"],
        default=None,
        help="instead of --agents: soft Q-learning at tau 0.05, 1.0 and annealed 0.5 -> 0.005",
    )
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument("--size", type=int, default=11, help="side of the grid")
    p.add_argument("--gamma", type=float, default=0.9)
    p.add_argument("--learning-rate", type=float, default=0.1)
    p.add_argument("--epsilon", type=float, default=0.1, help="epsilon of the egreedy agent")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="gridworld.png", help="PNG file to write")
    p.set_defaults(func=gridworld)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        status = _main(argv)
        sys.stdout.flush()  # inside the try: a reader that went away fails here, not at exit
        return status
    except BrokenPipeError:  # the reader went away (`| head`): stop quietly, as Python's docs on SIGPIPE advise
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


#: Integer flags and their lowest value (with the values besides that mean something, e.g. -1: never), by command.
_AT_LEAST: dict[str, tuple[int, tuple[int, ...]]] = {
    "n_eval_envs": (1, ()),
    "n_trials": (1, ()),
    "max_total_trials": (1, ()),
    "n_jobs": (1, ()),
    "n_startup_trials": (0, ()),
    "n_evaluations": (1, ()),
    "heartbeat_interval": (1, ()),
    "grace_period": (1, ()),
    "trial_id": (0, ()),
    "num_threads": (1, (-1,)),
    "top": (1, ()),
    "window": (1, ()),
    "episodes": (1, ()),
    "exp_id": (0, ()),
    "load_checkpoint": (0, ()),
}
_MAX_SEED = 2**32 - 1  # numpy's


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _check_args(args: argparse.Namespace) -> None:
    """The command line's numbers and device in their ranges, before anything is imported, made or trained."""
    values = vars(args)
    for name, (low, special) in _AT_LEAST.items():
        value = values.get(name)
        if value is not None and value < low and value not in special:
            also = "".join(f" (or {v})" for v in special)
            raise UsageError(f"{_flag(name)} must be an integer >= {low}{also}, got {value}")
    seed = values.get("seed")
    if seed is not None and not 0 <= seed <= _MAX_SEED:
        raise UsageError(f"--seed must be an integer in [0, {_MAX_SEED}], got {seed}")
    if args.command in ("enjoy", "record-video", "package") and args.n_timesteps < 1:
        raise UsageError(f"-n/--n-timesteps must be an integer >= 1, got {args.n_timesteps}")
    if args.command == "package" and args.eval_episodes is not None and args.eval_episodes < 1:
        raise UsageError(f"--eval-episodes must be an integer >= 1, got {args.eval_episodes}")
    if args.command in ("train", "tune"):
        tuning = args.command == "tune" or args.optimize_hyperparameters
        if args.eval_episodes < (1 if tuning else 0):
            rule = ">= 1 (each trial is scored on them)" if tuning else ">= 0"
            raise UsageError(f"--eval-episodes must be an integer {rule}, got {args.eval_episodes}")
        if args.grace_period <= args.heartbeat_interval:
            raise UsageError(
                f"--grace-period ({args.grace_period} s) must be longer than --heartbeat-interval "
                f"({args.heartbeat_interval} s), or live trials are failed as dead"
            )
        _check_device(args.device)
    if args.command == "gridworld":
        for name, low, high, low_open in (
            ("gamma", 0.0, 1.0, False),
            ("learning_rate", 0.0, 1.0, True),
            ("epsilon", 0.0, 1.0, False),
        ):
            value = values[name]
            if not (math.isfinite(value) and (low < value if low_open else low <= value) and value <= high):
                interval = f"{'(' if low_open else '['}{low:g}, {high:g}]"
                raise UsageError(f"{_flag(name)} must be a number in {interval}, got {value}")
        if args.size < 3:
            raise UsageError(f"--size must be an integer >= 3, got {args.size}")


def _check_device(text: str) -> None:
    """``--device``: ``auto``, or a torch device this machine has (``cuda`` without a GPU is SB3's CPU fallback)."""
    if text == "auto":
        return
    import torch as th

    try:
        device = th.device(text)
    except (RuntimeError, TypeError, ValueError):
        raise UsageError(f"--device {text!r} is not a torch device: use auto, cpu, cuda or cuda:<n>") from None
    if device.type == "cuda" and not th.cuda.is_available():
        return
    try:
        th.empty(0, device=device)
    except (RuntimeError, AssertionError, TypeError, ValueError) as error:
        reason = " ".join(str(error).split())[:200]
        raise UsageError(f"--device {text!r} is not available on this machine ({reason})") from None


def _main(argv: list[str] | None) -> int:
    args = make_parser().parse_args(argv)
    try:
        _check_args(args)
        return args.func(args)
    except (UsageError, ConfigError, ModelLoadError) as error:
        print(f"sb3-maxent {args.command}: error: {' '.join(str(error).split())}", file=sys.stderr)  # one line
        return 2
    except NonFiniteValueError as error:
        print(f"sb3-maxent {args.command}: training stopped: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
