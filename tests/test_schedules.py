import math

import pytest
import torch as th

from sb3_maxent.common.schedules import AnnealedValue, parse_annealed
from sb3_maxent.common.temperature import Temperature, ent_coef_loss


@pytest.mark.parametrize("spec", [0.2, "0.2", 0.2 * 1, "2e-1"])
def test_constant(spec):
    schedule = parse_annealed(spec)
    assert schedule.is_constant
    assert schedule(1.0) == schedule(0.0) == pytest.approx(0.2)


def test_linear_over_whole_run():
    schedule = parse_annealed("lin_0.5_0.005")
    assert schedule(1.0) == pytest.approx(0.5)
    assert schedule(0.5) == pytest.approx(0.2525)  # halfway: (0.5 + 0.005) / 2
    assert schedule(0.0) == pytest.approx(0.005)


def test_linear_over_a_fraction_then_constant():
    schedule = parse_annealed("lin_1_0_0.5")
    assert schedule(0.75) == pytest.approx(0.5)  # a quarter of the run = half of the annealing window
    assert schedule(0.5) == pytest.approx(0.0)
    assert schedule(0.1) == pytest.approx(0.0)


def test_exponential():
    schedule = parse_annealed("exp_0.5_0.005")
    # geometric mean halfway: sqrt(0.5 * 0.005) = 0.05
    assert schedule(0.5) == pytest.approx(0.05)
    assert schedule(0.0) == pytest.approx(0.005)
    assert parse_annealed("exp_0.5_0.005_0.8")(0.2) == pytest.approx(0.005)


@pytest.mark.parametrize(
    "spec, message",
    [
        ("lin_0.5", "not understood"),
        ("cos_1_0", "not understood"),
        ("lin_a_b", "not understood"),
        ("exp_0.5_0", "positive"),
        ("lin_1_0_0", r"\(0, 1\]"),
        ("lin_1_0_1.5", r"\(0, 1\]"),
        ("lin_nan_0", "finite"),
    ],
)
def test_bad_schedule_strings(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_annealed(spec, "ent_coef")


def test_bad_schedule_types():
    with pytest.raises(TypeError):
        parse_annealed([0.1])
    with pytest.raises(TypeError):
        parse_annealed(True)


def test_ent_coef_loss_by_hand():
    # log alpha = log 2, entropies 1.0 and 0.2, target 0.5 -> mean(log2 * 0.5, log2 * -0.3) = 0.1 log 2
    log_alpha = th.tensor([math.log(2.0)], requires_grad=True)
    loss = ent_coef_loss(log_alpha, th.tensor([1.0, 0.2]), 0.5)
    assert loss.item() == pytest.approx(0.1 * math.log(2.0))
    loss.backward()
    assert log_alpha.grad.item() == pytest.approx(0.1)  # entropy above target on average -> alpha goes down


@pytest.mark.parametrize(
    "ent_coef, mode, start, end",
    [
        (0.1, "constant", 0.1, 0.1),
        ("auto", "auto", 1.0, None),
        ("auto_0.1", "auto", 0.1, None),
        ("lin_0.5_0.005", "annealed", 0.5, 0.005),
        ("exp_0.5_0.005", "annealed", 0.5, 0.005),
    ],
)
def test_temperature_modes(ent_coef, mode, start, end):
    temperature = Temperature(ent_coef, target_entropy=0.3, learning_rate=1e-3)
    assert temperature.mode == mode
    assert temperature.value(1.0).item() == pytest.approx(start)
    if end is not None:
        assert temperature.value(0.0).item() == pytest.approx(end)
        assert temperature.update(th.ones(4), 1.0) is None


@pytest.mark.parametrize("entropy, direction", [(2.0, -1), (0.0, 1)])
def test_auto_temperature_moves_towards_target(entropy, direction):
    temperature = Temperature("auto", target_entropy="lin_0.5_0.1", learning_rate=0.1)
    assert temperature.target_entropy(0.5) == pytest.approx(0.3)
    # entropy above the target lowers alpha; below it raises alpha
    for _ in range(5):
        assert temperature.update(th.full((8,), entropy), 1.0) is not None
    assert (temperature.value(1.0).item() - 1.0) * direction > 0.1


@pytest.mark.parametrize("bad", ["auto_0", "auto_-1", "auto_x", "autox", "-0.1", "lin_-1_0", "", None])
def test_bad_ent_coef(bad):
    with pytest.raises(ValueError):
        Temperature(bad, 0.0, learning_rate=1e-3)


def test_annealed_value_checks_kind():
    with pytest.raises(ValueError, match="kind"):
        AnnealedValue(1.0, 0.0, kind="cos")
