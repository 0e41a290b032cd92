"""Each loss against a case computed by hand with small tensors."""

import math

import numpy as np
import pytest
import torch as th
import torch.nn.functional as F

from sb3_maxent.common.entropies import shannon_categorical
from sb3_maxent.common.losses import (
    actor_loss,
    critic_loss,
    discrete_actor_loss,
    discrete_soft_target,
    soft_target,
)


def test_discrete_soft_target_by_hand():
    # One transition, 2 actions, 2 target critics, alpha = 0.5, gamma = 0.9.
    # pi(.|s') = (0.25, 0.75); min over critics: (min(1, 2), min(4, 3)) = (1, 3)
    # V(s') = 0.25 (1 - 0.5 log 0.25) + 0.75 (3 - 0.5 log 0.75)   (the paper's form, Shannon entropy)
    probs = th.tensor([[0.25, 0.75]])
    q_target = th.tensor([[[1.0, 4.0], [2.0, 3.0]]])  # (B=1, N=2, A=2)
    v_next = 0.25 * (1 - 0.5 * math.log(0.25)) + 0.75 * (3 - 0.5 * math.log(0.75))
    for done, expected in [(0.0, 1.0 + 0.9 * v_next), (1.0, 1.0)]:
        target = discrete_soft_target(
            rewards=th.tensor([[1.0]]),
            dones=th.tensor([[done]]),
            discounts=0.9,
            next_probs=probs,
            next_q_values_target=q_target,
            next_entropy=shannon_categorical(probs.log()),
            ent_coef=th.tensor([0.5]),
        )
        assert target.shape == (1, 1)
        assert target.item() == pytest.approx(expected)


def test_discrete_soft_target_per_sample_discounts():
    log_probs = th.log_softmax(th.tensor([[0.0, -1e4], [0.0, -1e4]]), dim=-1)
    q = th.tensor([[[2.0, 0.0]], [[2.0, 0.0]]])  # one critic
    entropy = shannon_categorical(log_probs)
    target = discrete_soft_target(
        th.zeros(2, 1), th.zeros(2, 1), th.tensor([[0.5], [0.25]]), log_probs.exp(), q, entropy, 1.0
    )
    assert target.flatten().tolist() == pytest.approx([1.0, 0.5])


def test_discrete_soft_target_shape_errors():
    half = th.ones(1, 2) / 2
    with pytest.raises(ValueError, match="next_q_values_target"):
        discrete_soft_target(th.zeros(1, 1), th.zeros(1, 1), 0.9, half, th.zeros(1, 3), th.zeros(1), 0.1)
    with pytest.raises(ValueError, match="rewards"):
        discrete_soft_target(th.zeros(1), th.zeros(1, 1), 0.9, half, th.zeros(1, 2, 2), th.zeros(1), 0.1)
    with pytest.raises(ValueError, match="next_entropy"):
        discrete_soft_target(th.zeros(1, 1), th.zeros(1, 1), 0.9, half, th.zeros(1, 2, 2), th.zeros(1, 1), 0.1)


def test_critic_loss_by_hand():
    # two samples, two critics; y = (1, 2); Q1 = (2, 2), Q2 = (1, 4)
    # critic 1: mean((1)^2, 0^2) = 0.5 ; critic 2: mean(0^2, 2^2) = 2 ; loss = 0.5 * 2.5 = 1.25
    current = th.tensor([[2.0, 1.0], [2.0, 4.0]], requires_grad=True)
    target = th.tensor([[1.0], [2.0]])
    loss, td = critic_loss(current, target)
    assert loss.item() == pytest.approx(1.25)
    assert td.tolist() == [[1.0, 0.0], [0.0, 2.0]]
    # equal to SB3 SAC's 0.5 * sum_i mse(q_i, y)
    sb3 = 0.5 * sum(F.mse_loss(current[:, i : i + 1], target) for i in range(2))
    assert loss.item() == pytest.approx(sb3.item())
    # importance weights (0.5, 1): critic 1 mean(0.5, 0) = 0.25; critic 2 mean(0, 4) = 2 -> 1.125
    weighted, _ = critic_loss(current, target, weights=th.tensor([[0.5], [1.0]]))
    assert weighted.item() == pytest.approx(1.125)
    loss.backward()
    assert current.grad is not None


def test_critic_loss_shape_errors():
    with pytest.raises(ValueError):
        critic_loss(th.zeros(3, 2), th.zeros(3))
    with pytest.raises(ValueError, match="weights"):
        critic_loss(th.zeros(3, 2), th.zeros(3, 1), weights=th.ones(3))


def test_discrete_actor_loss_by_hand():
    # pi = (0.5, 0.5), alpha = 0.1, min_i Q = (min(1, 3), min(2, 0)) = (1, 0)
    # paper's form: 0.5 (0.1 log 0.5 - 1) + 0.5 (0.1 log 0.5 - 0) = 0.1 log 0.5 - 0.5
    logits = th.zeros(1, 2, requires_grad=True)
    log_probs = th.log_softmax(logits, dim=-1)
    q = th.tensor([[[1.0, 2.0], [3.0, 0.0]]], requires_grad=True)
    loss = discrete_actor_loss(log_probs.exp(), q, shannon_categorical(log_probs), 0.1)
    assert loss.item() == pytest.approx(0.1 * math.log(0.5) - 0.5)
    loss.backward()
    assert q.grad is None  # critics are held fixed
    # the gradient step moves probability towards the action with the higher value (action 0)
    assert logits.grad[0, 0] < 0 < logits.grad[0, 1]


def test_discrete_actor_loss_sums_over_actions():
    # With 4 actions and uniform pi, alpha = 0, Q = (4, 0, 0, 0): sum gives 1, a mean would give 0.25
    log_probs = th.log_softmax(th.zeros(1, 4), dim=-1)
    q = th.tensor([[[4.0, 0.0, 0.0, 0.0]]])
    loss = discrete_actor_loss(log_probs.exp(), q, shannon_categorical(log_probs), 0.0)
    assert loss.item() == pytest.approx(-1.0)
    with pytest.raises(ValueError):
        discrete_actor_loss(log_probs.exp(), th.zeros(1, 4), th.zeros(1), 0.0)


def test_soft_target_by_hand_one_and_several_samples():
    # SB3's form with one sample: y = r + gamma (1 - d) (min(Qbar1, Qbar2) - alpha log pi(a'|s'))
    # r = 1, gamma = 0.9, Qbar = (2, 3), log pi = -0.5, alpha = 0.2: 1 + 0.9 (2 + 0.1) = 2.89
    rewards, dones = th.tensor([[1.0], [1.0]]), th.tensor([[0.0], [1.0]])
    next_q = th.tensor([[2.0, 3.0], [2.0, 3.0]])
    entropy = th.tensor([[0.5], [0.5]])  # -log pi
    target = soft_target(rewards, dones, 0.9, next_q, entropy, 0.2)
    assert target.flatten().tolist() == pytest.approx([2.89, 1.0])
    # two samples per state: mean of the per-sample minima, (2 + 4) / 2 = 3 -> 1 + 0.9 (3 + 0.1) = 3.79
    two = th.tensor([[[2.0, 3.0]], [[5.0, 4.0]]])  # (M=2, B=1, N=2)
    assert soft_target(rewards[:1], dones[:1], 0.9, two, entropy[:1], 0.2).item() == pytest.approx(3.79)
    with pytest.raises(ValueError, match="next_q_values_target"):
        soft_target(rewards, dones, 0.9, th.zeros(3, 2), entropy, 0.2)


def test_actor_loss_by_hand_equals_sb3_form():
    # mean(alpha log pi - min Q): alpha = 0.5, log pi = (-1, 0), min Q = (1, 2) -> mean(-1.5, -2) = -1.75
    log_prob = th.tensor([[-1.0], [0.0]], requires_grad=True)
    q = th.tensor([[1.0, 3.0], [2.0, 2.5]])
    loss = actor_loss(q, -log_prob, 0.5)
    assert loss.item() == pytest.approx(-1.75)
    sb3 = (0.5 * log_prob - q.min(dim=1, keepdim=True).values).mean()
    assert loss.item() == pytest.approx(sb3.item())


def test_soft_value_td_target_by_hand():
    from sb3_maxent.common.losses import soft_value_td_target

    # r = (1, 2), d = (0, 1), gamma 0.5, Vbar = (4, 10): y = (1 + 0.5 * 4, 2)
    target = soft_value_td_target(th.tensor([[1.0], [2.0]]), th.tensor([[0.0], [1.0]]), 0.5, th.tensor([[4.0], [10.0]]))
    assert target.flatten().tolist() == [3.0, 2.0]
    with pytest.raises(ValueError):
        soft_value_td_target(th.zeros(2, 1), th.zeros(2, 1), 0.5, th.zeros(2))


def test_svgd_target_and_surrogate_by_hand():
    from sb3_maxent.sql.svgd import SQUASH_EPS, squashed_log_target, svgd_surrogate_loss

    # Q = 1, alpha = 0.5, a = (0.5, 0): 2 + log(0.75 + eps) + log(1 + eps)
    value = squashed_log_target(th.tensor([1.0]), 0.5, th.tensor([[0.5, 0.0]]))
    assert value.item() == pytest.approx(2.0 + math.log(0.75 + SQUASH_EPS) + math.log(1.0 + SQUASH_EPS))
    # one state, two particles in 1-D: phi = (1, -2), f = (0.3, 0.4): L = -mean(0.3 - 0.8) = 0.25; dL/df = -phi / 2
    updated = th.tensor([[[0.3], [0.4]]], requires_grad=True)
    loss = svgd_surrogate_loss(th.tensor([[[1.0], [-2.0]]]), updated)
    assert loss.item() == pytest.approx(0.25)
    loss.backward()
    assert updated.grad.flatten().tolist() == pytest.approx([-0.5, 1.0])


def test_per_importance_weights_by_hand():
    from sb3_maxent.common.buffers import importance_weights

    # N = 4, P = (0.5, 0.25), beta = 1: w = (1/2, 1) / max -> (0.5, 1)
    assert importance_weights(np.array([0.5, 0.25]), 4, 1.0).tolist() == pytest.approx([0.5, 1.0])
    # beta = 0: uniform weights
    assert importance_weights(np.array([0.9, 0.1]), 10, 0.0).tolist() == [1.0, 1.0]
