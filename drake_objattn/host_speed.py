"""How fast this host runs a fixed workload, printed beside the speed
benchmarks' figures (benchmarks/closed_loop_speed.py,
benchmarks/evaluate_throughput.py).

The virtual machines this project is measured on change CPU speed from one
run to the next (docs/speed.md: the same code and files between 1.0x and
4.3x real time on idle days). A figure measured beside this reference tells
the host from the code: when the reference is slower by some factor, so is
everything else. Two single-threaded workloads, the median of `repeats`
timings each: an interpreter loop (the diagram's Python systems) and a
chain of small dense matrix products in torch on one thread (the
network's and the contact solver's arithmetic).
"""

from __future__ import annotations

import statistics
import time

#: The interpreter loop's length and the matrix product's size and count.
PYTHON_LOOP = 200_000
MATMUL_SIZE, MATMUL_COUNT = 128, 200


def _python_loop() -> float:
    total = 0
    for k in range(PYTHON_LOOP):
        total += k * k % 7
    return float(total)


def _matmul(a) -> float:
    out = a
    for _ in range(MATMUL_COUNT):
        out = a @ out
        out /= out.abs().max()
    return float(out[0, 0])


def reference_ms(repeats: int = 5) -> dict:
    """{"python_loop_ms", "matmul_ms"}: the median wall time of each
    workload over `repeats` runs, torch on one thread meanwhile (its thread
    count is restored after)."""
    import torch

    if int(repeats) != repeats or repeats < 1:
        raise ValueError(f"repeats={repeats!r} must be a positive integer")
    a = torch.randn((MATMUL_SIZE, MATMUL_SIZE), generator=torch.Generator().manual_seed(0))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    out = {}
    try:
        for name, work in (("python_loop_ms", _python_loop),
                           ("matmul_ms", lambda: _matmul(a))):
            times = []
            for _ in range(int(repeats)):
                start = time.perf_counter()
                work()
                times.append(1000.0 * (time.perf_counter() - start))
            out[name] = round(statistics.median(times), 2)
    finally:
        torch.set_num_threads(threads)
    return out
