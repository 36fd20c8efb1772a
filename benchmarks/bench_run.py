"""Wall time of whole closed-loop runs (check and solve every 1 ms cycle), per approach.

    python benchmarks/bench_run.py [--seeds 0 1] [--constraints paper] [--ideal-tracking]

Prints simulated time, wall time, the real-time factor and the wall time scaled to 20 s of
simulated time (the issue's yardstick), plus where the time goes per cycle.
"""

from __future__ import annotations

import argparse
import time

from machine import machine_line
from safestop.config import default_config
from safestop.factory import (
    make_constraints,
    make_generator,
    make_human,
    make_options,
    make_robot,
    make_solver_from,
    make_supervisor_settings,
)
from safestop.simulation.run import simulate


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--constraints", default="paper", choices=["paper", "franka"])
    ap.add_argument("--ideal-tracking", action="store_true")
    args = ap.parse_args()
    print(machine_line())
    cfg = default_config()
    robot = make_robot(cfg)
    gen = make_generator(cfg, robot)
    print(f"{'approach':16s} {'set':6s} {'seed':>4s} {'sim[s]':>7s} {'wall[s]':>8s} {'x real':>7s} {'per 20 s':>9s} "
          f"{'us/cycle':>9s} {'solve us':>9s}")
    for approach in ("path_consistent", "quintic", "time_optimal"):
        for seed in args.seeds:
            path = gen.sample(seed).path
            opts = make_options(cfg)
            opts.ideal_tracking = args.ideal_tracking
            opts.verify_stops = False
            opts.record = True
            t0 = time.perf_counter()
            res = simulate(robot, path, make_constraints(cfg, robot, args.constraints), approach,
                           make_solver_from(cfg), human=make_human(cfg), settings=make_supervisor_settings(cfg),
                           options=opts)
            wall = time.perf_counter() - t0
            s = res.summary
            sim = s["cycles"] * 1e-3
            print(f"{approach:16s} {args.constraints:6s} {seed:4d} {sim:7.2f} {wall:8.2f} {sim / wall:7.1f} "
                  f"{wall / sim * 20:9.2f} {wall / s['cycles'] * 1e6:9.1f} {s['median_solve_us']:9.1f}")


if __name__ == "__main__":
    main()
