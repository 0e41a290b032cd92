"""Zoo-style hyperparameter files and commands, on rl_zoo3 (the ``[zoo]`` extra).

Importing this package registers the package's algorithms in rl_zoo3's registries (``ALGOS``,
``HYPERPARAMS_SAMPLER``, ``HYPERPARAMS_CONVERTER``); ``import sb3_maxent`` alone does not load rl_zoo3.
"""

try:
    import optuna  # noqa: F401
    import rl_zoo3  # noqa: F401
except ImportError as error:  # the algorithms work without the zoo; the commands need it
    raise ImportError(f"the zoo commands need the [zoo] extra ({error}): pip install 'sb3_maxent[zoo]'") from error

from sb3_maxent.zoo.registry import register

register()
