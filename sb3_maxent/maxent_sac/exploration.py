"""Optimistic exploration (OAC, Ciosek et al. 2019, https://arxiv.org/abs/1910.12807) as small pure functions."""

from __future__ import annotations

import math

import torch as th


def q_upper_bound(q_values: th.Tensor, beta_ub: float) -> th.Tensor:
    """Upper confidence bound of the critics (OAC eq. 9): ``mean_i Q_i + beta_UB * std_i Q_i``.

    With the two critics of SAC the (population) standard deviation is ``|Q1 - Q2| / 2``, the paper's
    ``Q_UB = (Q1 + Q2) / 2 + beta_UB |Q1 - Q2| / 2``.

    :param q_values: (B, N) critics at (s, a), N >= 2
    :param beta_ub: optimism
    :return: (B,)
    """
    if q_values.dim() != 2 or q_values.shape[1] < 2:
        raise ValueError(f"q_values has shape {tuple(q_values.shape)}: the bound needs (B, n_critics >= 2)")
    return q_values.mean(dim=1) + beta_ub * q_values.std(dim=1, unbiased=False)


def oac_shifted_mean(mean: th.Tensor, std: th.Tensor, grad: th.Tensor, delta: float) -> th.Tensor:
    """Exploration mean of OAC (eqs. 11-12): ``mu_E = mu_T + sqrt(2 delta) Sigma g / ||g||_Sigma``.

    The shift is the largest step along the bound's gradient ``g`` (taken at the pre-tanh mean) whose
    Gaussian, with the policy's diagonal covariance ``Sigma = diag(std^2)``, stays within
    ``KL(N(mu_E, Sigma) || N(mu_T, Sigma)) = delta``.

    :param mean: (B, D) pre-tanh mean of the policy
    :param std: (B, D) its standard deviation
    :param grad: (B, D) gradient of the upper bound with respect to the pre-tanh mean
    :param delta: KL radius
    :return: (B, D) the shifted mean
    """
    sigma_grad = std.pow(2) * grad
    norm = th.sqrt((grad * sigma_grad).sum(dim=1, keepdim=True)) + 1e-6  # ||g||_Sigma
    return mean + math.sqrt(2.0 * delta) * sigma_grad / norm
