"""Benchmark the per-cycle capsule distance query.

Times `pairwise_segment_distance` for ``n`` robot segments against ``m`` human
segments (4 x 6 by default, as in the 1 ms control loop) and prints the median
and tail latency of single calls. Run with the project's interpreter::

    python benchmarks/bench_geometry.py [--calls 20000] [--n 4] [--m 6]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

from machine import machine_line
from safestop.geometry import SSLSet, pairwise_segment_distance


def _time_calls(fn: Callable[[], object], calls: int) -> list[float]:
    """Return the duration of each of ``calls`` calls of ``fn`` in microseconds."""
    for _ in range(min(calls, 2000)):  # warm caches and NumPy's small-array allocator
        fn()
    clock = time.perf_counter_ns
    samples = []
    for _ in range(calls):
        start = clock()
        fn()
        samples.append((clock() - start) * 1e-3)
    return samples


def _report(label: str, samples: list[float]) -> None:
    q = statistics.quantiles(samples, n=100)
    print(
        f"{label:<44s} median {statistics.median(samples):6.2f} us   "
        f"p90 {q[89]:6.2f} us   p99 {q[98]:6.2f} us"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000, help="timed calls per case")
    parser.add_argument("--n", type=int, default=4, help="robot segments")
    parser.add_argument("--m", type=int, default=6, help="human segments")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    print(machine_line())

    rng = np.random.default_rng(args.seed)
    # Robot links around the origin, human limbs about a metre away.
    a0 = rng.uniform(-0.5, 0.5, (args.n, 3))
    a1 = a0 + rng.uniform(-0.4, 0.4, (args.n, 3))
    b0 = rng.uniform(-0.5, 0.5, (args.m, 3)) + np.array([1.0, 0.0, 0.0])
    b1 = b0 + rng.uniform(-0.4, 0.4, (args.m, 3))
    robot = SSLSet(a0, a1, 0.08)
    human = SSLSet(b0, b1, 0.06)

    print(f"{args.n} x {args.m} segment pairs, {args.calls} calls each")
    _report(
        "pairwise_segment_distance(check=False)",
        _time_calls(lambda: pairwise_segment_distance(a0, a1, b0, b1, check=False), args.calls),
    )
    _report(
        "pairwise_segment_distance(check=True)",
        _time_calls(lambda: pairwise_segment_distance(a0, a1, b0, b1), args.calls),
    )
    _report("SSLSet.distance_to", _time_calls(lambda: robot.distance_to(human), args.calls))


if __name__ == "__main__":
    main()
