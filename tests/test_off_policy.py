"""The training template (sb3_maxent.common.off_policy): logging without per-step host syncs, and the split modules."""

import math
import os
import sys

import pytest
import torch as th
from helpers import tiny

from sb3_maxent import DSPG, SACD, SQL, MaxEntSAC, SoftDQN
from sb3_maxent.common.off_policy import MaxEntOffPolicyAlgorithm, log_means

th.set_num_threads(1)

MODELS = [
    (MaxEntSAC, "Pendulum-v1", {}),
    (MaxEntSAC, "Pendulum-v1", dict(entropy="tsallis", entropic_index=2.0)),
    (MaxEntSAC, "Pendulum-v1", dict(n_policies=2)),
    (DSPG, "Pendulum-v1", {}),
    (SQL, "Pendulum-v1", {}),
    (SACD, "CartPole-v1", {}),
    (SoftDQN, "CartPole-v1", {}),
]


def test_log_means_of_tensors_and_floats():
    logs = {
        "loss": [th.tensor(1.0), th.tensor([2.0]), th.tensor(6.0)],  # 0-dim and one-element tensors
        "alpha": [0.5, 1.5],
        "empty": [],
    }
    assert log_means(logs) == {"loss": pytest.approx(3.0), "alpha": pytest.approx(1.0)}
    assert all(isinstance(value, float) for value in log_means(logs).values())


class _HostReads:
    """Counts the Tensor methods that copy a value to the host (each one a device sync on a GPU).

    Reads inside ``torch.optim`` are left out: a non-fused Adam keeps its step count on the CPU by design (no
    device sync on a GPU either)."""

    NAMES = ("item", "tolist", "numpy", "__float__", "__int__", "__bool__")

    def __init__(self, monkeypatch):
        self.count = 0
        for name in self.NAMES:
            original = getattr(th.Tensor, name)
            monkeypatch.setattr(th.Tensor, name, self._counting(original))

    def _counting(self, original):
        def method(tensor, *args, **kwargs):
            caller = sys._getframe(1).f_code.co_filename
            self.count += f"torch{os.sep}optim{os.sep}" not in caller
            return original(tensor, *args, **kwargs)

        return method


@pytest.mark.parametrize("model_class, env_id, kwargs", MODELS)
def test_the_update_loop_reads_nothing_back_per_gradient_step(model_class, env_id, kwargs, monkeypatch):
    """train() reads its logs once: the host reads of 1 and of 12 gradient steps are the same number."""
    model = model_class("MlpPolicy", env_id, seed=0, **tiny(buffer_size=500, learning_starts=32), **kwargs)
    model.learn(40)  # a filled buffer, and the lazy first-step work done
    reads = _HostReads(monkeypatch)
    counts = []
    for steps in (1, 12):
        reads.count = 0
        model.train(gradient_steps=steps, batch_size=8)
        counts.append(reads.count)
    assert counts[0] == counts[1], counts
    assert counts[0] <= 2  # log_means' one transfer (and SB3's own logger, which reads no tensor)
    for key in ("critic_loss" if model_class is not SoftDQN else "loss", "ent_coef"):
        assert math.isfinite(model.logger.name_to_value[f"train/{key}"])


def test_the_template_is_split_along_its_seams():
    """Loading, the ensemble and the precision options live in their own modules (issue 20)."""
    from sb3_maxent.common.ensembles import PolicyEnsembleMixin
    from sb3_maxent.common.model_loading import SafeLoadingMixin

    assert issubclass(MaxEntOffPolicyAlgorithm, SafeLoadingMixin)
    assert issubclass(MaxEntOffPolicyAlgorithm, PolicyEnsembleMixin)
    own = set(vars(MaxEntOffPolicyAlgorithm))
    assert not own & {"load", "set_parameters", "load_replay_buffer", "predict", "_setup_ensemble"}
    for model_class in (MaxEntSAC, SACD, SoftDQN, SQL, DSPG):
        assert model_class.load.__func__ is SafeLoadingMixin.load.__func__


def test_distribution_checks_are_off_in_train_only():
    """train() skips torch.distributions' argument checks (host syncs); acting keeps them, so NaN weights still
    raise at the next action instead of acting silently."""
    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", seed=0, **tiny(buffer_size=500, learning_starts=32))
    model.learn(40)
    seen = []
    original = model._gradient_step

    def spy(*args, **kwargs):
        seen.append(th.distributions.Distribution._validate_args)
        return original(*args, **kwargs)

    model._gradient_step = spy
    model.train(gradient_steps=2, batch_size=8)
    assert seen == [False, False] and th.distributions.Distribution._validate_args
    with th.no_grad():
        model.actor.mu.weight.fill_(float("nan"))
    with pytest.raises(ValueError, match="constraint"):
        model.predict(model.env.reset(), deterministic=False)
