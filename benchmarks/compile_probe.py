"""Does ``torch.compile`` speed up a SAC critic update on this CPU? The update alone, eager against compiled.

    python -m benchmarks.compile_probe --precision fp32 bf16 --repeats 3
    python -m benchmarks.compile_probe --precision fp32 --net-arch 400 300   # the zoo's PyBullet nets

One update is what LeanRL compiles as its critic step: the twin critics' forward pass on a batch, the squared
TD losses, the backward pass and a fused Adam step, at SB3's SAC sizes (nets [256, 256] unless ``--net-arch``,
batch 256, HalfCheetah's 26-dimensional observations and 6 actions). The compiled function is compiled
(``dynamic=False``) and warmed up before the timed region; eager and compiled runs alternate, and the rates are
updates per CPU second of this process (one torch thread).
"""

from __future__ import annotations

import argparse
import contextlib
import time
from collections.abc import Callable

import numpy as np
import torch as th
from torch import nn


def _critic(obs_dim: int, action_dim: int, net_arch: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for n_in, n_out in zip([obs_dim + action_dim, *net_arch[:-1]], net_arch, strict=True):
        layers += [nn.Linear(n_in, n_out), nn.ReLU()]
    return nn.Sequential(*layers, nn.Linear(net_arch[-1], 1))


def make_update(
    precision: str, batch: int = 256, obs_dim: int = 26, action_dim: int = 6, net_arch: list[int] | None = None
):
    """A critic update on a fixed batch (the numbers do not matter here, only the work)."""
    critics = [_critic(obs_dim, action_dim, net_arch or [256, 256]) for _ in range(2)]
    optimizer = th.optim.Adam([p for critic in critics for p in critic.parameters()], lr=3e-4, fused=True)
    inputs = th.cat([th.randn(batch, obs_dim), th.randn(batch, action_dim)], dim=1)
    targets = th.randn(batch, 1)

    def update() -> th.Tensor:
        autocast = th.autocast("cpu", dtype=th.bfloat16) if precision == "bf16" else contextlib.nullcontext()
        with autocast:
            loss = sum(0.5 * ((critic(inputs).float() - targets) ** 2).mean() for critic in critics)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        return loss.detach()

    return update


def rate(update: Callable[[], th.Tensor], n: int) -> float:
    for _ in range(10):
        update()
    start = time.process_time()
    for _ in range(n):
        update()
    return n / (time.process_time() - start)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--precision", nargs="+", default=["fp32", "bf16"], choices=["fp32", "bf16"])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--updates", type=int, default=200, help="timed updates per repeat")
    parser.add_argument("--net-arch", type=int, nargs="+", default=[256, 256], help="the critics' hidden layers")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    th.manual_seed(0)
    print("| precision | eager updates per CPU s (runs) | median | compiled (runs) | median | x eager | compile s |")
    print("|---|---|---|---|---|---|---|")
    for precision in args.precision:
        eager = make_update(precision, net_arch=args.net_arch)
        start = time.perf_counter()
        compiled = th.compile(make_update(precision, net_arch=args.net_arch), dynamic=False)
        for _ in range(3):
            compiled()
        compile_seconds = time.perf_counter() - start
        runs: dict[str, list[float]] = {"eager": [], "compiled": []}
        for _ in range(args.repeats):
            runs["eager"].append(rate(eager, args.updates))
            runs["compiled"].append(rate(compiled, args.updates))
        medians = {key: float(np.median(values)) for key, values in runs.items()}
        cells = [f"{', '.join(f'{v:.0f}' for v in runs[key])} | {medians[key]:.0f}" for key in ("eager", "compiled")]
        ratio = medians["compiled"] / medians["eager"]
        print(f"| {precision} | {cells[0]} | {cells[1]} | {ratio:.2f} | {compile_seconds:.0f} |", flush=True)


if __name__ == "__main__":
    main()
