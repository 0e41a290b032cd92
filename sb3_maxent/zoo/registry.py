"""Register the package's algorithms, samplers and converters in rl_zoo3's registries.

After ``import sb3_maxent`` (which calls :func:`register`), rl_zoo3's own entry points know the
package's zoo keys::

    python -c "import sb3_maxent, rl_zoo3.train as t; t.train()" --algo sacd --env CartPole-v1 \\
        --conf-file zoo_configs/sacd.yml
"""

from __future__ import annotations

#: Zoo key -> class name in ``sb3_maxent`` (``sac_ere`` is MaxEntSAC with its ERE preset file).
ALGO_CLASSES: dict[str, str] = {
    "sacd": "SACD",
    "maxent_sac": "MaxEntSAC",
    "sac_ere": "MaxEntSAC",
    "soft_dqn": "SoftDQN",
    "dspg": "DSPG",
    "sql": "SQL",
}


def algo_class(key: str) -> type:
    import sb3_maxent

    return getattr(sb3_maxent, ALGO_CLASSES[key])


def register() -> None:
    """Add every zoo key to ``rl_zoo3.ALGOS``, ``HYPERPARAMS_SAMPLER`` and ``HYPERPARAMS_CONVERTER`` (idempotent)."""
    from rl_zoo3 import hyperparams_opt, utils

    from sb3_maxent.zoo.samplers import CONVERTERS, SAMPLERS

    for key in ALGO_CLASSES:
        utils.ALGOS[key] = algo_class(key)
        hyperparams_opt.HYPERPARAMS_SAMPLER[key] = SAMPLERS[key]
        hyperparams_opt.HYPERPARAMS_CONVERTER[key] = CONVERTERS[key]
