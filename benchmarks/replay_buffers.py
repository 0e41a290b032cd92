"""SB3's SAC against MaxEntSAC with uniform, ERE, PER and PER+ERE replay, in one process.

    python -m benchmarks.replay_buffers sample --envs HalfCheetahBulletEnv-v0 --repeats 5  # sampling, share of a step
    python -m benchmarks.replay_buffers overhead --steps 2000     # env-steps/s of full training, per buffer
    python -m benchmarks.replay_buffers learning --steps 50000 --seeds 0 1 2 \\
        --envs InvertedPendulumSwingupBulletEnv-v0 ReacherBulletEnv-v0 HalfCheetahBulletEnv-v0 HopperBulletEnv-v0

Every variant uses the same hyperparameters: rl_zoo3's SAC settings for the env
(``zoo_configs/maxent_sac.yml``), only ``replay_buffer_class`` changes. ``learning`` evaluates every
``--eval-freq`` steps (10 deterministic episodes) and prints the final return, the area under the
evaluation curve (mean of the evaluations) and env-steps/s, mean ± std over seeds.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pybullet_envs_gymnasium  # noqa: F401 (registers the PyBullet envs)
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import EvalCallback

from benchmarks.envs import evaluation_env
from benchmarks.run import cpu_model
from benchmarks.suites import PYBULLET_COMMON
from sb3_maxent import EREReplayBuffer, MaxEntSAC, PrioritizedEREReplayBuffer, PrioritizedReplayBuffer
from sb3_maxent.zoo.hyperparams import load_hyperparams

VARIANTS = {
    "SB3 SAC": (SAC, None),
    "MaxEntSAC uniform": (MaxEntSAC, None),
    "MaxEntSAC ERE": (MaxEntSAC, EREReplayBuffer),
    "MaxEntSAC PER": (MaxEntSAC, PrioritizedReplayBuffer),
    "MaxEntSAC PER+ERE": (MaxEntSAC, PrioritizedEREReplayBuffer),
}


def make_model(name: str, env_id: str, seed: int, learning_starts: int | None = None):
    algo, buffer_class = VARIANTS[name]
    hyperparams = load_hyperparams("maxent_sac", env_id)
    hyperparams.pop("n_timesteps")
    if learning_starts is not None:
        hyperparams["learning_starts"] = learning_starts
    return algo(hyperparams.pop("policy"), env_id, seed=seed, replay_buffer_class=buffer_class, **hyperparams)


def _filled(buffer_class: type, obs_space: spaces.Box, act_space: spaces.Box, n: int) -> ReplayBuffer:
    buffer = buffer_class(300_000, obs_space, act_space, device="cpu")
    for _ in range(n):
        buffer.add(obs_space.sample()[None], obs_space.sample()[None], act_space.sample()[None], np.zeros(1),
                   np.zeros(1), [{}])  # fmt: skip
    return buffer


def _step_cpu_seconds(env_id: str, steps: int, warmup: int) -> float:
    """CPU seconds per env step of MaxEntSAC with SB3's uniform buffer at the 100k suite's settings ([64, 64],
    8 gradient steps every 8 env steps, batch 256), after ``warmup`` steps."""
    settings = {**PYBULLET_COMMON, "learning_starts": warmup}
    model = MaxEntSAC("MlpPolicy", env_id, seed=0, **settings)
    model.learn(warmup + 200)
    start = time.process_time()
    model.learn(steps, reset_num_timesteps=False)
    return (time.process_time() - start) / steps


def bench_sample(args: argparse.Namespace) -> None:
    """CPU time of one ``sample(256)`` (and ``update_priorities``) from a 300k buffer holding 100k HalfCheetah-sized
    transitions, median of ``--repeats`` blocks of 500, and what each buffer adds to uniform sampling as a share of
    one MaxEntSAC env step at the suite's settings on ``--envs[0]``, measured in the same process."""
    obs_space = spaces.Box(-1, 1, (26,), np.float32)
    act_space = spaces.Box(-1, 1, (6,), np.float32)
    classes = (ReplayBuffer, EREReplayBuffer, PrioritizedReplayBuffer, PrioritizedEREReplayBuffer)
    buffers = {cls: _filled(cls, obs_space, act_space, 100_000) for cls in classes}
    times: dict[type, list[float]] = {cls: [] for cls in classes}
    step_seconds = []
    for _ in range(args.repeats):  # alternating, as the throughput benchmark
        step_seconds.append(_step_cpu_seconds(args.envs[0], args.steps, args.warmup))
        for cls, buffer in buffers.items():
            start = time.process_time()
            for _ in range(500):
                samples = buffer.sample(256)
                if hasattr(samples, "indices"):
                    buffer.update_priorities(samples.indices, np.random.uniform(size=256))
            times[cls].append((time.process_time() - start) / 500)
    step = statistics.median(step_seconds)
    uniform = statistics.median(times[ReplayBuffer])
    tree = buffers[PrioritizedReplayBuffer].tree  # type: ignore[attr-defined]
    leaves, values = np.random.randint(0, 100_000, size=256), np.random.uniform(size=256)
    masses = np.sort(np.random.uniform(0, tree.total, size=256))
    start = time.process_time()
    for _ in range(2000):
        tree.find(masses)
        tree.set(leaves, values)
    tree_seconds = (time.process_time() - start) / 2000
    print(f"\nMaxEntSAC env step at the suite's settings on {args.envs[0]} (median of {args.repeats}): "
          f"{step * 1e3:.2f} ms of CPU; CPU {cpu_model()}")  # fmt: skip
    print("| buffer | sample(256) + update_priorities, µs (runs) | median | over uniform, µs | share of an env step |")
    print("|---|---|---|---|---|")
    for cls, values in times.items():
        median = statistics.median(values)
        runs = ", ".join(f"{v * 1e6:.0f}" for v in values)
        extra = median - uniform
        print(f"| {cls.__name__} | {runs} | {median * 1e6:.0f} | {extra * 1e6:+.0f} | {extra / step:+.1%} |")
    print(
        f"| the sum tree alone: find + set of 256 leaves | | {tree_seconds * 1e6:.0f} | | {tree_seconds / step:.1%} |"
    )


def bench_overhead(args: argparse.Namespace) -> None:
    """env-steps/s of training (after a warm-up) per variant, alternating variants, repeated."""
    speeds: dict[str, list[float]] = {name: [] for name in VARIANTS}
    for repeat in range(args.repeats):
        for name in VARIANTS:
            model = make_model(name, args.envs[0], seed=repeat, learning_starts=args.warmup)
            model.learn(args.warmup + 100)  # buffer filled, networks built, first updates done
            start = time.perf_counter()
            model.learn(args.steps, reset_num_timesteps=False)
            speeds[name].append(args.steps / (time.perf_counter() - start))
            print(f"{name} repeat {repeat}: {speeds[name][-1]:.1f} steps/s", flush=True)
    base = statistics.median(speeds["MaxEntSAC uniform"])
    print(f"\n{args.envs[0]}, {args.steps} training steps after {args.warmup} warm-up steps, {args.repeats} repeats")
    print("| variant | env-steps/s (median) | runs | vs MaxEntSAC uniform |\n|---|---|---|---|")
    for name, values in speeds.items():
        median = statistics.median(values)
        runs = ", ".join(f"{v:.1f}" for v in values)
        print(f"| {name} | {median:.1f} | {runs} | {100 * (median / base - 1):+.1f}% |")


def bench_learning(args: argparse.Namespace) -> None:
    rows = ["| env | variant | final return | AUC (mean eval return) | env-steps/s |", "|---|---|---|---|---|"]
    for env_id in args.envs:
        results: dict[str, list[tuple[float, float, float]]] = {name: [] for name in VARIANTS}
        for seed in args.seeds:
            for name in VARIANTS:
                model = make_model(name, env_id, seed)
                eval_env = evaluation_env(env_id, seed)
                callback = EvalCallback(eval_env, n_eval_episodes=10, eval_freq=args.eval_freq, verbose=0)
                start = time.perf_counter()
                model.learn(args.steps, callback=callback)
                seconds = time.perf_counter() - start
                curve = callback.evaluations_results.mean(axis=1) if len(callback.evaluations_results) else [np.nan]
                results[name].append((float(curve[-1]), float(np.mean(curve)), args.steps / seconds))
                print(f"{env_id} {name} seed {seed}: final {curve[-1]:.1f}, AUC {np.mean(curve):.1f}", flush=True)
        for name, values in results.items():
            final, auc, speed = np.array(values).T
            rows.append(
                f"| {env_id} | {name} | {final.mean():.1f} ± {final.std():.1f} | {auc.mean():.1f} ± {auc.std():.1f} "
                f"| {np.median(speed):.0f} |"
            )
    print(f"{args.steps} steps, seeds {args.seeds}, evaluation every {args.eval_freq} steps")
    print("\n".join(rows))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mode", choices=["sample", "overhead", "learning"])
    parser.add_argument("--envs", nargs="+", default=["InvertedPendulumSwingupBulletEnv-v0"])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--warmup", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--eval-freq", type=int, default=5000)
    args = parser.parse_args()
    th.set_num_threads(1)
    {"sample": bench_sample, "overhead": bench_overhead, "learning": bench_learning}[args.mode](args)


if __name__ == "__main__":
    main()
