"""The benchmark runner: every (task, variant, seed) of a suite, one CSV per run, resumable.

    python -m benchmarks.run --suite pybullet --seeds 0 1 2 3 4 --steps 100000 --workers 2
    python -m benchmarks.run --suite pybullet --envs HopperBulletEnv-v0 --variants "SB3 SAC" "MaxEntSAC ERE"
    python -m benchmarks.run --suite discrete --workers 2
    python -m benchmarks.run --suite atari                    # SACD against DQN on 3 Atari games, 100k steps
    python -m benchmarks.run --suite pybullet --list          # what would run, what is done, how far runs have come

Flags are named like CleanRL's benchmark utility. The suites and their variants are data
(:mod:`benchmarks.suites`); without ``--envs``, ``--variants``, ``--seeds`` and ``--steps`` a suite runs its
own tasks, variants, seeds and budgets.

Each run trains from scratch with one torch thread and evaluates 10 deterministic episodes (``--eval-episodes``)
every 5000 steps (``--eval-freq``) and at the end, on an environment of its own seeded ``10_000 + seed``. It
writes ``<out>/<env>/<variant>/seed<k>_<steps>.csv`` when it ends (one row per evaluation: the return, the
training CPU seconds so far and env-steps per CPU second, which leave the evaluations out, and the diagnostics
the algorithm logged last: mean Q and target, entropy and its target, alpha, losses) and the CPU it ran on, since
env-steps per CPU second compare only runs on one kind of CPU. A variant that keeps its model (``keep_model``: the
zoo suite's package entries) also writes the final model, ``seed<k>_<steps>.zip``, and the run's identity,
``seed<k>_<steps>.json``, before the CSV, so that its pretrained agent is built from the run (``python -m
benchmarks.pretrained_build --from-run <csv>``) instead of training it again. A run whose CSV exists is
skipped, so a benchmark stopped and started again, here or on another machine with the same ``--out``, resumes
where it stopped and never repeats a finished run. A run in progress holds ``<csv>.claim``, so processes started
side by side on one results folder share the plan instead of running the same run twice; the run rewrites it every
minute with the step it has reached, which ``--list`` shows. A claim is taken over when its process is known to be
dead: when it names this machine's boot and process namespace and a process that no longer runs (by its pid and
its start time, so a pid given since to another program does not keep the claim alive), as after a killed
session; or, from any machine, when it has been left unrefreshed for 30 minutes. The claim is judged again after
it is moved aside, so a runner that takes it over never removes the claim another runner has made meanwhile
(:mod:`benchmarks.claims`).
Runs go part by part (the suite's ``parts``), then seed by seed, task by task: a benchmark cut short still holds
whole seeds of the first comparisons. A run in progress writes a checkpoint, ``<csv stem>.ckpt.npz``, every 10
minutes (:mod:`benchmarks.checkpoint`: data only, never unpickled), and a run started again resumes from it, so a
run longer than a session, or one whose process was killed, loses at most those minutes; its CSV counts the resumes
(``resumed``). Beside the CSVs, checkpoints are untracked files (``.gitignore``), so a run resumes only where the
results folder outlives its process. ``--checkpoint-dir`` puts them in another folder, at their CSVs' relative
paths. This project's runs longer than a session use ``--checkpoint-dir benchmarks/checkpoints``, a tracked folder
whose checkpoints are committed when a session ends, since a session's working tree is not kept otherwise: the
next session's runner resumes from them. They hold the replay buffer, compressed, with each next observation
kept only where it is not the next row's observation (a 1M-step PyBullet run's checkpoint holds a 300k-row
buffer: tens of MB); a run deletes its checkpoint when its CSV is written. To stop
without losing even that, create ``<out>/STOP``: every runner on that folder finishes the runs it has started and
starts no other (delete the file to go on). To commit checkpoints no more than a rollout old, touch
``<checkpoint folder>/SAVE_NOW`` (``--checkpoint-dir``, else ``<out>``): every run in progress there writes its
checkpoint at its next rollout start, and goes on.
A ``precision="bf16"`` variant is not started where bfloat16 has no hardware (a CPU without AMX or AVX-512 BF16):
there it would train in float32 (:func:`sb3_maxent.common.precision.mixed_precision`) under the bf16 row's name.

A suite may borrow a variant from another (``Suite.borrowed``): a tuned entry compared with the default that the
main grid already runs. The borrowed variant's jobs are the lending suite's own, so each run is made once and its
CSV serves both suites.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import multiprocessing
import os
import platform
import re
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import KVWriter
from stable_baselines3.common.utils import get_device

from benchmarks import checkpoint, claims
from benchmarks.envs import atari_env, evaluation_env, evaluation_seed
from benchmarks.suites import RESULTS_DIR, SUITES, Suite, check_borrowed, variant_names
from benchmarks.tables import RunResult
from sb3_maxent.common.precision import bf16_is_fast
from sb3_maxent.envs import register_env_package

#: the logger keys each evaluation row records, when the algorithm logs them
DIAGNOSTICS = [
    "train/q_mean",
    "train/target_q_mean",
    "train/entropy",
    "train/target_entropy",
    "train/ent_coef",
    "train/critic_loss",
    "train/actor_loss",
    "train/loss",
]
FIELDS = [
    "suite",
    "variant",
    "env_id",
    "seed",
    "n_timesteps",
    "step",
    "return_mean",
    "return_std",
    "cpu_seconds",
    "env_steps_per_cpu_second",
    "wall_seconds",
    *(key.split("/")[1] for key in DIAGNOSTICS),
    "cpu",
    "resumed",
]


#: the fields of an evaluation's row, as a checkpoint may hold them, and each one's kind: a count, a number, text
#: (the CPU's name), or a number or "" (a diagnostic the algorithm did not log)
ROW_KINDS = {
    "step": "count",
    "return_mean": "number",
    "return_std": "number",
    "cpu_seconds": "number",
    "env_steps_per_cpu_second": "number",
    "wall_seconds": "number",
    "cpu": "text",
    "resumed": "count",
    **{key.split("/")[1]: "diagnostic" for key in DIAGNOSTICS},
}
#: the longest time a checkpoint's curve may count, in seconds (a year)
MAX_SECONDS = 365 * 24 * 3600.0
#: the largest magnitude of a number in a checkpoint's rows
MAX_ROW_NUMBER = 1e30


def _number(value: Any, what: str, bound: float) -> float:
    if type(value) not in (int, float) or not -bound <= value <= bound:
        raise ValueError(f"{what} {value!r:.40} is not a number within ±{bound:g}")
    return float(value)


def _row_value(name: str, value: Any) -> Any:
    kind = ROW_KINDS[name]
    if kind == "count":
        if type(value) is not int or not 0 <= value < 2**53:
            raise ValueError(f"a row's {name} {value!r:.40} is not a count")
        return value
    if kind == "text":
        if type(value) is not str or len(value) > 200:
            raise ValueError(f"a row's {name} is not a short text")
        return value
    if kind == "diagnostic" and value == "" and type(value) is str:
        return value
    if type(value) is float and math.isnan(value):  # a diverged run's evaluation
        return value
    return _number(value, f"a row's {name}", MAX_ROW_NUMBER)


#: the instruction sets that change what a run's products cost, as ``/proc/cpuinfo`` flags them, in the order named
ISA_FLAGS = (("amx_tile", "AMX"), ("avx512_bf16", "AVX-512 BF16"), ("avx512f", "AVX-512"), ("avx2", "AVX2"))


def cpu_model(cpuinfo: str | None = None) -> str:
    """The CPU: ``/proc/cpuinfo``'s first ``model name`` with its family and model numbers and the widest vector
    instructions it flags (:data:`ISA_FLAGS`), since one model name covers several generations ("AMD EPYC" named an EPYC
    with AVX2 only and a Zen 5 with AVX-512 BF16); else :func:`platform.processor`. ``cpuinfo``: that file's text."""
    if cpuinfo is None:
        try:
            with open("/proc/cpuinfo") as file:
                cpuinfo = file.read()
        except OSError:
            cpuinfo = ""
    first: dict[str, str] = {}
    for line in cpuinfo.splitlines():
        if not line.strip():
            if first:
                break  # the first processor's block
            continue
        key, _, value = line.partition(":")
        first.setdefault(key.strip(), value.strip())
    name = first.get("model name")
    if not name:
        return platform.processor() or platform.machine() or "unknown"
    family, number = first.get("cpu family"), first.get("model")
    details = [f"family {family} model {number}"] if family and number else []
    flags = set(first.get("flags", "").split())
    details += [label for flag, label in ISA_FLAGS if flag in flags][:1]
    return f"{name} ({', '.join(details)})" if details else name


@dataclass(frozen=True)
class Job:
    suite: str
    variant: str
    env_id: str
    seed: int
    steps: int

    def path(self, out: Path) -> Path:
        return out / self.env_id / slug(self.variant) / f"seed{self.seed}_{self.steps}.csv"


def slug(name: str) -> str:
    """A variant's folder name: ``"MaxEntSAC PER+ERE"`` -> ``"maxentsac_per_ere"``."""
    return re.sub(r"[^a-z0-9.=]+", "_", name.lower()).strip("_")


class _LastValues(KVWriter):
    """Keeps the values of the logger's last dump (SB3 clears ``name_to_value`` when it dumps)."""

    def __init__(self) -> None:
        self.values: dict[str, Any] = {}

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, Any], step: int = 0) -> None:
        self.values.update(key_values)


class LearningCurve(BaseCallback):
    """Deterministic evaluations every ``eval_freq`` steps on a separately seeded env, with the training CPU time
    (evaluations and checkpoint writes left out) and the diagnostics the algorithm logged last. With ``eval_freq``
    0 it only keeps the training time (a study's run that records no curve)."""

    def __init__(self, eval_env: Any, eval_freq: int, n_episodes: int, claim_file: Path | None = None):
        super().__init__()
        self.claim_file, self.last_beat = claim_file, time.monotonic()
        self.eval_env = eval_env
        self.eval_freq, self.n_episodes = eval_freq, n_episodes
        self.cpu_start, self.wall_start = time.process_time(), time.perf_counter()  # again when training starts
        self.rows: list[dict[str, Any]] = []
        self.eval_cpu = self.eval_wall = 0.0
        self.cpu_before = self.wall_before = 0.0  # training time spent before a resume
        self.resumed = 0
        self.last_dump = _LastValues()

    def train_times(self) -> tuple[float, float]:
        """Training CPU and wall seconds so far, the evaluations left out, the time before any resume counted."""
        cpu = time.process_time() - self.cpu_start - self.eval_cpu + self.cpu_before
        wall = time.perf_counter() - self.wall_start - self.eval_wall + self.wall_before
        return cpu, wall

    def state(self) -> dict[str, Any]:
        """What a checkpoint keeps of the curve (:mod:`benchmarks.checkpoint`)."""
        cpu, wall = self.train_times()
        return {"rows": self.rows, "cpu": cpu, "wall": wall, "resumed": self.resumed}

    def checked_state(self, state: Any, num_timesteps: int) -> dict[str, Any]:
        """A checkpoint's curve (``state()``), checked and made plain before it is set: rows of :data:`ROW_KINDS`'s
        fields only (never the run's identity, which the CSV takes from the job), each of its kind, evaluated at
        increasing steps up to ``num_timesteps``; times in seconds from 0 to :data:`MAX_SECONDS`; a count of
        resumes. Raises ``ValueError`` otherwise."""
        if not isinstance(state, dict) or set(state) != {"rows", "cpu", "wall", "resumed"}:
            raise ValueError("it is not a learning curve's state")
        rows, last, checked = state["rows"], 0, []
        if not isinstance(rows, list) or len(rows) > num_timesteps // max(self.eval_freq, 1) + 1:
            raise ValueError("its rows are not a list of at most one per evaluation")
        for row in rows:
            if not isinstance(row, dict) or not set(row) <= set(ROW_KINDS):
                raise ValueError("a row holds a field other than an evaluation's")
            checked.append({name: _row_value(name, value) for name, value in row.items()})
            step = checked[-1].get("step")
            if step is None or not last <= step <= num_timesteps:
                raise ValueError(f"a row's step {step!r:.40} is not after the last one, up to {num_timesteps}")
            last = step
        times = [_number(state[name], f"its {name} time", MAX_SECONDS) for name in ("cpu", "wall")]
        if type(state["resumed"]) is not int or not 0 <= state["resumed"] < 10**6:
            raise ValueError(f"its resumes {state['resumed']!r:.40} are not a count")
        return {"rows": checked, "cpu": times[0], "wall": times[1], "resumed": state["resumed"]}

    def set_state(self, state: dict[str, Any]) -> None:
        self.rows = [dict(row) for row in state["rows"]]
        self.cpu_before, self.wall_before = float(state["cpu"]), float(state["wall"])
        self.resumed = int(state["resumed"]) + 1

    def _on_training_start(self) -> None:
        self.model.logger.output_formats.append(self.last_dump)
        self.cpu_start, self.wall_start = time.process_time(), time.perf_counter()

    def evaluate(self) -> None:
        cpu, wall = time.process_time(), time.perf_counter()
        train_cpu, train_wall = self.train_times()
        mean, std = evaluate_policy(self.model, self.eval_env, n_eval_episodes=self.n_episodes, deterministic=True)
        logged = {**self.last_dump.values, **self.model.logger.name_to_value}
        row = {
            "step": self.num_timesteps,
            "return_mean": float(mean),
            "return_std": float(std),
            "cpu_seconds": train_cpu,
            "env_steps_per_cpu_second": self.num_timesteps / train_cpu if train_cpu > 0 else float("nan"),
            "wall_seconds": train_wall,
            "cpu": cpu_model(),  # per row: a resumed run may go on on another machine
            "resumed": self.resumed,
        }
        for key in DIAGNOSTICS:
            value = logged.get(key)
            row[key.split("/")[1]] = float(value) if isinstance(value, (int, float, np.floating)) else ""
        self.rows.append(row)
        self.eval_cpu += time.process_time() - cpu
        self.eval_wall += time.perf_counter() - wall

    def evaluate_last(self) -> None:
        """Evaluate at the model's last step, unless the last evaluation was made there."""
        if not self.rows or self.rows[-1]["step"] != self.model.num_timesteps:
            self.evaluate()

    def _on_step(self) -> bool:
        if self.eval_freq and self.num_timesteps % self.eval_freq == 0:
            self.evaluate()
        if self.claim_file is not None and time.monotonic() - self.last_beat >= claims.HEARTBEAT_S:
            claims.write_claim(self.claim_file, self.num_timesteps, self.model._total_timesteps)
            self.last_beat = time.monotonic()
        return True


def make_envs(job: Job) -> tuple[Any, Any]:
    """The run's training env and its evaluation env, seeded :func:`~benchmarks.envs.evaluation_seed`, each with
    a ``Monitor`` under any wrapper, so that an evaluation returns the game's own score of whole episodes.

    The training env is the env id (the algorithm builds it, as SB3 does for a string), or on an Atari suite SB3's
    ``make_atari_env`` (:data:`benchmarks.suites.ATARI_WRAPPER`) under ``VecFrameStack``, the zoo's Atari env; the
    evaluation env is built the same way (its ``AtariWrapper`` ends an episode at a life lost and clips rewards, but
    the ``Monitor`` below it counts whole games at their unclipped score, which ``evaluate_policy`` reports).
    """
    if not SUITES[job.suite].atari:
        return job.env_id, evaluation_env(job.env_id, job.seed)
    return atari_env(job.env_id, job.seed), atari_env(job.env_id, evaluation_seed(job.seed))


def not_runnable_here(job: Job) -> str | None:
    """Why this machine must not make the run, or None: a bf16 variant where bfloat16 has no hardware would train
    in float32 and be recorded as bf16."""
    hyperparams = SUITES[job.suite].hyperparams(job.variant, job.env_id)
    device = get_device(hyperparams.get("device", "auto"))
    if hyperparams.get("precision") == "bf16" and not bf16_is_fast(device):
        return f"{cpu_model()} has neither AMX nor AVX-512 BF16, so a bf16 run would train in float32"
    return None


def checkpoint_file(job: Job, out: Path, checkpoint_dir: Path | None = None) -> Path:
    """Where a run's checkpoint lives: beside its CSV, or at the same relative path under ``checkpoint_dir``
    (``--checkpoint-dir``: a folder outside the working tree, which outlives a checkout laid anew)."""
    csv_path = job.path(out)
    if checkpoint_dir is not None:
        csv_path = checkpoint_dir / csv_path.relative_to(out)
    return checkpoint.checkpoint_path(csv_path)


def model_file(job: Job, out: Path) -> Path:
    """Where a finished run of a ``keep_model`` variant keeps its final model: beside its CSV, ``<csv stem>.zip``,
    with the run's identity (the job and its evaluation settings) in ``<csv stem>.json`` (:func:`run_record`)."""
    return job.path(out).with_suffix(".zip")


def run_record(job: Job, out: Path) -> Path:
    """The identity of a run whose model is kept: ``suite``, ``variant``, ``env_id``, ``seed``, ``steps``,
    ``eval_freq`` and ``eval_episodes``, as JSON beside its CSV (what its recorded command re-runs)."""
    return job.path(out).with_suffix(".json")


def _write_atomically(path: Path, write: Any) -> None:
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    write(tmp)
    os.replace(tmp, path)


def train(
    model: BaseAlgorithm,
    curve: LearningCurve,
    steps: int,
    saved: Path | None = None,
    identity: tuple | None = None,
    save_now: Path | None = None,
) -> None:
    """Train ``model`` to ``steps`` env steps, ``curve`` evaluating as it goes: every benchmark run trains here.

    With a checkpoint path ``saved`` (and the run's ``identity``, which the checkpoint must match), a run resumes from
    the checkpoint there and keeps one every 10 minutes (:mod:`benchmarks.checkpoint`), where the model's class
    supports it.
    """
    callbacks: list[BaseCallback] = [curve]
    resume = False
    if saved is not None:
        saved.parent.mkdir(parents=True, exist_ok=True)
        checkpointed = checkpoint.unsupported(model) is None
        resume = checkpointed and saved.exists()
        if resume:
            try:
                state = checkpoint.load(saved, identity, max_bytes=checkpoint.size_bound(model))
                checkpoint.restore_run_state(model, curve, state, steps)
            except checkpoint.CheckpointError as error:  # the file is kept: deleting it is the user's call
                raise RuntimeError(
                    f"cannot resume from {saved}: {error} (delete it to start the run afresh)"
                ) from error
        if checkpointed:
            callbacks.append(checkpoint.Checkpoints(saved, identity, curve, save_now))
    if model.num_timesteps < steps:
        model.learn(steps - model.num_timesteps, callback=callbacks, reset_num_timesteps=not resume)


def run_job(
    job: Job,
    out: Path,
    eval_freq: int,
    eval_episodes: int,
    claimed: bool = False,
    checkpoint_dir: Path | None = None,
) -> Path:
    """Train and evaluate one run (:func:`train`); write its CSV atomically (a half-written run never counts as done).
    A ``claimed`` run refreshes its claim every :data:`~benchmarks.claims.HEARTBEAT_S` with the step it has reached;
    its checkpoint is :func:`checkpoint_file`'s."""
    reason = not_runnable_here(job)
    if reason:
        raise RuntimeError(f"not run: {reason}")
    th.set_num_threads(1)
    suite = SUITES[job.suite]
    register_env_package(job.env_id)
    hyperparams = suite.hyperparams(job.variant, job.env_id)
    policy = hyperparams.pop("policy", "MlpPolicy")
    env, eval_env = make_envs(job)
    model = suite.variants[job.variant].algo_class(policy, env, seed=job.seed, verbose=0, **hyperparams)
    claim_file = claims.claim_file(job.path(out)) if claimed else None
    curve = LearningCurve(eval_env, eval_freq, eval_episodes, claim_file)
    saved = checkpoint_file(job, out, checkpoint_dir)
    identity = (job.suite, job.variant, job.env_id, job.seed, job.steps, eval_freq, eval_episodes)
    train(model, curve, job.steps, saved, identity, (checkpoint_dir or out) / checkpoint.SAVE_NOW)
    curve.evaluate_last()
    path = job.path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    if suite.variants[job.variant].keep_model:  # before the CSV, which marks the run done
        _write_atomically(model_file(job, out), model.save)
        record = {**asdict(job), "eval_freq": eval_freq, "eval_episodes": eval_episodes}
        _write_atomically(run_record(job, out), lambda tmp: tmp.write_text(json.dumps(record, indent=2) + "\n"))
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    with open(tmp, "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=FIELDS)
        writer.writeheader()
        for row in curve.rows:
            writer.writerow(
                {
                    "suite": job.suite,
                    "variant": job.variant,
                    "env_id": job.env_id,
                    "seed": job.seed,
                    "n_timesteps": job.steps,
                    **row,
                }
            )
    os.replace(tmp, path)
    saved.unlink(missing_ok=True)
    return path


def run_once(
    name: str,
    algo_class: type[BaseAlgorithm],
    env_id: str,
    hyperparams: dict,
    seed: int,
    n_eval_episodes: int = 10,
    eval_freq: int = 0,
    curve_episodes: int = 5,
) -> RunResult:
    """A study's run, outside the suites: train from scratch for ``hyperparams["n_timesteps"]`` steps
    (:func:`train`), then evaluate ``n_eval_episodes`` deterministic episodes on a fresh evaluation env.

    With ``eval_freq > 0`` the run also records a learning curve (``curve_episodes`` deterministic episodes
    every ``eval_freq`` steps); env-steps/s then leaves the curve's evaluations out.
    """
    th.set_num_threads(1)
    hyperparams = dict(hyperparams)
    n_timesteps = int(hyperparams.pop("n_timesteps"))
    policy = hyperparams.pop("policy", "MlpPolicy")
    model = algo_class(policy, env_id, seed=seed, verbose=0, **hyperparams)
    curve = LearningCurve(evaluation_env(env_id, seed) if eval_freq > 0 else None, eval_freq, curve_episodes)
    train(model, curve, n_timesteps)
    _, train_seconds = curve.train_times()
    eval_env = evaluation_env(env_id, seed)
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=n_eval_episodes, deterministic=True)
    return RunResult(
        name,
        env_id,
        seed,
        n_timesteps,
        float(mean),
        float(std),
        n_timesteps / train_seconds,
        train_seconds,
        " ".join(str(row["step"]) for row in curve.rows),
        " ".join(f"{row['return_mean']:.2f}" for row in curve.rows),
    )


def plan(
    suite_name: str, envs: list[str] | None, variants: list[str] | None, seeds: list[int] | None, steps: int | None
):
    """Every job in run order: part by part, then seed by seed, task by task, variant by variant."""
    suite: Suite = SUITES[suite_name]
    check_borrowed(suite)
    env_ids = envs or list(suite.tasks)
    unknown = sorted(set(env_ids) - set(suite.tasks))
    if unknown:
        raise ValueError(f"unknown tasks {unknown} for suite {suite_name!r}; it has {list(suite.tasks)}")
    names = variant_names(suite, variants)
    parts = [[name for name in part if name in names] for part in suite.parts]
    parts.append([name for name in names if not any(name in part for part in parts)])
    all_seeds = sorted({s for env_id in env_ids for s in (seeds if seeds is not None else suite.seeds[env_id])})
    jobs = []
    for part in parts:
        for seed in all_seeds:
            for env_id in env_ids:
                if seeds is None and seed not in suite.seeds[env_id]:
                    continue
                for name in part:
                    if not suite.runs_on(name, env_id):
                        continue
                    owner = suite.lender(name) or suite_name  # a borrowed variant runs as its lender's job
                    jobs.append(Job(owner, name, env_id, seed, steps or suite.tasks[env_id]))
    return jobs


def claim_status(job: Job, out: Path, checkpoint_dir: Path | None = None) -> str:
    """What ``--list`` says of a run (:func:`benchmarks.claims.status`): ``done``, ``todo``, or ``running`` with who
    runs it and how far it has come."""
    return claims.status(job.path(out), checkpoint_file(job, out, checkpoint_dir))


def _run_job_in_worker(args: tuple) -> tuple[Job, str]:
    """One job in a worker: ``(job, out, eval_freq, eval_episodes[, checkpoint_dir])``."""
    job, out, eval_freq, eval_episodes, *rest = args
    checkpoint_dir = rest[0] if rest else None
    if claims.stop_requested(out):
        return job, f"not started: {out / claims.STOP_FILE} exists"
    reason = not_runnable_here(job)
    if reason:
        return job, f"not started: {reason}"
    if not claims.claim(job.path(out), job.steps):
        return job, "skipped: done or claimed by another process"
    try:
        return job, str(run_job(job, out, eval_freq, eval_episodes, claimed=True, checkpoint_dir=checkpoint_dir))
    except Exception as error:  # one failed run must not stop the others; it is reported and not written
        return job, f"FAILED: {type(error).__name__}: {error}"
    finally:
        claims.release(job.path(out))


def make_parser() -> argparse.ArgumentParser:
    """The runner's flags (also read back from a pretrained agent's recorded command)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--suite", choices=list(SUITES), required=True)
    parser.add_argument("--envs", "--env-ids", nargs="+", help="tasks (default: the suite's)")
    parser.add_argument("--variants", nargs="+", help="variants (default: the suite's, in its order)")
    parser.add_argument("--seeds", nargs="+", type=int, help="seeds (default: the suite's, per task)")
    parser.add_argument("--steps", type=int, help="env steps per run (default: the suite's budget per task)")
    parser.add_argument("--workers", type=int, default=1, help="runs in parallel, one process each")
    parser.add_argument("--out", type=Path, default=RESULTS_DIR, help="results folder (one CSV per run)")
    parser.add_argument(
        "--checkpoint-dir",
        type=Path,
        help="keep the runs' checkpoints here, at their CSVs' paths relative to --out (default: beside the CSVs)",
    )
    parser.add_argument("--eval-freq", type=int, help="steps between evaluations (default: the suite's, else 5000)")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--list", action="store_true", help="print the plan and what is done; run nothing")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        status = _main(parser, args)
        sys.stdout.flush()  # inside the try: a reader that went away fails here, not at exit
        return status
    except BrokenPipeError:  # the reader went away (`--list | head`): stop quietly, as Python's docs on SIGPIPE advise
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


def _main(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    if args.eval_freq is None:
        args.eval_freq = SUITES[args.suite].eval_freq
    if args.workers < 1 or args.eval_freq < 1 or args.eval_episodes < 1 or (args.steps is not None and args.steps < 1):
        parser.error("--workers, --eval-freq, --eval-episodes and --steps must be >= 1")
    try:
        jobs = plan(args.suite, args.envs, args.variants, args.seeds, args.steps)
    except ValueError as error:
        parser.error(str(error))
    todo = [job for job in jobs if not job.path(args.out).exists()]
    print(f"{len(jobs)} runs planned, {len(jobs) - len(todo)} done, {len(todo)} to run", flush=True)
    if args.list:
        for job in jobs:
            print(claim_status(job, args.out, args.checkpoint_dir))
        return 0
    work = [(job, args.out, args.eval_freq, args.eval_episodes, args.checkpoint_dir) for job in todo]
    failures = 0
    if args.workers == 1:
        results = map(_run_job_in_worker, work)
    else:
        pool = multiprocessing.get_context("spawn").Pool(args.workers, maxtasksperchild=1)
        results = pool.imap_unordered(_run_job_in_worker, work)
    for job, outcome in results:
        failures += outcome.startswith("FAILED")
        print(f"{job.env_id} {job.variant} seed {job.seed}: {outcome}", flush=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
