"""Train an agent with the zoo command and add it to the shipped agents (maintainers), or package one for the hub.

    python -m benchmarks.pretrained_build --algo sacd --env CartPole-v1 --seed 0
    python -m benchmarks.pretrained_build --from-run \
        docs/results/benchmark/HalfCheetahBulletEnv-v0/sac_per_ere/seed0_1000000.csv
    sb3-maxent package --algo sacd --env CartPole-v1 --pretrained -o hub/sacd-CartPole-v1

``build`` runs ``sb3-maxent train`` (the YAML entry of ``zoo_configs/``, no override unless
``--hyperparams``), evaluates the result over ``--eval-episodes`` deterministic episodes of an env
seeded with ``--eval-seed`` (the protocol :func:`sb3_maxent.pretrained.evaluate` repeats), and writes
the agent folder, its model card and its index entry with the checksum and the expected return.
``--from-run`` ships instead the final model that a finished benchmark run of a ``keep_model`` variant kept beside
its CSV (the zoo suite's 1M-step runs of the package's entries), with the runner's command for that run, by the
same evaluation.
"""

from __future__ import annotations

import argparse
import csv
import json
import platform
import shlex
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

import yaml

from sb3_maxent import pretrained


def _versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    import sb3_maxent

    return {
        "sb3_maxent": sb3_maxent.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "python": platform.python_version(),
    }


def tolerance_for(mean: float, std: float) -> float:
    """Allowed deviation of a re-evaluation: the larger of 10% of |mean|, one episode std, and 1."""
    return round(max(0.1 * abs(mean), std, 1.0), 2)


def model_card(algo: str, env_id: str, info: dict[str, Any], hyperparams: dict[str, Any]) -> str:
    """A README in the Hugging Face hub's format for SB3 models (YAML metadata, then text)."""
    from sb3_maxent.pretrained.hub import card_metadata

    metadata = card_metadata(info["class"], env_id, info["expected_return"], info["return_std"])
    return (
        "---\n"
        + yaml.safe_dump(metadata, sort_keys=False)
        + "---\n\n"
        + f"# {info['class']} ({algo}) on {env_id}\n\n"
        + f"Trained for {info['n_timesteps']} steps, seed {info['seed']}, with:\n\n"
        + f"```bash\n{info['command']}\n```\n\n"
        + f"Deterministic return over {info['eval_episodes']} episodes (env seed {info['eval_seed']}): "
        + f"**{info['expected_return']:.2f} ± {info['return_std']:.2f}**.\n\n"
        + "Load it in one line:\n\n"
        + "```python\nimport sb3_maxent.pretrained\n\n"
        + f'model = sb3_maxent.pretrained.load("{algo}", "{env_id}")\n```\n\n'
        + f"Hyperparameters (`config.yml`):\n\n```yaml\n{yaml.safe_dump(hyperparams, sort_keys=True)}```\n\n"
        + f"Library versions: {', '.join(f'{k} {v}' for k, v in info['versions'].items())}.\n"
    )


def build(
    algo: str, env_id: str, seed: int, overrides: list[str], eval_episodes: int, eval_seed: int
) -> dict[str, Any]:
    """Train the agent with the zoo command (``sb3-maxent train``, the entry of ``zoo_configs/``) and ship it."""
    import subprocess

    from sb3_maxent.zoo.agents import find_run

    command = ["train", "--algo", algo, "--env", env_id, "--seed", str(seed), "--eval-freq", "-1"]
    command += ["--eval-episodes", "0"] + (["--hyperparams", *overrides] if overrides else [])
    with tempfile.TemporaryDirectory() as logs:
        # the command itself, in its own process (this module sits below the command and never imports it)
        train = [sys.executable, "-m", "sb3_maxent.cli", *command, "-f", logs]
        if subprocess.run(train, check=False).returncode:  # noqa: S603 (our own command and arguments)
            raise SystemExit("training failed")
        run = find_run(logs, algo, env_id)
        staging = _staging(algo, env_id)
        shutil.copy(run / f"{env_id}.zip", staging / _model_name(algo, env_id))
        for name in ("config.yml", "vecnormalize.pkl"):
            if (run / env_id / name).is_file():
                shutil.copy(run / env_id / name, staging / name)
    # quoted: pastes into a shell as it is
    return _ship(staging, algo, env_id, seed, "sb3-maxent " + shlex.join(command), eval_episodes, eval_seed)


#: where a command that re-runs a kept run writes, so that it does not find the run's own CSV done
RERUN_OUT = "rerun"


def build_from_run(csv_path: Path, eval_episodes: int, eval_seed: int) -> dict[str, Any]:
    """Ship the model a finished benchmark run kept (a ``keep_model`` variant: ``benchmarks.run.model_file``) as
    its zoo entry's agent, so that a 1M-step run need not be trained again. The run is the one its record beside the
    CSV names (``benchmarks.run.run_record``), which must be a job of its suite's plan whose CSV this is; the agent's
    command is the runner's for that one run, into a fresh ``--out``; its ``config.yml`` is the entry the run trained
    (the variant's zoo entry at the run's budget); the model must have trained the run's steps."""
    from benchmarks.run import Job, model_file, plan, run_record
    from benchmarks.suites import SUITES
    from sb3_maxent.zoo.hyperparams import ConfigError, read_entry

    csv_path = Path(csv_path).resolve()
    record_path = csv_path.with_suffix(".json")
    fields = {"suite": str, "variant": str, "env_id": str, "seed": int, "steps": int}
    settings = {"eval_freq": int, "eval_episodes": int}
    try:
        record = json.loads(record_path.read_text())
        if not isinstance(record, dict) or set(record) != set(fields) | set(settings):
            raise ValueError(f"its fields must be {sorted(set(fields) | set(settings))}")
        if any(type(record[name]) is not kind for name, kind in {**fields, **settings}.items()):
            raise ValueError("its fields must be text (suite, variant, env_id) and integers")
        job = Job(**{name: record[name] for name in fields})
        if plan(job.suite, [job.env_id], [job.variant], [job.seed], job.steps) != [job]:
            raise ValueError("it is not a run of its suite's plan")
        with open(csv_path, newline="") as file:
            first = next(csv.DictReader(file))
        named = (first["suite"], first["variant"], first["env_id"], first["seed"], first["n_timesteps"])
    except (OSError, StopIteration, KeyError, TypeError, ValueError) as error:
        what = f"{type(error).__name__}: {error}"
        raise SystemExit(f"{csv_path}: not a finished run with a kept model and its record ({what})") from None
    if named != (job.suite, job.variant, job.env_id, str(job.seed), str(job.steps)):
        raise SystemExit(f"{csv_path}: its rows are of another run than its record {record_path.name} names")
    if len(csv_path.parents) < 3 or job.path(csv_path.parents[2]) != csv_path:  # <out>/<env>/<variant>/<run>.csv
        raise SystemExit(f"{csv_path}: not where the runner writes the run its record names")
    out = csv_path.parents[2]
    variant = SUITES[job.suite].variants[job.variant]
    if not variant.keep_model or variant.zoo_entry is None or variant.kwargs:
        raise SystemExit(f"{job.variant!r} of the {job.suite} suite keeps no model of an unchanged zoo entry")
    model = model_file(job, out)
    if not model.is_file() or run_record(job, out) != record_path:
        raise SystemExit(f"{csv_path}: the model its run kept, {model}, is missing")
    algo, conf_file = variant.zoo_entry
    try:
        entry = read_entry(conf_file, job.env_id) if conf_file is not None else {}
    except ConfigError as error:
        raise SystemExit(f"the {algo} entry for {job.env_id}: {error}") from None
    if entry.get("normalize"):  # the runner never normalizes: the agent would lack its statistics
        raise SystemExit(f"the {algo} entry for {job.env_id} normalizes, which the runner's runs do not")
    staging = _staging(algo, job.env_id)
    shutil.copy(model, staging / _model_name(algo, job.env_id))
    config = {job.env_id: {**entry, "n_timesteps": job.steps}}
    (staging / "config.yml").write_text(yaml.safe_dump(config, sort_keys=True))
    command = ["python", "-m", "benchmarks.run", "--suite", job.suite, "--variants", job.variant]
    command += ["--envs", job.env_id, "--seeds", str(job.seed), "--steps", str(job.steps)]
    command += ["--eval-freq", str(record["eval_freq"]), "--eval-episodes", str(record["eval_episodes"])]
    command += ["--out", RERUN_OUT]
    return _ship(staging, algo, job.env_id, job.seed, shlex.join(command), eval_episodes, eval_seed, job.steps)


def _model_name(algo: str, env_id: str) -> str:
    return f"{algo}-{env_id}.zip"


def _staging(algo: str, env_id: str) -> Path:
    """An empty folder beside the agent's, where the new agent is made; :func:`_ship` swaps it in once it has been
    evaluated, so a build that fails leaves the shipped agent and the index as they were."""
    staging = pretrained.AGENTS_DIR / algo / f".{env_id}.new"
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir(parents=True)
    return staging


def _ship(
    staging: Path,
    algo: str,
    env_id: str,
    seed: int,
    command: str,
    eval_episodes: int,
    eval_seed: int,
    trained_steps: int | None = None,
) -> dict[str, Any]:
    """Evaluate the agent made in ``staging`` as :func:`sb3_maxent.pretrained.evaluate` will, write its model card
    and records there, and only then put it in the agent's folder and the index. ``trained_steps``: the model must
    have trained at least these steps (the kept model of a run that reached its budget)."""
    from sb3_maxent.registry import ALGO_CLASSES, algo_class
    from sb3_maxent.zoo.hyperparams import read_entry

    folder_name = f"{algo}/{env_id}"
    model_name = _model_name(algo, env_id)
    info: dict[str, Any] = {
        "algo": algo,
        "env_id": env_id,
        "class": ALGO_CLASSES[algo],
        "folder": folder_name,
        "model": model_name,
        "sha256": pretrained.sha256(staging / model_name),
        "seed": seed,
        "command": command,
        "eval_episodes": eval_episodes,
        "eval_seed": eval_seed,
        "versions": _versions(),
    }
    # the protocol of pretrained.evaluate, on the files (the agent is not in the index yet)
    env = pretrained.env_for(staging, env_id, seed=eval_seed)
    model = algo_class(algo).load(staging / model_name, env=env)
    if trained_steps is not None and model.num_timesteps < trained_steps:
        env.close()
        shutil.rmtree(staging)
        raise SystemExit(f"{model_name} trained {model.num_timesteps} steps, not its run's {trained_steps}")
    mean, std = pretrained.mean_return(model, env, eval_episodes)
    hyperparams = read_entry(staging / "config.yml", env_id) if (staging / "config.yml").is_file() else {}
    info.update(
        expected_return=round(mean, 2),
        return_std=round(std, 2),
        tolerance=tolerance_for(mean, std),
        n_timesteps=int(dict(hyperparams).get("n_timesteps", 0)),
    )
    (staging / "command.txt").write_text(info["command"] + "\n")
    (staging / "versions.json").write_text(json.dumps(info["versions"], indent=2) + "\n")
    results = {"mean_reward": mean, "std_reward": std, "n_eval_episodes": eval_episodes, "eval_seed": eval_seed}
    (staging / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    (staging / "README.md").write_text(model_card(algo, env_id, info, hyperparams))
    folder = pretrained.AGENTS_DIR / folder_name
    if folder.exists():
        shutil.rmtree(folder)
    staging.rename(folder)
    agents = pretrained.index()
    agents[f"{algo}/{env_id}"] = info
    pretrained.INDEX_FILE.write_text(json.dumps(agents, indent=2, sort_keys=True) + "\n")
    return info


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo")
    parser.add_argument("--env")
    parser.add_argument(
        "--from-run",
        type=Path,
        metavar="CSV",
        help="ship the model this finished benchmark run kept (its CSV), instead of training (no --algo, --env)",
    )
    parser.add_argument("--seed", type=int, help="the training seed (default 0)")
    parser.add_argument("--hyperparams", nargs="*", default=[])
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--eval-seed", type=int, default=1000)
    args = parser.parse_args(argv)
    if args.from_run is not None:
        if args.algo or args.env or args.hyperparams or args.seed is not None:
            parser.error("--from-run takes the run's algorithm, env, seed and settings: no --algo, --env, --seed or "
                         "--hyperparams")  # fmt: skip
        info = build_from_run(args.from_run, args.eval_episodes, args.eval_seed)
    elif args.algo and args.env:
        seed = 0 if args.seed is None else args.seed
        info = build(args.algo, args.env, seed, args.hyperparams, args.eval_episodes, args.eval_seed)
    else:
        parser.error("give --algo and --env, or --from-run")
    print(json.dumps(info, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
