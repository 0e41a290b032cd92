"""Register the package's algorithms, samplers and converters in rl_zoo3's registries.

After ``import sb3_maxent.zoo`` (which calls :func:`register`; ``sb3-maxent`` does it), rl_zoo3's own entry
points know the package's zoo keys::

    python -c "import sb3_maxent.zoo, rl_zoo3.train as t; t.train()" --algo sacd --env CartPole-v1 \\
        --conf-file zoo_configs/sacd.yml
"""

from __future__ import annotations

from sb3_maxent.registry import ALGO_CLASSES, algo_class

__all__ = ["ALGO_CLASSES", "algo_class", "register"]


def register() -> None:
    """Add every zoo key to ``rl_zoo3.ALGOS``, ``HYPERPARAMS_SAMPLER`` and ``HYPERPARAMS_CONVERTER``, and the refusal
    of ``ParallelTrainCallback`` for models that are not SAC to the core's ``LEARN_CHECKS`` (idempotent)."""
    from rl_zoo3 import hyperparams_opt, utils

    from sb3_maxent.common.off_policy import LEARN_CHECKS
    from sb3_maxent.zoo.parallel_training import refuse_parallel_training
    from sb3_maxent.zoo.samplers import CONVERTERS, SAMPLERS

    for key in ALGO_CLASSES:
        utils.ALGOS[key] = algo_class(key)
        hyperparams_opt.HYPERPARAMS_SAMPLER[key] = SAMPLERS[key]
        hyperparams_opt.HYPERPARAMS_CONVERTER[key] = CONVERTERS[key]
    if refuse_parallel_training not in LEARN_CHECKS:
        LEARN_CHECKS.append(refuse_parallel_training)
