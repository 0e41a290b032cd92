"""Training throughput of MaxEntSAC against SB3's SAC at identical hyperparameters, the profile, and learning.

Three modes, each running every variant in one process:

``throughput``: for each env and each repeat, every variant in turn (alternating, so that a noisy neighbour
slows them all alike) collects ``--warmup`` random steps, then runs ``--steps`` steps of SB3's loop (one
gradient step per env step) that are timed. Then, on the same filled buffer, ``--updates`` gradient steps
alone are timed. Prints env-steps/s and gradient-steps/s per run, their medians, and the ratio to SB3, each
computed from the process's CPU time (``time.process_time``: with one torch thread, what the run itself
used, which other jobs on a shared machine do not inflate) and, in the last column, from wall-clock time::

    python -m benchmarks.speed throughput --envs HalfCheetahBulletEnv-v0 Pendulum-v1 --repeats 5

``profile``: the PyTorch profiler over ``--updates`` gradient steps of each variant on a filled buffer; prints
the share of the CPU time spent in matrix products (``mm``, ``addmm``, ``bmm``, ``baddbmm``, ``matmul``, their
oneDNN forms) and the largest other operations::

    python -m benchmarks.speed profile --envs HalfCheetahBulletEnv-v0 --variants sb3_sac maxent_sac maxent_sac_bf16

``learning``: SB3 SAC and the MaxEntSAC variants trained at the same seeds, final deterministic return::

    python -m benchmarks.speed learning --envs Pendulum-v1 --steps 20000 --seeds 0 1 2

``--setting`` picks the hyperparameters every variant of the run shares: ``sb3`` (SB3's SAC defaults, the
default), ``zoo`` (rl_zoo3's PyBullet SAC entry: [400, 300], gSDE, 8 gradient steps every 8 env steps) or ``suite``
(the 100k suite's [64, 64] without gSDE)::

    python -m benchmarks.speed throughput --setting zoo --envs HalfCheetahBulletEnv-v0 --variants sb3_sac maxent_sac

Variants: ``sb3_sac`` (SB3's SAC), ``maxent_sac`` (the defaults: batched critics, fused Adam, frozen critics in
the actor loss, foreach target update, direct collection sampling, no host syncs or distribution checks in the
update loop), ``maxent_sac_plain`` (SB3's critic and for-loop Adam: what the other levers give alone),
``maxent_sac_unbatched`` (the defaults but SB3's critic, one MLP per Q-network),
``maxent_sac_bf16`` (the defaults plus ``precision="bf16"``: autocast mixed precision), ``maxent_sac_medium``
(the defaults plus ``matmul_precision="medium"``: bf16 float32 products only), ``maxent_sac_graph`` and
``maxent_sac_graph_bf16`` (the defaults, or bf16, plus ``cuda_graph=True``: each gradient step captured in a CUDA
graph; on a CPU it runs uncaptured). Optionally ``sbx_sac`` when ``sbx`` is installed (``--sbx``). Each variant's
own cost: ``maxent_sac_ere``, ``maxent_sac_per_ere``, ``maxent_sac_tsallis`` (q = 2), ``maxent_sac_oac``, ``dspg``
and ``sql`` against ``sb3_sac``; ``sacd`` against ``sb3_dqn`` on a discrete env (both at DQN's defaults).

``--device cuda`` runs every variant on the GPU; the timings then wait for the device
(``torch.cuda.synchronize``) and the wall-clock column is the one to read, since the CPU time of a process that
waits for a GPU says little::

    python -m benchmarks.speed throughput --device cuda --envs HalfCheetahBulletEnv-v0 Pendulum-v1 --repeats 5 \
        --variants sb3_sac maxent_sac maxent_sac_graph maxent_sac_bf16 maxent_sac_graph_bf16
"""

from __future__ import annotations

import argparse
import copy
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import DQN, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from benchmarks.envs import evaluation_seed
from benchmarks.run import cpu_model
from benchmarks.tables import RunResult, result_line, summary_table, write_csv
from sb3_maxent import DSPG, SACD, SQL, EREReplayBuffer, MaxEntSAC, PrioritizedEREReplayBuffer
from sb3_maxent.envs import register_env_package

#: Hyperparameters shared by every variant: SB3's SAC defaults (net [256, 256], batch 256, one gradient step
#: per env step); Pendulum-v1 with rl-zoo3's learning rate 1e-3.
HYPERPARAMS = {
    "Pendulum-v1": {"learning_rate": 1e-3},
}

#: ``--setting``: the hyperparameters every variant of a run shares, over ``HYPERPARAMS``.
#: ``sb3``: SB3's SAC defaults, as above. ``zoo``: rl_zoo3's PyBullet SAC entry (``hyperparams/sac.yml``, the
#: package's ``sac_per_ere``/``sac_ere`` entries): [400, 300], gSDE, 8 gradient steps every 8 env steps, batch 256.
#: ``suite``: the 100k suite's ``PYBULLET_COMMON``: the zoo's values with [64, 64] and no gSDE. Variants that need
#: the plain Gaussian actor (DSPG, SQL, Tsallis' sampled estimate, OAC) drop gSDE, and say so.
#: rl_zoo3's PyBullet SAC values (``hyperparams/sac.yml``), the zoo and suite settings' common part
_ZOO_VALUES: dict[str, object] = {
    "learning_rate": 7.3e-4,
    "buffer_size": 300_000,
    "batch_size": 256,
    "gamma": 0.98,
    "tau": 0.02,
    "train_freq": 8,
    "gradient_steps": 8,
}
SETTINGS: dict[str, dict[str, object]] = {
    "sb3": {},
    "zoo": {
        **_ZOO_VALUES,
        "use_sde": True,
        "policy_kwargs": {"log_std_init": -3, "net_arch": [400, 300], "use_expln": True},
    },
    "suite": {**_ZOO_VALUES, "policy_kwargs": {"net_arch": [64, 64]}},
}
#: variants whose actor is the plain Gaussian: gSDE is dropped for them
NO_SDE = {"maxent_sac_tsallis", "maxent_sac_oac", "dspg", "sql"}
#: discrete variants and their baseline; they run on discrete envs only, both at DQN's defaults (one gradient step of
#: batch 32 every 4 env steps, [64, 64]), whatever ``--setting`` says
DISCRETE = {"sacd": "sb3_dqn", "sb3_dqn": "sb3_dqn"}
DISCRETE_SETTING = {"train_freq": 4, "gradient_steps": 1, "batch_size": 32, "policy_kwargs": {"net_arch": [64, 64]}}


@dataclass(frozen=True)
class Variant:
    name: str
    make: Callable[..., BaseAlgorithm]


def _maxent(**options: object) -> Callable[..., BaseAlgorithm]:
    def make(env_id: str, seed: int, **hyperparams: object) -> BaseAlgorithm:
        # the setting's policy_kwargs (net_arch, gSDE's) and the variant's own (batched_critics, ...) together
        policy_kwargs = {
            **dict(hyperparams.pop("policy_kwargs", None) or {}),
            **dict(options.get("policy_kwargs") or {}),
        }
        extra = {key: value for key, value in options.items() if key != "policy_kwargs"}
        return MaxEntSAC("MlpPolicy", env_id, seed=seed, policy_kwargs=policy_kwargs, **extra, **hyperparams)

    return make


def _sb3(env_id: str, seed: int, **hyperparams: object) -> BaseAlgorithm:
    return SAC("MlpPolicy", env_id, seed=seed, **hyperparams)


def _algo(algo_class: type, **options: object) -> Callable[..., BaseAlgorithm]:
    def make(env_id: str, seed: int, **hyperparams: object) -> BaseAlgorithm:
        return algo_class("MlpPolicy", env_id, seed=seed, **{**hyperparams, **options})

    return make


def _sbx(env_id: str, seed: int, **hyperparams: object) -> BaseAlgorithm:
    import sbx  # optional: pip install sbx-rl

    return sbx.SAC("MlpPolicy", env_id, seed=seed, **hyperparams)


VARIANTS = {
    "sb3_sac": Variant("sb3_sac", _sb3),
    "maxent_sac": Variant("maxent_sac", _maxent()),
    "maxent_sac_plain": Variant(
        "maxent_sac_plain", _maxent(policy_kwargs=dict(batched_critics=False, fused_optimizer=False))
    ),
    "maxent_sac_unbatched": Variant("maxent_sac_unbatched", _maxent(policy_kwargs=dict(batched_critics=False))),
    "maxent_sac_bf16": Variant("maxent_sac_bf16", _maxent(precision="bf16")),
    "maxent_sac_medium": Variant("maxent_sac_medium", _maxent(matmul_precision="medium")),
    "maxent_sac_graph": Variant("maxent_sac_graph", _maxent(cuda_graph=True)),
    "maxent_sac_graph_bf16": Variant("maxent_sac_graph_bf16", _maxent(cuda_graph=True, precision="bf16")),
    "sbx_sac": Variant("sbx_sac", _sbx),
    # each variant's own cost (issue 57): ERE's window, PER's sum tree, Tsallis' sampled estimate, OAC's shifted
    # mean, DSPG's and SQL's M samples per state; SACD against SB3's DQN on a discrete env
    "maxent_sac_ere": Variant("maxent_sac_ere", _maxent(replay_buffer_class=EREReplayBuffer)),
    "maxent_sac_per_ere": Variant("maxent_sac_per_ere", _maxent(replay_buffer_class=PrioritizedEREReplayBuffer)),
    "maxent_sac_tsallis": Variant("maxent_sac_tsallis", _maxent(entropy="tsallis", entropic_index=2.0)),
    "maxent_sac_oac": Variant("maxent_sac_oac", _maxent(exploration="oac")),
    "dspg": Variant("dspg", _algo(DSPG)),
    "sql": Variant("sql", _algo(SQL, ent_coef=0.1)),
    "sacd": Variant("sacd", _algo(SACD)),
    "sb3_dqn": Variant("sb3_dqn", _algo(DQN)),
}


def _hyperparams(env_id: str, device: str, setting: str = "sb3", variant: str = "") -> dict[str, object]:
    """The run's constructor arguments: the setting's over the env's, gSDE dropped where the variant cannot use it
    (the discrete variants run at :data:`DISCRETE_SETTING`)."""
    if variant in DISCRETE:
        return {**copy.deepcopy(DISCRETE_SETTING), "device": device}
    params = {**HYPERPARAMS.get(env_id, {}), **copy.deepcopy(SETTINGS[setting]), "device": device}
    if variant in NO_SDE and params.pop("use_sde", False):
        params["policy_kwargs"] = {
            k: v for k, v in params["policy_kwargs"].items() if k not in ("log_std_init", "use_expln")
        }
    return params


def _runs_on(name: str, env_id: str) -> bool:
    """Discrete variants on discrete envs, the others on continuous ones."""
    discrete = isinstance(gym.make(env_id).action_space, gym.spaces.Discrete)
    return (name in DISCRETE) == discrete


def _baseline(name: str) -> str:
    return DISCRETE.get(name, "sb3_sac")


def _synchronize(model: BaseAlgorithm) -> None:
    """Wait for the model's GPU, so that a timer read next has seen the work queued before."""
    if model.device.type == "cuda":
        th.cuda.synchronize(model.device)


def _timed_run(
    variant: Variant,
    env_id: str,
    seed: int,
    warmup: int,
    steps: int,
    updates: int,
    device: str = "cpu",
    setting: str = "sb3",
) -> dict[str, float]:
    """Rates over ``steps`` env steps after ``warmup`` random ones, then of ``updates`` gradient steps of ``train``
    alone: per CPU second of this process (``env_cpu``, ``update_cpu``) and per wall-clock second (``env_wall``)."""
    params = _hyperparams(env_id, device, setting, variant.name)
    model = variant.make(env_id, seed, learning_starts=warmup, **params)
    model.learn(warmup + 1)  # random actions into the buffer, and one first gradient step (lazy allocations)
    model.train(gradient_steps=5, batch_size=model.batch_size)  # cuda_graph=True: warm-up and capture, untimed
    _synchronize(model)
    wall, cpu = time.perf_counter(), time.process_time()
    model.learn(steps, reset_num_timesteps=False)
    _synchronize(model)
    rates = {"env_cpu": steps / (time.process_time() - cpu), "env_wall": steps / (time.perf_counter() - wall)}
    cpu = time.process_time()
    model.train(gradient_steps=updates, batch_size=model.batch_size)
    _synchronize(model)
    rates["update_cpu"] = updates / (time.process_time() - cpu)
    return rates


def _cells(values: list[float], base: float | None) -> str:
    median = float(np.median(values))
    ratio = f"{median / base:.2f}" if base else "-"
    return f"{', '.join(f'{v:.0f}' for v in values)} | {median:.0f} | {ratio}"


def throughput(args: argparse.Namespace) -> None:
    keys = ("env_cpu", "update_cpu", "env_wall")
    for env_id in args.envs:
        register_env_package(env_id)
        names = [name for name in args.variants if (name != "sbx_sac" or args.sbx) and _runs_on(name, env_id)]
        runs: dict[str, list[dict[str, float]]] = {name: [] for name in names}
        for repeat in range(args.repeats):
            for name in names:
                rates = _timed_run(
                    VARIANTS[name], env_id, repeat, args.warmup, args.steps, args.updates, args.device, args.setting
                )
                runs[name].append(rates)
                print(
                    f"{env_id} {name} repeat={repeat}: {rates['env_cpu']:.1f} env-steps/cpu-s, "
                    f"{rates['update_cpu']:.1f} updates/cpu-s, {rates['env_wall']:.1f} env-steps/s wall",
                    flush=True,
                )
        medians = {
            name: {key: float(np.median([r[key] for r in values])) for key in keys} for name, values in runs.items()
        }
        print(
            f"\n{env_id}, setting {args.setting}: {args.steps} timed steps after {args.warmup} random ones, "
            f"{args.updates} timed updates, {args.repeats} repeats, torch threads {th.get_num_threads()}, CPU "
            f"{cpu_model()}"
        )
        print(
            "| variant | env-steps per CPU s (runs) | median | x SB3 | updates per CPU s (runs) | median | x SB3 "
            "| env-steps per wall s (runs) | median | x SB3 |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|")
        for name, values in runs.items():
            base = medians.get(_baseline(name))
            cells = " | ".join(_cells([v[key] for v in values], base[key] if base else None) for key in keys)
            print(f"| {name} | {cells} |")
        print()


#: operator names (as the CPU profiler reports them) counted as matrix products
PRODUCTS = ("aten::mm", "aten::addmm", "aten::bmm", "aten::baddbmm", "mkldnn", "onednn")


def profile(args: argparse.Namespace) -> None:
    """The share of matrix products in ``--updates`` gradient steps, per variant (self CPU time of each op)."""
    from torch.profiler import ProfilerActivity
    from torch.profiler import profile as torch_profile

    for env_id in args.envs:
        register_env_package(env_id)
        print(f"\n{env_id}: {args.updates} gradient steps after {args.warmup} random ones, one torch thread")
        print("| variant | products' share of CPU time | products per update | top other operations (share) |")
        print("|---|---|---|---|")
        for name in args.variants:
            params = _hyperparams(env_id, args.device, args.setting, name)
            model = VARIANTS[name].make(env_id, 0, learning_starts=args.warmup, **params)
            model.learn(args.warmup + 1)
            model.train(gradient_steps=3, batch_size=model.batch_size)
            with torch_profile(activities=[ProfilerActivity.CPU]) as prof:
                model.train(gradient_steps=args.updates, batch_size=model.batch_size)
            events = [e for e in prof.key_averages() if e.self_cpu_time_total > 0]
            total = sum(e.self_cpu_time_total for e in events)
            products = [e for e in events if any(p in e.key for p in PRODUCTS)]
            share = sum(e.self_cpu_time_total for e in products) / total
            count = sum(e.count for e in products) / args.updates
            others = sorted((e for e in events if e not in products), key=lambda e: -e.self_cpu_time_total)[:5]
            top = ", ".join(f"{e.key} {e.self_cpu_time_total / total:.0%}" for e in others)
            print(f"| {name} | {share:.0%} | {count:.0f} | {top} |", flush=True)


def learning(args: argparse.Namespace) -> None:
    results: list[RunResult] = []
    names = [name for name in args.variants if name != "sbx_sac" or args.sbx]
    for env_id in args.envs:
        register_env_package(env_id)
        for seed in args.seeds:
            for name in names:
                model = VARIANTS[name].make(env_id, seed, **_hyperparams(env_id, args.device, args.setting, name))
                start = time.perf_counter()
                model.learn(args.steps)
                seconds = time.perf_counter() - start
                eval_env = Monitor(gym.make(env_id))
                eval_env.reset(seed=evaluation_seed(seed))
                mean, std = evaluate_policy(model, eval_env, n_eval_episodes=args.eval_episodes, deterministic=True)
                result = RunResult(
                    name, env_id, seed, args.steps, float(mean), float(std), args.steps / seconds, seconds
                )
                results.append(result)
                print(result_line(result), flush=True)
    print()
    print(summary_table(results))
    if args.out:
        write_csv(results, args.out)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mode", choices=["throughput", "profile", "learning"])
    parser.add_argument("--envs", nargs="+", default=["HalfCheetahBulletEnv-v0", "Pendulum-v1"])
    parser.add_argument(
        "--variants",
        nargs="+",
        default=["sb3_sac", "maxent_sac", "maxent_sac_plain", "maxent_sac_bf16"],
        choices=sorted(VARIANTS),
    )
    parser.add_argument("--setting", choices=sorted(SETTINGS), default="sb3", help="shared hyperparameters")
    parser.add_argument("--sbx", action="store_true", help="also run SBX's SAC (needs pip install sbx-rl)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--device", default="cpu", help="torch device of every variant: cpu (default) or cuda")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--warmup", type=int, default=1000, help="random steps before the timed ones")
    parser.add_argument("--steps", type=int, default=1000, help="timed env steps (throughput)/training steps")
    parser.add_argument("--updates", type=int, default=300, help="timed gradient steps alone (throughput)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--out", type=Path, help="write the learning results to this CSV file")
    args = parser.parse_args(argv)
    th.set_num_threads(args.threads)
    if args.sbx and "sbx_sac" not in args.variants:
        args.variants.append("sbx_sac")
    {"throughput": throughput, "profile": profile, "learning": learning}[args.mode](args)


if __name__ == "__main__":
    main()
