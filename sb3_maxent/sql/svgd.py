"""Stein variational gradient descent (Liu & Wang 2016, arXiv 1608.04471) for SQL's amortised sampler.

Shapes: ``B`` states, ``Kx`` fixed particles and ``Ky`` updated particles per state, ``D`` action dimensions.
``tests/test_sql.py`` checks the kernel's gradient by finite differences and the direction against a
direct double loop.
"""

from __future__ import annotations

import math

import torch as th

#: Smallest bandwidth of the adaptive kernel (particles that coincide would otherwise give h = 0).
MIN_BANDWIDTH = 1e-3


def median_bandwidth(sq_distances: th.Tensor, n_fixed: int) -> th.Tensor:
    """Median heuristic ``h = med(||x_j - y_i||^2) / log(Kx)`` per state (Liu & Wang 2016, section 5), as in the
    soft Q-learning code, at least :data:`MIN_BANDWIDTH`, without gradient.

    :param sq_distances: (B, Kx, Ky) squared distances
    :param n_fixed: Kx >= 2
    :return: (B, 1, 1)
    """
    if n_fixed < 2:
        raise ValueError(f"the median heuristic needs at least 2 fixed particles, got {n_fixed}")
    median = sq_distances.detach().flatten(1).median(dim=1).values
    return (median / math.log(n_fixed)).clamp(min=MIN_BANDWIDTH).view(-1, 1, 1)


def rbf_kernel(xs: th.Tensor, ys: th.Tensor, bandwidth: th.Tensor | float | None = None) -> tuple[th.Tensor, th.Tensor]:
    """``k(x, y) = exp(-||x - y||^2 / h)`` and its gradient with respect to ``x``: ``-2 (x - y) / h k(x, y)``.

    :param xs: (B, Kx, D) the particles the gradient is taken at
    :param ys: (B, Ky, D)
    :param bandwidth: ``h``; ``None`` uses :func:`median_bandwidth`
    :return: kernel (B, Kx, Ky) and gradient (B, Kx, Ky, D)
    """
    diff = xs.unsqueeze(2) - ys.unsqueeze(1)  # (B, Kx, Ky, D)
    sq_distances = diff.pow(2).sum(dim=-1)
    h = median_bandwidth(sq_distances, xs.shape[1]) if bandwidth is None else bandwidth
    kernel = th.exp(-sq_distances / h)
    h_expanded = h.unsqueeze(-1) if isinstance(h, th.Tensor) else h
    return kernel, -2.0 * diff / h_expanded * kernel.unsqueeze(-1)


def svgd_direction(
    fixed: th.Tensor, grad_log_p: th.Tensor, updated: th.Tensor, bandwidth: th.Tensor | float | None = None
) -> th.Tensor:
    """The Stein variational direction at each updated particle (Liu & Wang 2016, eq. 8; Haarnoja et al. 2017,
    arXiv 1702.08165, eq. 13):

    ``phi(y_i) = mean_j [k(x_j, y_i) grad log p(x_j) + grad_{x_j} k(x_j, y_i)]``

    The first term moves particles up the target log-density, the second keeps them apart.

    :param fixed: (B, Kx, D) particles ``x_j`` the target's score is taken at
    :param grad_log_p: (B, Kx, D) ``grad log p(x_j)``
    :param updated: (B, Ky, D) particles ``y_i`` to move
    :param bandwidth: kernel bandwidth; ``None`` uses the median heuristic
    :return: (B, Ky, D)
    """
    if fixed.shape != grad_log_p.shape or fixed.shape[::2] != updated.shape[::2]:
        raise ValueError(
            f"fixed {tuple(fixed.shape)} and grad_log_p {tuple(grad_log_p.shape)} must be (B, Kx, D) and "
            f"updated {tuple(updated.shape)} (B, Ky, D)"
        )
    kernel, kernel_grad = rbf_kernel(fixed, updated, bandwidth)
    attraction = (kernel.unsqueeze(-1) * grad_log_p.unsqueeze(2)).mean(dim=1)  # (B, Ky, D)
    repulsion = kernel_grad.mean(dim=1)
    return attraction + repulsion


#: ``epsilon`` of the tanh barrier (the soft Q-learning code's and SB3's tanh correction).
SQUASH_EPS = 1e-6


def squashed_log_target(q_values: th.Tensor, ent_coef: th.Tensor | float, actions: th.Tensor) -> th.Tensor:
    """The unnormalised log-density SVGD moves the sampler towards: ``Q(s, a) / alpha + sum_d log(1 - a_d^2 + eps)``,
    ``exp(Q / alpha)`` (Haarnoja et al. 2017, eq. 13) with the authors' tanh barrier that keeps ``a`` inside
    ``(-1, 1)``.

    :param q_values: (N,) ``Q(s, a)`` of N particles
    :param ent_coef: alpha
    :param actions: (N, D) the particles, in ``(-1, 1)``
    :return: (N,)
    """
    return q_values / ent_coef + th.log(1.0 - actions.pow(2) + SQUASH_EPS).sum(dim=-1)


def svgd_surrogate_loss(direction: th.Tensor, updated: th.Tensor) -> th.Tensor:
    """Amortised SVGD's surrogate ``-mean_{s, i} sg(phi(y_i)) . f(s, xi_i)`` (Haarnoja et al. 2017, eq. 14; Wang &
    Liu 2016): its gradient in the sampler's parameters moves each output ``y_i = f(s, xi_i)`` along ``phi(y_i)``.

    :param direction: (B, Ky, D) the Stein direction at the updated particles (:func:`svgd_direction`)
    :param updated: (B, Ky, D) the sampler's outputs, differentiable in its parameters
    :return: scalar loss
    """
    if direction.shape != updated.shape:
        raise ValueError(f"direction {tuple(direction.shape)} and updated {tuple(updated.shape)} must match")
    return -(direction.detach() * updated).sum(dim=-1).mean()
