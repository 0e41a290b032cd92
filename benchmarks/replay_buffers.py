"""SB3's SAC against MaxEntSAC with uniform, ERE, PER and PER+ERE replay, in one process.

    python -m benchmarks.replay_buffers sample                    # sample() cost of each buffer alone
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


def bench_sample(args: argparse.Namespace) -> None:
    """Time of one sample(256) from a buffer holding 100k transitions, and of update_priorities."""
    obs_space = spaces.Box(-1, 1, (26,), np.float32)
    act_space = spaces.Box(-1, 1, (6,), np.float32)
    print("| buffer | sample(256) µs | update_priorities(256) µs |\n|---|---|---|")
    for buffer_class in (ReplayBuffer, EREReplayBuffer, PrioritizedReplayBuffer, PrioritizedEREReplayBuffer):
        buffer = buffer_class(300_000, obs_space, act_space, device="cpu")
        for _ in range(100_000):
            buffer.add(
                obs_space.sample()[None],
                obs_space.sample()[None],
                act_space.sample()[None],
                np.zeros(1),
                np.zeros(1),
                [{}],
            )
        samples = buffer.sample(256)
        start = time.perf_counter()
        for _ in range(args.repeats):
            samples = buffer.sample(256)
        sample_us = (time.perf_counter() - start) / args.repeats * 1e6
        update_us = float("nan")
        if hasattr(samples, "indices"):
            start = time.perf_counter()
            for _ in range(args.repeats):
                buffer.update_priorities(samples.indices, np.random.uniform(size=256))
            update_us = (time.perf_counter() - start) / args.repeats * 1e6
        print(f"| {buffer_class.__name__} | {sample_us:.0f} | {update_us:.0f} |")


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
