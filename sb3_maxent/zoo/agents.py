"""Run, record and plot trained agents from the zoo's log layout (``logs/<algo>/<env>_<n>/``).

    sb3-maxent enjoy --algo sacd --env CartPole-v1 --no-render -n 1000
    sb3-maxent record-video --algo sacd --env CartPole-v1 -n 500 -o videos
    sb3-maxent plot --algo sacd --env CartPole-v1 -o sacd_cartpole.png

Models are loaded with the package's safe loader and VecNormalize statistics with
:func:`~sb3_maxent.common.serialization.load_vec_normalize` (docs/guide/security.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


class AgentNotFoundError(FileNotFoundError):
    """No trained agent where the command looked; the message says where and what to run first."""


def find_run(log_folder: str | Path, algo: str, env_id: str, exp_id: int = 0) -> Path:
    """``<log_folder>/<algo>/<env_id>_<exp_id>``; ``exp_id=0`` picks the latest run (rl_zoo3's rule)."""
    from rl_zoo3.utils import get_latest_run_id

    folder = Path(log_folder) / algo
    if exp_id == 0:
        exp_id = get_latest_run_id(str(folder), env_id)
        if exp_id == 0:
            raise AgentNotFoundError(
                f"no run of {algo} on {env_id} in {folder}: train one with "
                f"'sb3-maxent train --algo {algo} --env {env_id} -f {log_folder}'"
            )
    run = folder / f"{env_id}_{exp_id}"
    if not run.is_dir():
        raise AgentNotFoundError(f"no run {run.name} in {folder}")
    return run


def checkpoint_file(run: Path, step: int | None = None, last: bool = False) -> Path | None:
    """rl_zoo3's checkpoints (``--save-freq``): ``<run>/rl_model_<step>_steps.zip`` for ``--load-checkpoint step``,
    the one of the largest step for ``--load-last-checkpoint``; None when neither is asked for."""
    if step is None and not last:
        return None
    if step is not None:
        path = run / f"rl_model_{step}_steps.zip"
        if not path.is_file():
            raise AgentNotFoundError(f"no checkpoint {path.name} in {run} (saved with --save-freq)")
        return path
    checkpoints = []
    for path in run.glob("rl_model_*_steps.zip"):
        number = path.name[len("rl_model_") : -len("_steps.zip")]
        if number.isdigit():
            checkpoints.append((int(number), path))
    if not checkpoints:
        raise AgentNotFoundError(f"no checkpoint in {run}: train with --save-freq to write them")
    return max(checkpoints)[1]


def load_agent(
    run: Path,
    algo: str,
    env_id: str,
    load_best: bool = False,
    render_mode: str | None = None,
    seed: int | None = None,
    trusted: bool = False,
    model_file: Path | None = None,
) -> tuple[Any, Any]:
    """The model of a run folder and a 1-env ``VecEnv`` to run it in (with the run's VecNormalize statistics,
    frozen, when it has them). ``model_file`` (a checkpoint) replaces ``<env>.zip`` / ``best_model.zip``."""
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_maxent.common.serialization import load_vec_normalize
    from sb3_maxent.envs import register_env_package
    from sb3_maxent.zoo.registry import algo_class

    model_path = model_file or run / ("best_model.zip" if load_best else f"{env_id}.zip")
    if not model_path.is_file():
        raise AgentNotFoundError(f"no model file {model_path}" + ("" if load_best else " (try --load-best)"))
    register_env_package(env_id)
    env = make_vec_env(env_id, n_envs=1, seed=seed, env_kwargs={"render_mode": render_mode} if render_mode else None)
    # rl_zoo3 saves them in <run>/<env>/, older runs of this package in <run>/
    statistics = next((p for p in (run / env_id / "vecnormalize.pkl", run / "vecnormalize.pkl") if p.is_file()), None)
    if statistics is not None:
        env = load_vec_normalize(statistics, env, trusted=trusted)
        env.training, env.norm_reward = False, False
    model = algo_class(algo).load(model_path, env=env, trusted=trusted)
    return model, env


def run_episodes(
    model: Any, env: Any, n_timesteps: int, deterministic: bool = True, render: bool = False
) -> list[float]:
    """Step the agent for ``n_timesteps``; the returns of the episodes that ended (from the Monitor wrapper)."""
    returns: list[float] = []
    obs = env.reset()
    for _ in range(n_timesteps):
        action, _ = model.predict(obs, deterministic=deterministic)
        obs, _, dones, infos = env.step(action)
        if render:
            env.render()
        for done, info in zip(dones, infos, strict=True):
            if done and "episode" in info:
                returns.append(float(info["episode"]["r"]))
    return returns


def record_video(
    model: Any, env: Any, video_folder: str | Path, n_timesteps: int, name_prefix: str, deterministic: bool = True
) -> Path:
    """Record ``n_timesteps`` steps of the agent to an mp4 (SB3's ``VecVideoRecorder``); returns the file."""
    from stable_baselines3.common.vec_env import VecVideoRecorder

    video_folder = Path(video_folder)
    recorder = VecVideoRecorder(
        env,
        str(video_folder),
        record_video_trigger=lambda step: step == 0,
        video_length=n_timesteps,
        name_prefix=name_prefix,
    )
    obs = recorder.reset()
    for _ in range(n_timesteps):
        action, _ = model.predict(obs, deterministic=deterministic)
        obs, _, _, _ = recorder.step(action)
    recorder.close()
    video = Path(recorder.video_path)
    if not video.is_file():
        raise RuntimeError(f"VecVideoRecorder wrote no video to {video}")
    return video


def plot_runs(log_folder: str | Path, algo: str, env_ids: list[str], out: str | Path, window: int = 20) -> Path:
    """Episode return against environment steps for every run of ``algo`` on ``env_ids`` (from the
    runs' monitor files, read by SB3's ``results_plotter``), with a moving average over ``window``
    episodes; written to ``out`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from stable_baselines3.common.monitor import LoadMonitorResultsError
    from stable_baselines3.common.results_plotter import X_TIMESTEPS, load_results, ts2xy

    figure, axes = plt.subplots(1, len(env_ids), figsize=(6 * len(env_ids), 4), squeeze=False)
    plotted = 0
    for ax, env_id in zip(axes[0], env_ids, strict=True):
        for run in sorted((Path(log_folder) / algo).glob(f"{env_id}_*")):
            try:
                x, y = ts2xy(load_results(str(run)), X_TIMESTEPS)
            except LoadMonitorResultsError:
                continue
            if len(y) == 0:
                continue
            smooth = np.convolve(y, np.ones(min(window, len(y))) / min(window, len(y)), mode="valid")
            ax.plot(x[len(x) - len(smooth) :], smooth, label=run.name)
            plotted += 1
        ax.set_title(f"{algo} on {env_id}")
        ax.set_xlabel("environment steps")
        ax.set_ylabel(f"episode return (mean of {window})")
        ax.legend(fontsize="small")
    if plotted == 0:
        plt.close(figure)
        raise AgentNotFoundError(f"no monitor files of {algo} on {', '.join(env_ids)} under {log_folder}")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.tight_layout()
    figure.savefig(out, dpi=100)
    plt.close(figure)
    return out
