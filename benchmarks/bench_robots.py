"""Cost of one safety check (one ``Supervisor.update``) on each bundled robot, side by side.

    python benchmarks/bench_robots.py [--robots panda ur5 xarm7] [--seeds 0 1 2] [--rounds 3]

For every robot, approach and seed: the seeded random trajectory of the study, the paper's
constraint set, the exact solver, and a person standing far away so that every cycle is a
full check while the robot moves (predict to t*, solve (5)-(6) for t_s, S_r, S_s and r_SZ
of every SSL, distances to the six human SSLs). The robots take turns within each round, so
that they share the machine's state; the figure is the median over all checks of all
rounds, and the ratio is to the Panda's.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from machine import machine_line
from safestop.config import default_config, parse_config
from safestop.factory import make_constraints, make_generator, make_robot, make_solver_from, make_supervisor_settings
from safestop.paths.path_dynamics import PathDynamics
from safestop.stops.planners import make_planner
from safestop.supervisor import HumanObservation, Supervisor

#: The person, far from every robot: each cycle is a check, none starts a stop.
_FAR = (np.array([[4.0, 0.0, 0.95], [4.0, 0.0, 1.62]]), np.array([[4.0, 0.0, 1.45], [4.0, 0.0, 1.62]]),
        np.array([0.20, 0.12]))


def _world(name: str, seeds: list[int]):
    d = default_config().model_dump(mode="json")
    d["robot"]["description"] = name
    cfg = parse_config(d)
    robot = make_robot(cfg)
    gen = make_generator(cfg, robot)
    return cfg, robot, [PathDynamics(robot, gen.sample(s).path) for s in seeds]


def _checks(cfg, robot, pd, approach: str, cycles: int) -> np.ndarray:
    sup = Supervisor(pd, make_planner(approach, pd, make_constraints(cfg, robot, "paper")), make_solver_from(cfg),
                     make_supervisor_settings(cfg))
    a, b, r = _FAR
    q = pd.path.q(0.0)
    out = np.empty(cycles)
    for k in range(cycles):
        t = k * 1e-3
        obs = HumanObservation(a, b, r, t)
        t0 = time.perf_counter()
        res = sup.update(t, obs, q)
        out[k] = time.perf_counter() - t0
        q = res.command.q
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--robots", nargs="+", default=["panda", "ur5", "xarm7"])
    ap.add_argument("--approaches", nargs="+", default=["path_consistent", "quintic"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--cycles", type=int, default=8000, help="checks per run (8 s of the 10 s nominal path)")
    args = ap.parse_args()
    print(machine_line())
    worlds = {n: _world(n, args.seeds) for n in args.robots}
    times: dict[tuple[str, str], list[np.ndarray]] = {}
    for cfg, robot, pds in worlds.values():  # compile and warm every kernel first
        for approach in args.approaches:
            _checks(cfg, robot, pds[0], approach, 200)
    for _ in range(args.rounds):
        for approach in args.approaches:
            for i in range(len(args.seeds)):
                for name, (cfg, robot, pds) in worlds.items():
                    times.setdefault((name, approach), []).append(_checks(cfg, robot, pds[i], approach, args.cycles))
    print(f"{'robot':10s} {'joints':>6s} {'approach':16s} {'median us':>10s} {'p99 us':>8s} {'x panda':>8s}")
    for approach in args.approaches:
        base = None
        for name in args.robots:
            t = np.concatenate(times[(name, approach)]) * 1e6
            med = float(np.median(t))
            base = med if name == args.robots[0] else base
            print(f"{name:10s} {worlds[name][1].nq:6d} {approach:16s} {med:10.1f} {np.percentile(t, 99):8.1f} "
                  f"{med / base:8.2f}")


if __name__ == "__main__":
    main()
