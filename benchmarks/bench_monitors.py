"""What the monitors and the verified stops cost per safety check.

    python benchmarks/bench_monitors.py [--seconds 3] [--repeat 3]

Drives one supervisor per configuration through the same cycles (the study's first
trajectory, the default walking person, the measured state equal to the last command, so
that the robot stops and resumes as in a run) and prints the median and p90 wall time of
``Supervisor.update`` over the cycles that ran a safety check:

- ``paper``: the paper's behaviour (no monitors, t_max fallback, no verified stops);
- ``+ monitors``: the same with the tracking, rest and human-speed monitors on;
- ``library``: the library's defaults (monitors, fallback chain, verified stops), started
  on the nominal law like the others.

and, for verified mode, the cost of the refinement per stop it refines (the dense checks at
0.1 ms of the executed stop) and per dense check. Repeats interleave the configurations and
keep each one's best median (the machine is shared).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from machine import machine_line
from safestop.config import default_config
from safestop.factory import make_constraints, make_generator, make_human, make_robot, make_solver_from
from safestop.paths.path_dynamics import PathDynamics
from safestop.stops.planners import default_chain, make_planner
from safestop.supervisor import HumanObservation, Supervisor, SupervisorSettings

CONFIGS = {
    "paper": SupervisorSettings.paper(),
    "+ monitors": SupervisorSettings.paper(tracking_limit=0.02, rest_speed_limit=0.5, human_speed_max=3.2),
    "library": SupervisorSettings(start_stopped=False),
}


def run(pd, approach, cs, solver, human, settings, seconds):
    sup = Supervisor(pd, make_planner(approach, pd, cs, chain=default_chain(pd.robot)), solver, settings)
    table = human.ssls_many(np.arange(int(seconds / 1e-3)) * 1e-3)
    q = pd.path.q(0.0)
    qd = np.zeros(pd.robot.nq)
    times = []
    for k in range(table.a.shape[0]):
        t = k * 1e-3
        obs = HumanObservation(table.a[k], table.b[k], table.radius, t)
        t0 = time.perf_counter()
        out = sup.update(t, obs, q, qd)
        dt = time.perf_counter() - t0
        if out.diagnostics.checked:
            times.append(dt)
        qd = (out.command.q - q) / 1e-3
        q = out.command.q
    return np.array(times), sup


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=3.0, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(machine_line())
    cfg = default_config()
    robot = make_robot(cfg)
    path = make_generator(cfg, robot).sample(0).path
    pd = PathDynamics(robot, path, chain=default_chain(robot))
    cs = make_constraints(cfg, robot, "paper")
    solver = make_solver_from(cfg)
    human = make_human(cfg)
    for approach in ("path_consistent", "quintic"):
        run(pd, approach, cs, solver, human, CONFIGS["library"], 0.5)  # compile and warm up
        best: dict[str, tuple[float, float]] = {}
        verified = []
        for _ in range(args.repeat):
            for name, settings in CONFIGS.items():
                times, sup = run(pd, approach, cs, solver, human, settings, args.seconds)
                med, p90 = float(np.median(times)) * 1e6, float(np.percentile(times, 90)) * 1e6
                if name not in best or med < best[name][0]:
                    best[name] = (med, p90)
                if name == "library" and sup.n_verified:
                    verified.append((sup.verify_seconds / sup.n_verified, sup.verify_seconds / sup.n_dense_checks,
                                     sup.n_dense_checks / sup.n_verified, sup.verify_added / sup.n_verified))
        base = best["paper"][0]
        print(f"approach {approach}: median / p90 wall time of a checking cycle [us]")
        for name, (med, p90) in best.items():
            print(f"  {name:12s} {med:8.1f} / {p90:8.1f}   ({med - base:+.1f} us against paper)")
        if verified:
            v = np.array(verified).min(axis=0)
            print(f"  verified mode: {v[0] * 1e6:.0f} us per refined (executed) stop, {v[1] * 1e6:.0f} us per dense "
                  f"check, {v[2]:.1f} dense checks per stop, t_s lengthened by {v[3] * 1e3:.2f} ms on average")


if __name__ == "__main__":
    main()
