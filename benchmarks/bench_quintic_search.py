"""Approach (2)'s stop-time search and swept distance, per supervisor state, on captured states.

    python benchmarks/bench_quintic_search.py [--seeds 0 1] [--constraints paper franka] [--time-cap 10]
                                              [--blocks 5 10] [--screen] [--repeats 3]

Runs the study's closed loop on the Python cycle (``compiled=False``) for each seed and constraint
set, capturing the arguments of every quintic search (``QuinticStopProblem.first_feasible``) with
the supervisor's state at that cycle. Then replays each captured search through the compiled
kernel (``_quintic_kernel.first_feasible``, as the compiled cycle calls it) and the swept distance
of the stop found (``_quintic_kernel.stopping_distance``), one call at a time, and prints per
state: the number of searches, the median and mean search time, the mean number of feasibility
tests, and the mean swept-distance time. The Python call overhead (about 1-2 us) is included.

With ``--blocks``, it then replays all captured searches once per block size (instants per
batched RNEA in a test; the shipped size is ``_quintic_kernel._BLOCK``), alternated over
``--repeats`` rounds, checks that every block size gives the same t_s, feasibility, number of tests
and violation bit for bit, and prints the mean search time of each. With ``--screen`` as well,
each block size runs unscreened (every instant with the C library's sine and cosine) and screened
(the shipped search, ``_quintic_kernel._violation_probed``).
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np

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
from safestop.simulation.run import simulate
from safestop.stops import _quintic_kernel as qk
from safestop.stops.quintic import N_DISTANCE, QuinticStopProblem, _coarse


def _capture(robot, cfg, seeds, cset, time_cap):
    """(state, chain, args of the compiled search) of every quintic search of the runs."""
    captured = []
    state = [None]
    update, search = sup_module.Supervisor.update, QuinticStopProblem.first_feasible

    def traced_update(self, *a, **k):
        state[0] = self.state.name.lower()
        return update(self, *a, **k)

    def traced_search(self, grid, tol, hint=None):
        captured.append((state[0], self.chain, (self.q0.copy(), self.qd0.copy(), self.qdd0.copy(),
                                                self.constraints.tau_max, self.constraints.qdd_max, self._u,
                                                _coarse(grid), tol, hint or 0.0)))
        return search(self, grid, tol, hint)

    sup_module.Supervisor.update, QuinticStopProblem.first_feasible = traced_update, traced_search
    try:
        gen = make_generator(cfg, robot)
        for seed in seeds:
            opts = make_options(cfg)
            opts.compiled, opts.verify_stops, opts.time_cap = False, False, time_cap
            simulate(robot, gen.sample(seed).path, make_constraints(cfg, robot, cset), "quintic",
                     make_solver_from(cfg), human=make_human(cfg), settings=make_supervisor_settings(cfg),
                     options=opts)
    finally:
        sup_module.Supervisor.update, QuinticStopProblem.first_feasible = update, search
    return captured


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--constraints", nargs="+", default=["paper", "franka"])
    ap.add_argument("--time-cap", type=float, default=10.0)
    ap.add_argument("--blocks", type=int, nargs="*", default=[],
                    help="block sizes to compare side by side on the captured searches")
    ap.add_argument("--screen", action="store_true",
                    help="compare each block size unscreened and screened (the shipped search screens)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(machine_line())
    if qk.first_feasible is None:
        raise SystemExit("bench_quintic_search.py needs Numba")
    cfg = default_config()
    robot = make_robot(cfg)
    idx, radii = robot.ssl_point_index, robot.ssl_radii
    print(f"seeds {args.seeds}, time cap {args.time_cap} s, study configuration, exact solver")
    print(f"{'set':7s} {'state':9s} {'searches':>8s} {'median us':>9s} {'mean us':>8s} {'tests':>6s} "
          f"{'distance us':>11s}")
    for cset in args.constraints:
        captured = _capture(robot, cfg, args.seeds, cset, args.time_cap)
        _, chain, a = captured[0]
        qk.first_feasible(chain, *a)  # compile or load before timing
        qk.stopping_distance(chain, idx, radii, a[0], a[1], a[2], 0.1, N_DISTANCE)
        by = defaultdict(list)
        for state, chain, a in captured:
            t0 = time.perf_counter()
            t_s, _, tests, _ = qk.first_feasible(chain, *a)
            t1 = time.perf_counter()
            qk.stopping_distance(chain, idx, radii, a[0], a[1], a[2], t_s, N_DISTANCE)
            t2 = time.perf_counter()
            by[state].append((t1 - t0, tests, t2 - t1))
        for state in sorted(by, key=lambda s: -len(by[s])):
            x = np.array(by[state])
            print(f"{cset:7s} {state:9s} {len(x):8d} {np.median(x[:, 0]) * 1e6:9.1f} {x[:, 0].mean() * 1e6:8.1f} "
                  f"{x[:, 1].mean():6.1f} {x[:, 2].mean() * 1e6:11.1f}")
        if args.blocks:
            _compare_blocks(cset, captured, args.blocks, args.repeats, [False, True] if args.screen else [True])


def _compare_blocks(cset, captured, blocks, repeats, screens) -> None:
    """Mean search time per block size (and screening) over all captured searches, alternated;
    the same results checked against the first variant."""
    variants = [(b, sc) for b in blocks for sc in screens]
    results, times = {}, {v: [] for v in variants}
    for b, sc in variants:
        qk.first_feasible(captured[0][1], *captured[0][2], block=b, screen=sc)
    for _ in range(repeats):
        for b, sc in variants:
            t0 = time.perf_counter()
            out = [qk.first_feasible(chain, *a, block=b, screen=sc) for _, chain, a in captured]
            times[(b, sc)].append((time.perf_counter() - t0) / len(captured))
            results[(b, sc)] = out

    def name(v):
        return f"block {v[0]:3d}{' screened' if v[1] else ''}"

    ref = results[variants[0]]
    for v in variants:
        same = np.array_equal(results[v], ref, equal_nan=True)
        verdict = "" if v == variants[0] else (f"; same results as {name(variants[0]).replace('  ', ' ')}" if same
                                               else "; RESULTS DIFFER")
        print(f"{cset:7s} {name(v)}: mean {np.median(times[v]) * 1e6:6.2f} us per search (median of "
              f"{repeats} rounds; {', '.join(f'{t * 1e6:.2f}' for t in times[v])}){verdict}")


if __name__ == "__main__":
    main()
