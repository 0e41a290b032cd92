"""The benchmark's suites as data: tasks, budgets, variants, and the scores that normalise each task.

A suite is a dict of tasks (env id -> steps), variants (name -> how to build the model for a task), the
default seeds, the baseline the probability of improvement is taken against, and the reference scores
(score 1 after normalisation). ``python -m benchmarks.run`` runs them, ``python -m benchmarks.report``
aggregates them.

Normalisation rule (stated on the results page): ``(return - random) / (reference - random)``, where
``random`` is the mean return of the uniform random policy over 100 episodes (measured by
``python -m benchmarks.report --random-scores``, stored in ``docs/results/benchmark/random_scores.csv``)
and ``reference`` is rl-baselines3-zoo's published score in its ``benchmark.md``: SAC at 1M steps for the
PyBullet tasks, DQN at its budget for the discrete tasks (LunarLander-v2 for LunarLander-v3, the same
dynamics). The Atari suite uses the field's human-normalised score instead: published random and human scores
(``Suite.random`` and ``Suite.reference``), DQN Zoo's (google-deepmind/dqn_zoo, ``dqn_zoo/atari_data.py``).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rl_zoo3
from sb3_contrib import QRDQN
from stable_baselines3 import DQN, SAC

from sb3_maxent import DSPG, SACD, SQL, EREReplayBuffer, MaxEntSAC, PrioritizedEREReplayBuffer, SoftDQN
from sb3_maxent.zoo.hyperparams import load_hyperparams

#: rl_zoo3's SAC values for the PyBullet tasks (``hyperparams/sac.yml``, ``pybullet-defaults``), the same for every
#: variant, with ``learning_starts`` 10k as the zoo has it. Two changes, stated on the results page: networks
#: [64, 64] instead of [400, 300] (a 2-core CPU runs [400, 300] about 4x slower), and no gSDE (DSPG, SQL and the
#: sampled Tsallis estimate need the plain Gaussian actor, so every variant drops it).
PYBULLET_COMMON: dict[str, Any] = {
    "learning_rate": 7.3e-4,
    "buffer_size": 300_000,
    "batch_size": 256,
    "ent_coef": "auto",
    "gamma": 0.98,
    "tau": 0.02,
    "train_freq": 8,
    "gradient_steps": 8,
    "learning_starts": 10_000,
    "policy_kwargs": {"net_arch": [64, 64]},
}

RL_ZOO_HYPERPARAMS = Path(rl_zoo3.__file__).parent / "hyperparams"

#: the runner's results folder (``--out``): ``<env>/<variant>/seed<k>_<steps>.csv``, read by the reports
RESULTS_DIR = Path("docs/results/benchmark")

#: The env of an Atari suite, as the zoo's Atari entries name it: SB3's ``AtariWrapper`` (no-op starts, 4-frame
#: skip with max-pooling, a life lost ends a training episode, FIRE on reset, 84x84 grey frames, rewards clipped to
#: their sign) and a stack of the last 4 frames. The ``NoFrameskip-v4`` games cap an episode at 108k frames (27k
#: steps, 30 minutes of play) and repeat no action at random.
ATARI_WRAPPER = "stable_baselines3.common.atari_wrappers.AtariWrapper"
ATARI_FRAME_STACK = 4


@dataclass(frozen=True)
class Variant:
    """One row of a suite: the algorithm class and how its constructor arguments are made for a task."""

    algo_class: type
    #: constructor arguments over the suite's common ones (PyBullet)
    kwargs: dict[str, Any] = field(default_factory=dict)
    #: or: (zoo key, YAML file or None for the package's zoo_configs) whose entry for the task is used
    zoo_entry: tuple[str, Path | None] | None = None
    #: what its paper promises against the suite's baseline, and the measure that tests it ("final" return or "auc",
    #: the mean of the learning curve, for claims about learning faster); the report's verdict reads them
    claim: str = ""
    claim_measure: str = "final"
    #: the run's final model is saved beside its CSV (``run.model_file``), for the pretrained agent built from the
    #: run (``benchmarks.pretrained_build --from-run``): a 1M-step run is not trained twice
    keep_model: bool = False

    def hyperparams(self, env_id: str, common: dict[str, Any], atari: bool = False) -> dict[str, Any]:
        """Constructor arguments for ``env_id`` (``n_timesteps`` and ``n_envs`` removed: the suite sets the budget).

        A zoo entry is read as the zoo reads it (its ``atari`` key for an Atari game without an entry of its own),
        and ``kwargs`` then override it: the suite's stated changes to the entry. On an Atari suite the entry's
        ``env_wrapper`` and ``frame_stack`` must be the env the runner builds (SB3's ``AtariWrapper``, 4 frames)
        and are dropped.
        """
        if self.zoo_entry is None:
            return copy.deepcopy({**common, **self.kwargs})  # a fresh copy: SB3's SAC writes into its policy_kwargs
        key, conf_file = self.zoo_entry
        params = load_hyperparams(key, env_id, conf_file=conf_file, is_atari=atari)
        for name in ("n_timesteps", "n_envs", "normalize"):
            params.pop(name, None)
        if atari:
            wrapper, frames = params.pop("env_wrapper", None), params.pop("frame_stack", None)
            if wrapper not in (ATARI_WRAPPER, [ATARI_WRAPPER]) or frames != ATARI_FRAME_STACK:
                raise ValueError(
                    f"the {key} entry for {env_id} wraps the env in {wrapper} with frame_stack {frames}; the Atari "
                    f"suite's env is {ATARI_WRAPPER} with {ATARI_FRAME_STACK} frames"
                )
        return {**params, **copy.deepcopy(self.kwargs)}


@dataclass(frozen=True)
class Suite:
    tasks: dict[str, int]  # env id -> steps per run
    variants: dict[str, Variant]
    seeds: dict[str, list[int]]  # env id -> default seeds
    baseline: str
    reference: dict[str, float]  # env id -> the zoo's published score (normalised score 1)
    reference_label: str
    common: dict[str, Any] = field(default_factory=dict)
    #: the order the issue asks for: each part is a finished comparison before the next starts
    parts: list[list[str]] = field(default_factory=list)
    #: variants whose runs belong to another suite (variant -> that suite), which holds the same Variant at the same
    #: common settings and budgets: their jobs run as that suite's and their CSVs serve both, never run twice
    borrowed: dict[str, str] = field(default_factory=dict)
    #: Atari games, built as :data:`ATARI_WRAPPER` says (the runner builds them; the entries' wrappers are checked)
    atari: bool = False
    #: published random-policy scores (env id -> score 0) used instead of the measured ones
    #: (``random_scores.csv``), where a task's normalisation is the field's own (Atari's human-normalised score)
    random: dict[str, float] = field(default_factory=dict)
    #: steps between evaluations, where ``--eval-freq`` does not say (part of a checkpoint's identity)
    eval_freq: int = 5000
    #: variants run on some of the tasks only (variant -> those tasks); the others run on every task
    variant_tasks: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def runs_on(self, name: str, env_id: str) -> bool:
        """Whether variant ``name`` has runs on ``env_id``."""
        return env_id in self.variant_tasks.get(name, (env_id,))

    def hyperparams(self, name: str, env_id: str) -> dict[str, Any]:
        """Variant ``name``'s constructor arguments on ``env_id`` at this suite's settings."""
        return self.variants[name].hyperparams(env_id, self.common, atari=self.atari)

    def lender(self, name: str) -> str | None:
        """The suite that runs (and owns the CSVs of) variant ``name``, or None when it is this suite's own."""
        return self.borrowed.get(name)


SUITES: dict[str, Suite] = {
    "pybullet": Suite(
        tasks={
            "HalfCheetahBulletEnv-v0": 100_000,
            "HopperBulletEnv-v0": 100_000,
            "Walker2DBulletEnv-v0": 100_000,
            "AntBulletEnv-v0": 100_000,
        },
        variants={
            "SB3 SAC": Variant(SAC),
            "MaxEntSAC ERE": Variant(
                MaxEntSAC,
                {"replay_buffer_class": EREReplayBuffer},
                claim="emphasizing recent experience learns faster than uniform replay (Wang & Ross 2019)",
                claim_measure="auc",
            ),
            "MaxEntSAC PER+ERE": Variant(
                MaxEntSAC,
                {"replay_buffer_class": PrioritizedEREReplayBuffer},
                claim="ERE with prioritized sampling learns faster still (Wang & Ross 2019); tested here, as ERE "
                "is, against uniform replay",
                claim_measure="auc",
            ),
            "MaxEntSAC Tsallis q=2": Variant(
                MaxEntSAC,
                {"entropy": "tsallis", "entropic_index": 2.0},
                claim="a Tsallis entropy (q = 2 here) can beat Shannon's SAC (Lee et al. 2020, TAC)",
            ),
            "SQL": Variant(
                SQL,
                {"ent_coef": 0.1},
                claim="soft Q-learning with an amortised sampler learns as well as an actor-critic (Haarnoja et al. "
                "2017 compare it with DDPG; SAC's paper later found SAC ahead of it)",
            ),
            "DSPG": Variant(DSPG, {}, claim="deep soft policy gradient matches or beats SAC (Shi et al. 2019)"),
            "DSPG + baseline": Variant(
                DSPG, {"baseline": True}, claim="DSPG with a state-value baseline (less variance) matches or beats SAC"
            ),
            # issue 21: mixed precision should not change what is learned (MaxEntSAC at fp32 is SB3's SAC to 1e-5).
            # The verdict's rule tests for a difference, so the claim it can bear is the weaker one: "learns what
            # float32 learns" would need an equivalence test with a stated margin (e.g. TOST on the normalised score)
            "MaxEntSAC bf16": Variant(
                MaxEntSAC,
                {"precision": "bf16"},
                claim="bfloat16 mixed precision is not told apart from float32 at this budget (issue 21; not a test "
                "of equivalence, which would need a stated margin)",
            ),
        },
        seeds={
            env_id: [0, 1, 2, 3, 4]
            for env_id in ("HalfCheetahBulletEnv-v0", "HopperBulletEnv-v0", "Walker2DBulletEnv-v0", "AntBulletEnv-v0")
        },
        baseline="SB3 SAC",
        # rl-baselines3-zoo benchmark.md, SAC, 1M steps
        reference={
            "HalfCheetahBulletEnv-v0": 2792.2,
            "HopperBulletEnv-v0": 2603.5,
            "Walker2DBulletEnv-v0": 2292.3,
            "AntBulletEnv-v0": 3073.1,
        },
        reference_label="rl-baselines3-zoo's SAC at 1M steps",
        common=PYBULLET_COMMON,
        parts=[
            ["SB3 SAC", "MaxEntSAC ERE", "MaxEntSAC PER+ERE"],
            ["SQL", "MaxEntSAC Tsallis q=2", "DSPG", "DSPG + baseline"],
            ["MaxEntSAC bf16"],
        ],
    ),
    "discrete": Suite(
        tasks={"CartPole-v1": 50_000, "Acrobot-v1": 100_000, "LunarLander-v3": 200_000},
        variants={
            "DQN": Variant(DQN, zoo_entry=("dqn", RL_ZOO_HYPERPARAMS / "dqn.yml")),
            "QR-DQN": Variant(QRDQN, zoo_entry=("qrdqn", RL_ZOO_HYPERPARAMS / "qrdqn.yml")),
            "SACD": Variant(
                SACD,
                zoo_entry=("sacd", None),
                claim="discrete SAC is competitive with DQN (Christodoulou 2019, on Atari at 100k steps)",
            ),
            "SoftDQN": Variant(
                SoftDQN,
                zoo_entry=("soft_dqn", None),
                claim="soft Q-learning learns as well as DQN (Haarnoja et al. 2017)",
            ),
        },
        seeds={"CartPole-v1": [0, 1, 2, 3, 4], "Acrobot-v1": [0, 1, 2, 3, 4], "LunarLander-v3": [0, 1, 2]},
        baseline="DQN",
        # rl-baselines3-zoo benchmark.md, DQN (CartPole 50k steps, Acrobot 100k, LunarLander-v2 100k)
        reference={"CartPole-v1": 500.0, "Acrobot-v1": -76.6, "LunarLander-v3": 154.4},
        reference_label="rl-baselines3-zoo's DQN at its budget",
        parts=[["DQN", "QR-DQN", "SACD", "SoftDQN"]],
    ),
    # issue 21: is mixed precision told apart from float32 (a test of a difference, not of equivalence)? SB3's SAC
    # defaults ([256, 256], batch 256, one gradient step per env step, the zoo's learning rate 1e-3), the setting of
    # docs/guide/performance.md's speed table. MaxEntSAC at float32 is SB3's SAC to 1e-5, so SB3's SAC is the float32
    # row.
    "precision": Suite(
        tasks={"Pendulum-v1": 20_000},
        variants={
            "SB3 SAC": Variant(SAC),
            "MaxEntSAC bf16": Variant(
                MaxEntSAC,
                {"precision": "bf16"},
                claim="bfloat16 mixed precision is not told apart from float32 at this budget (issue 21; not a test "
                "of equivalence, which would need a stated margin)",
            ),
        },
        seeds={"Pendulum-v1": [0, 1, 2, 3, 4]},
        baseline="SB3 SAC",
        # rl-baselines3-zoo benchmark.md, SAC, 20k steps
        reference={"Pendulum-v1": -157.0},
        reference_label="rl-baselines3-zoo's SAC at 20k steps",
        common={"learning_rate": 1e-3},
        parts=[["SB3 SAC", "MaxEntSAC bf16"]],
    ),
}

# issue 21 on PyBullet: is bf16 told apart from float32 on two tasks, at 5 seeds? At the PyBullet suite's
# setting, whose runs these are (borrowed: SB3 SAC's are part 1's, bf16's part 3's on these two tasks), so no run is
# made twice; this suite's verdict waits for these two tasks only.
SUITES["precision_pybullet"] = Suite(
    tasks={env_id: SUITES["pybullet"].tasks[env_id] for env_id in ("HalfCheetahBulletEnv-v0", "HopperBulletEnv-v0")},
    variants={
        **{name: SUITES["pybullet"].variants[name] for name in ("SB3 SAC", "MaxEntSAC bf16")},
        # the float32 row of the same code, which isolates the precision: it showed that the bf16 runs' lead over
        # SB3's SAC came from bf16 (a policy density computed in bfloat16, since fixed; docs/guide/performance.md)
        "MaxEntSAC fp32": Variant(
            MaxEntSAC,
            {},
            claim="MaxEntSAC at float32 computes SB3's SAC updates (to 1e-5 in tests/test_maxent_sac.py), so it should "
            "not be told apart from SB3's SAC (not a test of equivalence)",
        ),
    },
    seeds={env_id: [0, 1, 2, 3, 4] for env_id in ("HalfCheetahBulletEnv-v0", "HopperBulletEnv-v0")},
    baseline="SB3 SAC",
    reference={
        env_id: SUITES["pybullet"].reference[env_id] for env_id in ("HalfCheetahBulletEnv-v0", "HopperBulletEnv-v0")
    },
    reference_label=SUITES["pybullet"].reference_label,
    common=PYBULLET_COMMON,
    parts=[["SB3 SAC", "MaxEntSAC bf16", "MaxEntSAC fp32"]],
    borrowed={"SB3 SAC": "pybullet", "MaxEntSAC bf16": "pybullet"},
)

# issue 18: does the tuner earn its place? The best entry of the 30-trial study of sac_ere on HalfCheetah (trials of
# 50k steps, docs/guide/zoo.md; written by ``sb3-maxent export``) against the default it started from, the PyBullet
# suite's own "MaxEntSAC ERE" (borrowed: its runs are part 1's), at the grid's budget of 100k steps and 5 seeds.
#: the exported entry (its ``n_timesteps``, the study's 50k, is dropped: the suite sets the budget)
TUNED_SAC_ERE = Path(__file__).parent / "tuned" / "sac_ere-HalfCheetahBulletEnv-v0-50k-v2.yml"
SUITES["tuning"] = Suite(
    tasks={"HalfCheetahBulletEnv-v0": SUITES["pybullet"].tasks["HalfCheetahBulletEnv-v0"]},
    variants={
        "MaxEntSAC ERE": SUITES["pybullet"].variants["MaxEntSAC ERE"],
        "MaxEntSAC ERE tuned": Variant(
            MaxEntSAC,
            zoo_entry=("sac_ere", TUNED_SAC_ERE),
            claim="the tuned entry (best of 30 trials of 50k steps) beats the default it was tuned from",
        ),
    },
    seeds={"HalfCheetahBulletEnv-v0": [0, 1, 2, 3, 4]},
    baseline="MaxEntSAC ERE",
    reference={"HalfCheetahBulletEnv-v0": SUITES["pybullet"].reference["HalfCheetahBulletEnv-v0"]},
    reference_label=SUITES["pybullet"].reference_label,
    common=PYBULLET_COMMON,
    parts=[["MaxEntSAC ERE", "MaxEntSAC ERE tuned"]],
    borrowed={"MaxEntSAC ERE": "pybullet"},
)

# issue 18: the SACD paper's own claim, on Atari at 100k steps (400k frames). Pong, which the issue names, and two
# more of the paper's 20 games, whose episodes end whatever a deterministic policy does (the opponent or the aliens
# score; Breakout's FIRE on reset relaunches the ball), so an evaluation of 10 episodes stays short. SACD runs the
# paper's settings (zoo_configs/sacd.yml) but the package's target entropy (0.5 log|A|, not 0.98); DQN runs rl_zoo3's
# Atari entry with one change: its warm-up of 100k steps would leave nothing to learn from at this budget, so it
# starts learning at 20k steps, as SACD does. Scores are human-normalised, the Atari rule: 0 is the random and 1 the
# human score, DQN Zoo's values (google-deepmind/dqn_zoo, dqn_zoo/atari_data.py: a uniform random agent and a
# professional human tester, episodes capped at 108k frames, up to 30 no-op starts). These are not Mnih et al. 2015's
# table, whose random scores are the same but whose human scores differ (Pong 9.3, Breakout 31.8, Space Invaders
# 1652).
ATARI_GAMES = ("PongNoFrameskip-v4", "BreakoutNoFrameskip-v4", "SpaceInvadersNoFrameskip-v4")
SUITES["atari"] = Suite(
    tasks=dict.fromkeys(ATARI_GAMES, 100_000),
    variants={
        "DQN": Variant(DQN, {"learning_starts": 20_000}, zoo_entry=("dqn", RL_ZOO_HYPERPARAMS / "dqn.yml")),
        "SACD": Variant(
            SACD,
            zoo_entry=("sacd", None),
            claim="discrete SAC is competitive with the DQN family on Atari at 100k steps (Christodoulou 2019, "
            "against Rainbow)",
        ),
    },
    seeds={env_id: [0, 1, 2] for env_id in ATARI_GAMES},
    baseline="DQN",
    reference={"PongNoFrameskip-v4": 14.6, "BreakoutNoFrameskip-v4": 30.5, "SpaceInvadersNoFrameskip-v4": 1668.7},
    reference_label="the human score (DQN Zoo's atari_data.py)",
    random={"PongNoFrameskip-v4": -20.7, "BreakoutNoFrameskip-v4": 1.7, "SpaceInvadersNoFrameskip-v4": 148.0},
    parts=[["DQN", "SACD"]],
    atari=True,
)

# issue 53: the package's own zoo entries trained to their own budget (1M steps, the zoo's [400, 300] nets and gSDE),
# as a user trains them: PER+ERE (zoo_configs/sac_per_ere.yml) on the four tasks, beside rl_zoo3's own SAC entry (the
# same values; hyperparams/sac.yml) on HalfCheetah and Hopper, then ERE (zoo_configs/sac_ere.yml). One seed per task
# first, as the zoo publishes; docs/results/zoo_benchmark.md (``python -m benchmarks.zoo_report``) is their table.
ZOO_TASKS = ("HalfCheetahBulletEnv-v0", "HopperBulletEnv-v0", "Walker2DBulletEnv-v0", "AntBulletEnv-v0")
PACKAGE_ZOO_CONFIGS = Path(__file__).resolve().parent.parent / "zoo_configs"
SUITES["zoo"] = Suite(
    tasks=dict.fromkeys(ZOO_TASKS, 1_000_000),
    variants={
        "sac_per_ere": Variant(
            MaxEntSAC,
            zoo_entry=("sac_per_ere", PACKAGE_ZOO_CONFIGS / "sac_per_ere.yml"),
            keep_model=True,
            claim="the package's PER+ERE entry reaches rl-baselines3-zoo's SAC score in 1M steps",
        ),
        "SB3 SAC (zoo entry)": Variant(SAC, zoo_entry=("sac", RL_ZOO_HYPERPARAMS / "sac.yml")),
        "sac_ere": Variant(
            MaxEntSAC,
            zoo_entry=("sac_ere", PACKAGE_ZOO_CONFIGS / "sac_ere.yml"),
            keep_model=True,
            claim="the package's ERE entry reaches rl-baselines3-zoo's SAC score in 1M steps",
        ),
    },
    seeds={env_id: [0] for env_id in ZOO_TASKS},
    baseline="SB3 SAC (zoo entry)",
    reference=dict(SUITES["pybullet"].reference),
    reference_label=SUITES["pybullet"].reference_label,
    parts=[["sac_per_ere", "SB3 SAC (zoo entry)"], ["sac_ere"]],
    eval_freq=10_000,
    variant_tasks={"SB3 SAC (zoo entry)": ("HalfCheetahBulletEnv-v0", "HopperBulletEnv-v0")},
)

#: published numbers shown beside ours: env -> algo -> (return, budget), from rl-baselines3-zoo's benchmark.md
#: unless ``PUBLISHED_SOURCE`` names another source for the task
PUBLISHED: dict[str, dict[str, tuple[float, str]]] = {
    "HalfCheetahBulletEnv-v0": {"SAC": (2792.2, "1M"), "TD3": (2821.6, "1M"), "TQC": (3675.3, "1M")},
    "HopperBulletEnv-v0": {"SAC": (2603.5, "1M"), "TD3": (2681.6, "1M"), "TQC": (2662.4, "1M")},
    "Walker2DBulletEnv-v0": {"SAC": (2292.3, "1M"), "TD3": (2213.7, "1M"), "TQC": (2508.9, "1M")},
    "AntBulletEnv-v0": {"SAC": (3073.1, "1M"), "TD3": (3300.0, "1M"), "TQC": (3456.7, "1M")},
    "CartPole-v1": {"DQN": (500.0, "50k"), "QR-DQN": (500.0, "50k")},
    "Acrobot-v1": {"DQN": (-76.6, "100k"), "QR-DQN": (-69.1, "100k")},
    "LunarLander-v3": {"DQN": (154.4, "100k, v2"), "QR-DQN": (70.2, "100k, v2")},
    "Pendulum-v1": {"SAC": (-157.0, "20k"), "TD3": (-151.9, "20k")},
    "PongNoFrameskip-v4": {"SACD": (-20.98, "100k")},
    "BreakoutNoFrameskip-v4": {"SACD": (0.7, "100k")},
    "SpaceInvadersNoFrameskip-v4": {"SACD": (160.8, "100k")},
}
#: where a task's published numbers come from, where that is not rl-baselines3-zoo's benchmark.md
PUBLISHED_SOURCE: dict[str, str] = dict.fromkeys(ATARI_GAMES, "Christodoulou 2019, SAC-Discrete's score table")


def check_borrowed(suite: Suite) -> None:
    """Raise a ``ValueError`` unless every borrowed variant is the lender's own, at the same settings and budgets."""
    for name, lender_name in suite.borrowed.items():
        lender = SUITES[lender_name]
        same = lender.variants.get(name) is suite.variants[name] and lender.common == suite.common
        if not same or any(lender.tasks.get(env_id) != steps for env_id, steps in suite.tasks.items()):
            raise ValueError(f"variant {name!r} is borrowed from suite {lender_name!r} at other settings or budgets")


def variant_names(suite: Suite, requested: list[str] | None) -> list[str]:
    """The requested variants in the suite's run order (its parts), or all of them."""
    ordered = [name for part in suite.parts for name in part] + [
        name for name in suite.variants if not any(name in part for part in suite.parts)
    ]
    if requested:
        unknown = sorted(set(requested) - set(suite.variants))
        if unknown:
            raise ValueError(f"unknown variants {unknown}; the suite has {list(suite.variants)}")
        return [name for name in ordered if name in requested]
    return ordered
