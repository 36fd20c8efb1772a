"""Stop-time solves as the supervisor calls them: once per cycle, t_s,prev known.

Median over states spread along real nominal trajectories (seeds 0, 1, ...), each solve
warm-started with the t_s of the previous state, for approaches (1) and (2), both constraint
sets, the exact solver (compiled kernel and NumPy reference) and the SQP-10 baseline side by
side; the time-optimal stop of approach (3) (and its smooth variant), whose whole cost is the
integration of the braking law; and one whole safety check (solve, every r_SZ, the 4 x 6
distances) for approach (1).

    python benchmarks/bench_solvers.py [--states N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from machine import machine_line
from safestop.human import WalkingMotion
from safestop.paths.path_dynamics import PathDynamics
from safestop.paths.random_trajectory import RandomTrajectoryGenerator
from safestop.robot.panda import PANDA_READY, build_panda
from safestop.stops import ExactSolver, SQPSolver, constraint_set
from safestop.stops.path_consistent import PathConsistentStopProblem
from safestop.stops.planners import make_planner
from safestop.supervisor import HumanObservation, Supervisor


def states(pd, n):
    g = np.linspace(0.01, 0.99, n)
    return [(float(x), 0.1, 0.0) for x in g]


def timed(fn, reps=1):
    t0 = time.perf_counter_ns()
    for _ in range(reps):
        out = fn()
    return (time.perf_counter_ns() - t0) / reps / 1e3, out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--states", type=int, default=100, help="states per trajectory")
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    print(machine_line())
    robot = build_panda()
    gen = RandomTrajectoryGenerator(robot, PANDA_READY)
    exact, sqp = ExactSolver(), SQPSolver()
    rows = []
    pds = [PathDynamics(robot, gen.sample(s).path) for s in range(args.seeds)]
    for cs_name in ("paper", "franka"):
        cs = constraint_set(cs_name, robot)
        for approach in ("path_consistent", "quintic", "time_optimal", "time_optimal_smooth"):
            res = {"exact": [], "numpy": [], "sqp10": []}
            ts = {"exact": [], "sqp10": []}
            for pd in pds:
                planner = make_planner(approach, pd, cs)
                t_prev = 2.0
                for g, gd, gdd in states(pd, args.states):
                    p = planner.problem(0.0, g, gd, gdd)
                    exact.solve(p, t_prev)  # warm (first call compiles)
                    us, r = timed(lambda p=p, tp=t_prev: exact.solve(p, tp), 5)
                    res["exact"].append(us)
                    ts["exact"].append(r.t_s)
                    if approach.startswith("time_optimal"):
                        # No search: building the problem integrates the braking law.
                        us, _ = timed(lambda pl=planner, g=g, gd=gd, gdd=gdd: exact.solve(pl.problem(0.0, g, gd, gdd),
                                                                                         2.0), 5)
                        res["exact"][-1] = us
                        t_prev = r.t_s
                        continue
                    if approach == "path_consistent":
                        pn = PathConsistentStopProblem(pd, cs, 0.0, g, gd, gdd, use_kernel=False)
                        res["numpy"].append(timed(lambda pn=pn, tp=t_prev: exact.solve(pn, tp))[0])
                    us, r2 = timed(lambda p=p, tp=t_prev: sqp.solve(p, tp))
                    res["sqp10"].append(us)
                    ts["sqp10"].append(r2.t_s if not r2.flagged else np.nan)
                    t_prev = r.t_s
            e, s_ = np.array(ts["exact"]), np.array(ts["sqp10"] or [np.nan] * len(ts["exact"]))
            ok = np.isfinite(s_)
            rows.append((cs_name, approach, np.median(res["exact"]),
                         np.median(res["numpy"]) if res["numpy"] else np.nan,
                         np.median(res["sqp10"]) if res["sqp10"] else np.nan,
                         np.median(res["sqp10"]) / np.median(res["exact"]) if res["sqp10"] else np.nan,
                         np.median(np.abs(s_[ok] - e[ok]) / e[ok]) * 100 if ok.any() else np.nan,
                         100 * (1 - ok.mean()), np.median(e) * 1e3))
    print(f"{'set':7s} {'approach':20s} {'exact[us]':>10s} {'numpy[us]':>10s} {'sqp10[us]':>10s} "
          f"{'ratio':>7s} {'|dt|sqp%':>9s} {'sqp-fail%':>9s} {'t_s[ms]':>8s}")
    for r in rows:
        print(f"{r[0]:7s} {r[1]:20s} {r[2]:10.1f} {r[3]:10.1f} {r[4]:10.1f} {r[5]:7.1f} {r[6]:9.3f} "
              f"{r[7]:9.1f} {r[8]:8.1f}")

    # One whole safety check of approach (1): solve + every r_SZ + 4 x 6 distances.
    human = WalkingMotion()
    for cs_name in ("paper", "franka"):
        cs = constraint_set(cs_name, robot)
        times = []
        for pd in pds:
            sup = Supervisor(pd, make_planner("path_consistent", pd, cs), ExactSolver())
            for k in range(args.states):
                t = 0.1 * k
                h = human.ssls(t)
                obs = HumanObservation(h.a, h.b, h.radius, t)
                sup._check(t, sup.law, obs, None)
                t0 = time.perf_counter_ns()
                sup._check(t, sup.law, obs, None)
                times.append((time.perf_counter_ns() - t0) / 1e3)
        print(f"whole safety check, approach (1), {cs_name}: median {np.median(times):.1f} us")


if __name__ == "__main__":
    main()
