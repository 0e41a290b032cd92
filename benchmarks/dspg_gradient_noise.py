"""How noisy DSPG's likelihood-ratio gradient is, against the action dimension, the critic's offset and a baseline.

For a Gaussian policy N(mu, sigma^2 I_D) on a bandit with Q(a) = C - ||a - a*||^2, the true gradient of
E[Q] + alpha H is dJ/dmu = -2 (mu - a*). DSPG estimates it from B states x M actions with
:func:`~sb3_maxent.common.losses.soft_policy_gradient_loss`; SAC's reparameterised estimate is shown beside it.
The table gives the cosine between the estimate and the true gradient (1 = exact direction), mean over 200
draws, for B = 256 (the suite's batch). The offset C stands for the size of the critic's values: Q-values
near 100 are usual on the PyBullet tasks at 100k steps, near 0 on a fresh critic.

    python -m benchmarks.dspg_gradient_noise
"""

from __future__ import annotations

import torch as th

from sb3_maxent.common.losses import soft_policy_gradient_loss


def cosine(dim: int, n_samples: int, offset: float, baseline: bool, reparameterised: bool, draws: int = 200) -> float:
    th.manual_seed(0)
    batch, sigma, alpha = 256, 0.5, 0.1
    best = th.full((dim,), 0.5)
    values = []
    for _ in range(draws):
        mu = th.zeros(batch, dim, requires_grad=True)
        log_std = th.full((batch, dim), float(th.log(th.tensor(sigma))), requires_grad=True)
        distribution = th.distributions.Normal(mu, log_std.exp())
        if reparameterised:  # SAC: differentiate Q through the sampled action
            actions = distribution.rsample((n_samples,))  # (M, B, D)
            q = offset - ((actions - best) ** 2).sum(-1)
            log_prob = distribution.log_prob(actions).sum(-1)
            (-(q - alpha * log_prob).mean()).backward()
        else:
            actions = distribution.sample((n_samples,))
            q = (offset - ((actions - best) ** 2).sum(-1)).unsqueeze(-1)  # (M, B, 1)
            log_prob = distribution.log_prob(actions).sum(-1)  # (M, B)
            soft_policy_gradient_loss(log_prob, q, alpha, baseline=baseline).backward()
        estimate = -mu.grad.sum(0)  # the batch's ascent direction for mu
        true = 2.0 * (best - 0.0) * batch
        values.append(float(th.nn.functional.cosine_similarity(estimate, true, dim=0)))
    return sum(values) / len(values)


def main() -> None:
    th.set_num_threads(1)
    print("| D | M | offset C | DSPG | DSPG + baseline | SAC (reparameterised) |")
    print("|---|---|---|---|---|---|")
    for dim in (1, 6, 17):
        for n_samples in (10, 100):
            for offset in (0.0, 100.0):
                cells = [cosine(dim, n_samples, offset, False, False), cosine(dim, n_samples, offset, True, False)]
                cells.append(cosine(dim, n_samples, offset, False, True))
                print(f"| {dim} | {n_samples} | {offset:g} | " + " | ".join(f"{c:.3f}" for c in cells) + " |")


if __name__ == "__main__":
    main()
