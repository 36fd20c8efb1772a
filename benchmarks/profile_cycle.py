"""Where a simulated control cycle's time goes: plant, controller, supervisor, solve, human, ...

    python benchmarks/profile_cycle.py [--seeds 0 1 2] [--constraints franka] [--approach quintic]
                                       [--time-cap 30]

Wraps the per-cycle calls of :func:`safestop.simulation.run.simulate` with ``perf_counter``
timers (one pair of calls, about 0.1 us, per wrapped call; cProfile's per-call overhead would
distort these microsecond-sized functions far more) and prints the mean time per simulated cycle
of each part. Nested parts are shown indented under the part that calls them; "recording and
glue" is what the loop spends outside every wrapped call (building observations, lists of
results, small NumPy calls on 7-vectors). The study configuration (the paper's behaviour) is
used, with the stop verification after the run switched off (it is not per-cycle work).
"""

from __future__ import annotations

import argparse
import functools
import time
from collections import defaultdict

import safestop.simulation.run as run_module
import safestop.supervisor.supervisor as sup_module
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
from safestop.simulation.plant import ComputedTorqueController, Plant
from safestop.stops import planners

TOTALS: dict[str, float] = defaultdict(float)
CALLS: dict[str, int] = defaultdict(int)


def _timed(name: str, fn):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            TOTALS[name] += time.perf_counter() - t0
            CALLS[name] += 1

    return wrapper


def _instrument() -> None:
    Plant.step = _timed("plant step (ABA + friction)", Plant.step)
    ComputedTorqueController.torque = _timed("controller (RNEA + saturation)", ComputedTorqueController.torque)
    run_module._HumanTable.at = _timed("human model (tabulated walk)", run_module._HumanTable.at)
    run_module.closest_pair = _timed("true clearance (closest pair)", run_module.closest_pair)
    sup_module.Supervisor.update = _timed("supervisor update", sup_module.Supervisor.update)
    sup_module.Supervisor._check = _timed("  safety check", sup_module.Supervisor._check)
    for cls in (planners.PathConsistentPlanner, planners.QuinticPlanner, planners.TimeOptimalPlanner):
        if "problem" in cls.__dict__:
            cls.problem = _timed("    stop problem construction", cls.problem)
    sup_module.Supervisor._solve = _timed("    solve (5)-(6)", sup_module.Supervisor._solve)
    sup_module.closest_pair = _timed("    SSM test (FK + closest pair)", sup_module.closest_pair)
    sup_module.Supervisor.robot_points = _timed("    robot SSL points (FK)", sup_module.Supervisor.robot_points)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--constraints", default="franka", choices=["paper", "franka"])
    ap.add_argument("--approach", default="quintic")
    ap.add_argument("--time-cap", type=float, default=30.0)
    args = ap.parse_args()
    print(machine_line())
    cfg = default_config()
    robot = make_robot(cfg)
    gen = make_generator(cfg, robot)
    paths = [gen.sample(s).path for s in args.seeds]
    _instrument()
    cycles = 0
    loop = 0.0
    for path in paths:
        opts = make_options(cfg)
        opts.verify_stops = False
        opts.time_cap = args.time_cap
        t0 = time.perf_counter()
        res = run_module.simulate(robot, path, make_constraints(cfg, robot, args.constraints), args.approach,
                                  make_solver_from(cfg), human=make_human(cfg),
                                  settings=make_supervisor_settings(cfg), options=opts)
        loop += time.perf_counter() - t0
        cycles += res.summary["cycles"]
    top = ("plant step (ABA + friction)", "controller (RNEA + saturation)", "human model (tabulated walk)",
           "true clearance (closest pair)", "supervisor update")
    glue = loop - sum(TOTALS[k] for k in top)
    print(f"approach {args.approach}, {args.constraints} limits, seeds {args.seeds}, {cycles} cycles, "
          f"{loop:.1f} s (whole simulate calls, setup and summary included)")
    print(f"{'part':40s} {'us/cycle':>9s} {'share':>7s} {'calls/cycle':>12s}")
    order = ["plant step (ABA + friction)", "controller (RNEA + saturation)", "supervisor update", "  safety check",
             "    stop problem construction", "    solve (5)-(6)", "    robot SSL points (FK)",
             "    SSM test (FK + closest pair)", "human model (tabulated walk)", "true clearance (closest pair)"]
    for k in order:
        print(f"{k:40s} {TOTALS[k] / cycles * 1e6:9.1f} {TOTALS[k] / loop:7.1%} {CALLS[k] / cycles:12.2f}")
    print(f"{'recording and glue (the rest)':40s} {glue / cycles * 1e6:9.1f} {glue / loop:7.1%}")
    print(f"{'total':40s} {loop / cycles * 1e6:9.1f}")


if __name__ == "__main__":
    main()
