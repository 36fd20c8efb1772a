"""The safe supervisor's latency histogram, as a 1 kHz control loop calls it (docs/performance.md).

    python benchmarks/bench_latency.py [--seconds 60] [--robots panda ur5 xarm7]
        [--approaches path_consistent quintic time_optimal] [--sets paper franka]
    python benchmarks/bench_latency.py --gc-modes default freeze off --seconds 30   # the GC advice
    python benchmarks/bench_latency.py --workers process thread --seconds 30        # the worker
    python benchmarks/bench_latency.py --fast-cycle on off --seconds 20             # the compiled cycle
    python benchmarks/bench_latency.py --floor 20                                   # and the machine's floor

Each combination runs :func:`safestop.soak.latency.measure` (paced on the wall clock, the default
walking person, ideal tracking, seed 0 then the next paths), and the script prints one Markdown
table: the wall-clock median, p99, p99.9 and maximum of a call, the maximum of the calling
thread's CPU time (the supervisor's own computation), and the calls over the period (1 ms), over
the budget (0.5 ms, wall and own), the stops and the stops planned too late; then the kinds of
call (state before and after, compiled or in Python, a run's first call) with the largest own
time (``--kinds``), which says where the tail is. ``--floor US`` also times a fixed computation
after every call (:mod:`safestop.soak.floor`): its calls over the budget are the machine's own.
The variants of one run are interleaved combination by combination, so the machine's speed
phases hit them alike.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from safestop.soak.latency import kinds_table, measure, table  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0, help="control-loop seconds per combination (default 60)")
    ap.add_argument("--robots", nargs="+", default=["panda", "ur5", "xarm7"])
    ap.add_argument("--approaches", nargs="+", default=["path_consistent", "quintic", "time_optimal"])
    ap.add_argument("--sets", nargs="+", default=["paper", "franka"])
    ap.add_argument("--gc-modes", nargs="+", default=["freeze"], choices=["default", "freeze", "off"])
    ap.add_argument("--workers", nargs="+", default=["process"], choices=["process", "thread"])
    ap.add_argument("--fast-cycle", nargs="+", default=["on"], choices=["on", "off"],
                    help="the supervisor's compiled ordinary cycle (on: the default; off: every cycle in Python)")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--kinds", type=int, default=8,
                    help="then the kinds of call with the largest own time, this many (default 8; 0: none)")
    ap.add_argument("--floor", type=float, default=None, metavar="US",
                    help="also time the machine's noise floor after every call (safestop.soak.floor), sized to "
                         "this many us of CPU time")
    args = ap.parse_args()
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"bench_latency: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"load {load[0]:.2f} at the start, {args.seconds:g} s per combination", flush=True)
    results = []
    t0 = time.perf_counter()
    for robot in args.robots:
        for approach in args.approaches:
            for cs in args.sets:
                for gc_mode in args.gc_modes:
                    for worker in args.workers:
                        for fast in args.fast_cycle:
                            r = measure(robot, approach, cs, seconds=args.seconds, seeds=tuple(args.seeds),
                                        gc_mode=gc_mode, worker=worker, fast_cycle=fast == "on",
                                        floor_us=args.floor)
                            results.append(r)
                            print(f"  {robot} {approach} {cs} gc={gc_mode} worker={worker} fast={fast}: median "
                                  f"{r.median:.1f} us, p99.9 {r.p999:.0f} us, max {r.max:.0f} us, own max "
                                  f"{r.own_max:.0f} us, {r.over_budget} over the budget ({r.own_over_budget} own), "
                                  f"{r.fast_calls} of {r.calls} calls compiled (median {r.fast_median:.1f} us)",
                                  flush=True)
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"\n{len(results)} combinations in {time.perf_counter() - t0:.0f} s; load {load[0]:.2f} at the end\n")
    variants = len(args.gc_modes) > 1 or len(args.workers) > 1 or len(args.fast_cycle) > 1
    print(table(results) if not variants else _variant_table(results))
    if args.kinds > 0:
        print(f"\nThe {args.kinds} kinds of call with the largest own time, the combinations pooled:\n")
        print(kinds_table(results, args.kinds))


def _variant_table(results) -> str:
    head = ("| robot | approach | set | gc | worker | fast | median | p99 | p99.9 | max | own max | > budget "
            "| own > budget | late plans | compiled calls | their median |\n" + "|---" * 16 + "|")
    rows = [f"| {r.robot} | {r.approach} | {r.constraints} | {r.gc_mode} | {r.worker} | "
            f"{'on' if r.fast_cycle else 'off'} | {r.median:.1f} | {r.p99:.1f} | {r.p999:.1f} | {r.max:.0f} "
            f"| {r.own_max:.0f} | {r.over_budget} | {r.own_over_budget} | {r.late_plans} | {r.fast_calls} "
            f"| {r.fast_median:.1f} |"
            for r in results]
    return "\n".join([head, *rows])


if __name__ == "__main__":
    main()
