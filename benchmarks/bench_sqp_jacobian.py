"""SQP-10: the supervisor's SLSQP solve with its own constraint Jacobian against SciPy's finite differences.

The SQP baseline's constraint Jacobian (safestop.stops.solvers.SQPSolver) is the forward
difference SciPy would take, without its re-evaluation of the constraints at x and at x + h e_1
(on which they do not depend). This benchmark solves the same states both ways, checks that
every answer is bit for bit the same, and prints the median time per solve and the constraint
evaluations spent.

    python benchmarks/bench_sqp_jacobian.py [--states N] [--seeds K]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from scipy.optimize import minimize

from machine import machine_line
from safestop.paths.path_dynamics import PathDynamics
from safestop.paths.random_trajectory import RandomTrajectoryGenerator
from safestop.robot.panda import PANDA_READY, build_panda
from safestop.stops import SQPSolver, constraint_set
from safestop.stops.planners import make_planner


def scipy_differences(problem, t_prev, settings, max_iter=10):
    """The SQP-10 solve with SciPy approximating the constraint Jacobians (the code before)."""
    s = settings
    t0 = float(np.clip(t_prev, s.t_min, s.t_max))
    count = [0]

    def cons(x):
        count[0] += 1
        return 1.0 - problem.ratios(float(np.clip(x[0], s.t_min, s.t_max))).ravel()

    constraints = [{"type": "ineq", "fun": cons},
                   {"type": "ineq", "fun": lambda x: np.array([x[1] - (x[0] - t_prev), x[1] + (x[0] - t_prev)])}]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = minimize(lambda x: s.w0 * x[0] + s.w1 * x[1], np.array([t0, abs(t0 - t_prev)]),
                       jac=lambda x: np.array([s.w0, s.w1]), method="SLSQP",
                       bounds=[(s.t_min, s.t_max), (0.0, s.t_max - s.t_min + abs(t_prev))],
                       constraints=constraints, options={"maxiter": max_iter, "ftol": 1e-9})
    return float(np.clip(res.x[0], s.t_min, s.t_max)), count[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=40)
    ap.add_argument("--seeds", type=int, default=2)
    args = ap.parse_args()
    print(machine_line())
    robot = build_panda()
    gen = RandomTrajectoryGenerator(robot, PANDA_READY)
    solver = SQPSolver()
    print("| set | approach | SciPy differences [us] | own Jacobian [us] | speed-up | constraint evaluations "
          "(SciPy / own) | identical answers |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for cs in ("paper", "franka"):
        for approach in ("path_consistent", "quintic"):
            t_old, t_new, n_old, n_new, same, total = [], [], 0, 0, 0, 0
            for seed in range(args.seeds):
                pd = PathDynamics(robot, gen.sample(seed).path)
                planner = make_planner(approach, pd, constraint_set(cs, robot))
                t_prev = 2.0
                for g in np.linspace(0.01, 0.99, args.states):
                    problem = planner.problem(0.0, float(g), 0.1, 0.0)
                    a = time.perf_counter()
                    raw_old, k = scipy_differences(problem, t_prev, solver.settings)
                    b = time.perf_counter()
                    res = solver.solve(problem, t_prev)
                    c = time.perf_counter()
                    t_old.append(b - a)
                    t_new.append(c - b)
                    n_old += k
                    n_new += res.evaluations - 1
                    total += 1
                    same += raw_old == res.raw_t_s
                    t_prev = res.t_s
            mo, mn = np.median(t_old) * 1e6, np.median(t_new) * 1e6
            print(f"| {cs} | {approach} | {mo:.0f} | {mn:.0f} | {mo / mn:.2f}x | {n_old / total:.1f} / "
                  f"{n_new / total:.1f} | {same} / {total} |")


if __name__ == "__main__":
    main()
