"""Reading a planned stop from the planning process's bytes: flat (``safestop.supervisor.flat``)
against pickled (``wire.SharedUnpickler``), side by side.

    python benchmarks/bench_stop_read.py [--reads 60] [--gaps 0,1,5,20]

A stop of each approach (Panda, a seeded path, the ``paper`` set, the state a stop would start
from) is encoded both ways, as the planning process sends it. Each is then read ``--reads``
times, the two forms in turn, with a gap between reads: 0 (back to back: the code warm), or a
sleep of so many milliseconds, as a control loop sleeps between its cycles (the code the read
runs gets cold then, as it is in the cycle that reads a stop once in a while). It prints the
bytes of each form and per gap the median, p90 and max microseconds of a read.
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np

from safestop.config import default_config
from safestop.factory import make_generator, make_robot
from safestop.paths.path_dynamics import PathDynamics
from safestop.robot.chain import default_chain
from safestop.stops.constraints import constraint_set
from safestop.stops.planners import PathConsistentPlanner, QuinticPlanner, TimeOptimalPlanner
from safestop.supervisor import wire
from safestop.supervisor.flat import FlatDecoder, FlatEncoder


def _stops(cfg):
    robot = make_robot(cfg)
    path = make_generator(cfg, robot).sample(0).path
    pd = PathDynamics(robot, path)
    cs = constraint_set("paper", robot)
    chain = default_chain(robot)
    for pl in (PathConsistentPlanner(pd, cs), QuinticPlanner(pd, cs, chain=chain), TimeOptimalPlanner(pd, cs)):
        problem = pl.problem(0.0, 0.4, 0.5, 0.1)
        t_s, ok, _ = problem.first_feasible(np.linspace(0.05, 1.5, 80), 1e-4)
        stop = problem.stop(t_s)
        stop.stopping_distance()  # (cached on the stop by the planning process, and sent)
        table = wire.shared_table((pd, pd.path, pd.robot, chain, pl, cs))
        yield pl.name, stop, table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reads", type=int, default=60)
    ap.add_argument("--gaps", default="0,1,5,20", help="milliseconds between reads, comma-separated")
    args = ap.parse_args()
    gaps = [float(g) for g in args.gaps.split(",")]
    for name, stop, table in _stops(default_config()):
        ids = {id(o): k for k, o in enumerate(table)}
        dec = FlatDecoder(table)
        flat = dec.learn(FlatEncoder(ids).encode(stop))
        pickled = wire.TAG_PICKLE + wire.dumps(stop, ids)
        forms = {"flat": flat, "pickled": pickled}
        print(f"{name}: {type(stop).__name__}, flat {len(flat)} bytes, pickled {len(pickled)} bytes")
        for gap in gaps:
            times = {k: [] for k in forms}
            gc.collect()
            gc.disable()
            try:
                for _ in range(args.reads):
                    for k, blob in forms.items():
                        if gap:
                            time.sleep(gap * 1e-3)
                        t0 = time.perf_counter_ns()
                        wire.read_stop(blob, dec)
                        times[k].append((time.perf_counter_ns() - t0) / 1e3)
            finally:
                gc.enable()
            row = "  ".join(f"{k} {np.median(v):6.1f} / {np.percentile(v, 90):6.1f} / {max(v):6.1f}"
                            for k, v in times.items())
            print(f"  gap {gap:4g} ms  (median / p90 / max us)  {row}")


if __name__ == "__main__":
    main()
