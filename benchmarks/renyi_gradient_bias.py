"""Bias of the sampled Rényi estimate (order 2) and of its gradient in log sigma, against 4096 samples per state.

Squashed Gaussian policies ``tanh(mu + sigma eps)`` in D dimensions, as MaxEntSAC samples them (SB3's tanh
correction), estimate ``renyi_sampled`` from M samples per state averaged over many states.

    python -m benchmarks.renyi_gradient_bias
"""

from __future__ import annotations

import math

import torch as th

from sb3_maxent.common.entropies import renyi_sampled

SETTINGS = [(0.0, 0.3, 6), (0.0, 1.0, 1), (0.0, 1.0, 6), (0.0, 2.0, 1), (1.0, 1.0, 6)]  # (mu, sigma, D)


def value_and_gradient(n_samples: int, n_states: int, mu: float, sigma: float, dim: int, order: float = 2.0):
    """Mean over states of the M-sample estimate and of its derivative in log sigma."""
    log_std = th.tensor(math.log(sigma), dtype=th.float64, requires_grad=True)
    noise = th.randn(n_samples, n_states, dim, dtype=th.float64)
    actions = th.tanh(mu + log_std.exp() * noise)
    log_prob = -0.5 * noise**2 - log_std - 0.5 * math.log(2 * math.pi) - th.log(1 - actions**2 + 1e-6)
    estimate = renyi_sampled(log_prob.sum(dim=-1), order).mean()
    (gradient,) = th.autograd.grad(estimate, log_std)
    return estimate.item(), gradient.item()


def main() -> None:
    th.manual_seed(0)
    print("| mu | sigma | D | M = 2: value bias | M = 2: gradient bias | M = 8: value bias | M = 8: gradient bias |")
    print("|---|---|---|---|---|---|---|")
    for mu, sigma, dim in SETTINGS:
        ref_value, ref_gradient = value_and_gradient(4096, 300, mu, sigma, dim)
        cells = []
        for n_samples in (2, 8):
            value, gradient = value_and_gradient(n_samples, 100_000, mu, sigma, dim)
            cells += [f"{value - ref_value:+.3f} nats", f"{100 * (gradient / ref_gradient - 1):+.1f}%"]
        print(f"| {mu} | {sigma} | {dim} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
