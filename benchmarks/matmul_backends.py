"""Single-thread float32 matrix products at the update's shapes: torch's default path (MKL on x86) against oneDNN.

    python -m benchmarks.matmul_backends                       # the zoo's [400, 300] nets, batch 256
    python -m benchmarks.matmul_backends --net-arch 256 256

For each (batch, in, out) product of a critic's forward pass (HalfCheetah's 26 + 6 inputs), and its transposed
product of the backward pass, prints GFLOP/s per CPU second of ``torch.mm`` (the path ``nn.Linear`` takes on a CPU,
MKL's sgemm in torch's x86 wheels) and of oneDNN's linear on its own tensor layout (``to_mkldnn``), median of
``--repeats`` blocks. One torch thread, as the benchmarks train.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time
from collections.abc import Callable

import torch as th

from benchmarks.run import cpu_model


def gflops(product: Callable[[], th.Tensor], flops: float, repeats: int, n: int = 100) -> float:
    for _ in range(10):
        product()
    rates = []
    for _ in range(repeats):
        start = time.process_time()
        for _ in range(n):
            product()
        rates.append(flops * n / (time.process_time() - start) / 1e9)
    return statistics.median(rates)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--net-arch", type=int, nargs="+", default=[400, 300])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--inputs", type=int, default=32, help="observation + action dimensions (HalfCheetah 26 + 6)")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    th.manual_seed(0)
    sizes = [args.inputs, *args.net_arch]
    shapes = [(args.batch, n_in, n_out) for n_in, n_out in itertools.pairwise(sizes)]
    shapes += [(n_in, args.batch, n_out) for _, n_in, n_out in shapes]  # the weight gradients' X^T dY
    print(f"CPU {cpu_model()}, one torch thread, GFLOP/s per CPU second (median of {args.repeats})")
    print("| product (m x k x n) | torch.mm (MKL) | oneDNN (mkldnn linear) | oneDNN / MKL |\n|---|---|---|---|")
    for m, k, n in shapes:
        a, weight = th.randn(m, k), th.randn(n, k)
        flops = 2.0 * m * k * n
        mkl = gflops(lambda a=a, w=weight: th.mm(a, w.t()), flops, args.repeats)
        a_dnn, w_dnn = a.to_mkldnn(), weight.to_mkldnn()
        dnn = gflops(lambda a=a_dnn, w=w_dnn: th.ops.aten.mkldnn_linear(a, w, None), flops, args.repeats)
        print(f"| {m} x {k} x {n} | {mkl:.1f} | {dnn:.1f} | {dnn / mkl:.2f} |", flush=True)


if __name__ == "__main__":
    main()
