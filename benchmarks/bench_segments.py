"""How long the compiled stretches of a simulation should be: Python every cycle, or almost never.

    python benchmarks/bench_segments.py [--seeds 0 1] [--time-cap 20] [--repeats 3]

The compiled cycle (safestop.simulation.compiled_cycle) runs the cycles without a decision in
one Numba call and returns to Python for every decision, and on purpose every
``SAMPLE_EVERY``-th cycle (to time the solve). This runs the same simulations with
``SAMPLE_EVERY`` = 1 (a Python round trip every cycle, the loop's body still compiled), 10, 100,
1000 (the default) and never (the whole run in as few calls as its decisions allow), beside the
reference path (every cycle through ``Supervisor.update``), alternating the variants per repeat,
and prints the median us per simulated cycle of each. The results are the same in every variant
(checked), so only the time differs.
"""

from __future__ import annotations

import argparse
import statistics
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
from safestop.paths.path_dynamics import PathDynamics
from safestop.simulation import compiled_cycle as cc
from safestop.simulation.run import simulate
from safestop.stops.planners import default_chain

VARIANTS = (("python every cycle (reference)", None), ("every 1", 1), ("every 10", 10), ("every 100", 100),
            ("every 1000 (default)", 1000), ("never", 10**9))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--time-cap", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(machine_line())
    cfg = default_config()
    robot = make_robot(cfg)
    gen = make_generator(cfg, robot)
    chain = default_chain(robot)
    runs = [(seed, approach, cs) for seed in args.seeds for approach in ("path_consistent", "quintic")
            for cs in ("paper", "franka")]
    pds = {seed: PathDynamics(robot, gen.sample(seed).path, chain=chain) for seed in args.seeds}
    times: dict[str, list[float]] = {name: [] for name, _ in VARIANTS}
    summaries: dict[tuple, tuple] = {}

    def one(seed, approach, cs, every):
        opts = make_options(cfg)
        opts.time_cap = args.time_cap
        opts.record = False
        opts.verify_stops = False
        if every is None:
            opts.compiled = False
        else:
            cc.SAMPLE_EVERY = every
        t0 = time.perf_counter()
        res = simulate(robot, pds[seed].path, make_constraints(cfg, robot, cs), approach, make_solver_from(cfg),
                       human=make_human(cfg), settings=make_supervisor_settings(cfg), options=opts, pd=pds[seed],
                       chain=chain)
        return (time.perf_counter() - t0) / res.summary["cycles"] * 1e6, res.summary

    one(*runs[0], 1000)  # compile / load the kernels
    for rep in range(args.repeats):
        order = VARIANTS if rep % 2 == 0 else VARIANTS[::-1]
        for name, every in order:
            for run in runs:
                us, s = one(*run, every)
                times[name].append(us)
                if every is not None:
                    got = tuple(repr(s[k]) for k in ("r_stops", "rms_t_s", "t_time", "min_clearance_moving"))
                    if summaries.setdefault(run, got) != got:
                        raise SystemExit(f"results differ between variants for {run}: {got} vs {summaries[run]}")
    cc.SAMPLE_EVERY = 1000
    print(f"{len(runs)} runs (seeds {args.seeds}, approaches (1) and (2), both sets, {args.time_cap:g} s cap), "
          f"{args.repeats} repeats, stop verification off")
    base = statistics.median(times[VARIANTS[0][0]])
    print(f"{'variant':32s} {'median us/cycle':>16s} {'vs reference':>13s}")
    for name, _ in VARIANTS:
        m = statistics.median(times[name])
        print(f"{name:32s} {m:16.1f} {base / m:12.2f}x")


if __name__ == "__main__":
    main()
