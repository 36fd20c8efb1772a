"""Supervisor.update latency percentiles beside the machine's own jitter, in one loop.

    python benchmarks/bench_update_jitter.py [--cycles 11000] [--approach path_consistent] [--gc on|off]

A user's control loop calls ``Supervisor.update`` once per cycle. Its p99 / median ratio mixes
what the code does (a slower check now and then) with what the machine does (preemption,
interrupts, a virtual CPU's steal time). To tell them apart, every cycle here also times a
fixed piece of Python work of about the same median duration, interleaved with the update, so
both see the same machine. The library's supervisor runs with its safe defaults, the default
person walks, and the robot follows its command exactly (as ``bench_throughput.py update``).
Prints median, p99, p99.9 and p99 / median for both, and which states the slow updates were in.

The scenario is deterministic (the same calls, with the same arguments, in every pass), so
``--passes N`` times it N times over and pairs the calls by index. A call that is slow because of
what it computes is slow in every pass; one that met an interrupt or a stolen time slice is not.
So the script also prints the tail of the per-call minimum over the passes (the code's own
tail, with the machine's random interference mostly removed) and how many of the slowest 1 % of
one pass are among the slowest 1 % of another.

``--gc off`` runs the timed pass as a real-time loop would: Python's cyclic garbage collector
frozen (``gc.freeze()``) and disabled during the loop (reference counting still frees what the update
allocates; the objects the pass left in reference cycles are counted and printed).
"""

from __future__ import annotations

import argparse
import collections
import gc
import time

import numpy as np

import safestop
from machine import machine_line
from safestop.config import default_config
from safestop.factory import make_constraints, make_generator, make_human, make_robot


def _fixed_work(n: int, a: np.ndarray, b: np.ndarray) -> float:
    s = 0.0
    for _ in range(n):
        s += float((a * b + a).sum())
    return s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=11000)
    ap.add_argument("--approach", default="path_consistent")
    ap.add_argument("--constraints", default="paper")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--passes", type=int, default=3, help="timed passes over the same scenario (default 3)")
    ap.add_argument("--gc", choices=["on", "off"], default="on",
                    help="off: the cyclic garbage collector frozen and disabled during the timed pass")
    args = ap.parse_args()
    if args.passes < 1 or args.cycles < 1:
        ap.error("--passes and --cycles must be >= 1")
    print(machine_line())
    cfg = default_config()
    robot = make_robot(cfg)
    path = make_generator(cfg, robot).sample(args.seed).path
    human = make_human(cfg)
    cs = make_constraints(cfg, robot, args.constraints)
    rng = np.random.default_rng(0)
    a, b = rng.random(7), rng.random(7)
    # Calibrate the fixed work to the update's median (measured on a first pass).
    def one_pass(n_work: int):
        sup = safestop.make_supervisor(robot, path, cs, approach=args.approach, config=cfg)
        q = np.asarray(path.q(0.0), dtype=float)
        upd = np.empty(args.cycles)
        ref = np.empty(args.cycles)
        states = []
        clock = time.perf_counter_ns
        for k in range(args.cycles):
            t = k * cfg.supervisor.period
            h = human.ssls(t)
            obs = safestop.HumanObservation(h.a, h.b, h.radius, t)
            c0 = clock()
            out = sup.update(t, obs, q)
            c1 = clock()
            _fixed_work(n_work, a, b)
            c2 = clock()
            upd[k], ref[k] = (c1 - c0) / 1e3, (c2 - c1) / 1e3
            q = out.command.q
            states.append(out.diagnostics.state.name)
            if states[-1] == "DONE":
                return upd[:k + 1], ref[:k + 1], states
        return upd, ref, states

    upd, ref, _ = one_pass(10)
    n_work = max(1, int(round(10 * np.median(upd) / np.median(ref))))
    passes = []
    for _ in range(args.passes):
        if args.gc == "off":
            gc.collect()
            gc.freeze()
            gc.disable()
        try:
            passes.append(one_pass(n_work))
        finally:
            gc.enable()
        # With the collector off, what the pass left in reference cycles is still there to count.
        left = gc.collect() if args.gc == "off" else 0
    upd, ref, states = passes[0]
    print(f"garbage collector {args.gc} during the timed passes"
          + (f"; the last left {left} objects in reference cycles" if args.gc == "off" else ""))
    print(f"{len(upd)} cycles, approach {args.approach}, {args.constraints} limits, seed {args.seed}; "
          f"fixed work: {n_work} small NumPy expressions per cycle; {args.passes} timed pass(es)")
    print(f"{'':34s} {'median':>8s} {'p99':>8s} {'p99.9':>8s} {'p99/median':>11s}")

    def row(name: str, x: np.ndarray) -> None:
        p50, p99, p999 = np.median(x), np.percentile(x, 99), np.percentile(x, 99.9)
        print(f"{name:34s} {p50:8.1f} {p99:8.1f} {p999:8.1f} {p99 / p50:11.2f}")

    for i, (u, r, _) in enumerate(passes):
        row(f"pass {i + 1}: Supervisor.update [us]", u)
        row(f"pass {i + 1}: fixed work [us]", r)
    slow = upd > np.percentile(upd, 99)
    print("states of the slowest 1 % of updates (pass 1):",
          dict(collections.Counter(s for s, m in zip(states, slow) if m)))
    print("states of all updates:", dict(collections.Counter(states)))
    if len(passes) > 1:
        if any(p[2] != states for p in passes[1:]):
            print("the passes took different states: no pairing of calls")
            return
        u_all = np.array([p[0] for p in passes])
        r_all = np.array([p[1] for p in passes])
        print(f"per-call minimum over the {len(passes)} passes (the same calls, paired by index):")
        row("  Supervisor.update [us]", u_all.min(axis=0))
        row("  fixed work [us]", r_all.min(axis=0))
        tops = [set(np.flatnonzero(u > np.percentile(u, 99))) for u in u_all]
        shared = [len(tops[0] & t) for t in tops[1:]]
        print(f"slowest 1 % of pass 1 ({len(tops[0])} calls) also among the slowest 1 % of passes 2..: {shared}")


if __name__ == "__main__":
    main()
