"""Where a whole study run's time goes on the compiled cycle, outside and inside the loop.

    python benchmarks/profile_run.py [--seeds 1 2] [--constraints franka] [--approach quintic]
                                     [--time-cap 120] [--repeats 2]

Runs the study's simulations (the default configuration and the study's options: record off,
stop verification on, the compiled cycle) the way a study worker runs them, the path and its
tables built first (as ``study.runner._trajectory`` does), and times with ``perf_counter``
wrappers:

- *setup*: the trajectory sample and its :class:`~safestop.paths.path_dynamics.PathDynamics`,
  and what :func:`~safestop.simulation.run.simulate` builds before its first cycle;
- *compiled loop*: :meth:`CompiledCycle.run`, the cycles without a decision, less its own
  Python around ``run_cycles`` (next line);
- *loop entry and exit*: ``CompiledCycle._load`` and ``_store`` (the supervisor's state into
  the loop's arrays and back);
- *decision cycles*: the cycles that go through ``Supervisor.update`` (a transition, a danger,
  every 1000th cycle), with the plant, the controller and the clearance of those cycles;
- *verification*: the dense check of every executed stop after the run (``verify_stop``);
- *summary*: the rest, the run's summary from its per-cycle columns.

The figures are the seconds of each part over all the runs, with its share and its cost per
simulated cycle, the minimum over ``--repeats`` (the first run of the process compiles or
loads the kernels and is not counted).
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import safestop.simulation.compiled_cycle as cc
import safestop.simulation.run as run_module
from machine import machine_line
from safestop import factory
from safestop.config import default_config
from safestop.paths.path_dynamics import PathDynamics

TOTALS: dict[str, float] = defaultdict(float)
#: perf_counter at the start of the present simulate call and at its first loop call.
MARKS: dict[str, float | None] = {"start": None, "first": None}


def _timed(owner, name: str, key: str) -> None:
    fn = getattr(owner, name)

    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        if key == "run" and MARKS["first"] is None:
            MARKS["first"] = t0
        try:
            return fn(*args, **kwargs)
        finally:
            TOTALS[key] += time.perf_counter() - t0

    setattr(owner, name, wrapper)


def _instrument() -> None:
    _timed(cc.CompiledCycle, "run", "run")
    _timed(cc.CompiledCycle, "_load", "load")
    _timed(cc.CompiledCycle, "_store", "store")
    _timed(run_module, "verify_stop", "verify")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--constraints", default="franka")
    ap.add_argument("--approach", default="quintic")
    ap.add_argument("--time-cap", type=float, default=120.0, help="simulated seconds per run (the study's: 120)")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    if args.repeats < 1 or args.time_cap <= 0:
        ap.error("--repeats must be >= 1 and --time-cap > 0")
    print(machine_line())
    cfg = default_config()
    robot = factory.make_robot(cfg)
    gen = factory.make_generator(cfg, robot)
    human = factory.make_human(cfg)

    def run(seed: int, cap: float) -> tuple[float, float, int, float, dict]:
        t0 = time.perf_counter()
        sample = gen.sample(seed)
        pd = PathDynamics(robot, sample.path)
        t_traj = time.perf_counter() - t0
        opts = factory.make_options(cfg)
        opts.record = False
        opts.time_cap = cap
        t1 = time.perf_counter()
        MARKS["start"], MARKS["first"] = t1, None
        constraints = factory.make_constraints(cfg, robot, args.constraints)
        res = run_module.simulate(robot, sample.path, constraints, args.approach, factory.make_solver_from(cfg),
                                  human=human, settings=factory.make_supervisor_settings(cfg),
                                  options=opts, pd=pd)
        if not res.summary["cycle_path"] == "compiled":
            raise SystemExit(f"this run is not on the compiled cycle: {res.summary['cycle_path']}")
        total = time.perf_counter() - t1
        # What simulate builds before its first cycle (the supervisor, the plant, the arrays).
        TOTALS["setup_sim"] += (MARKS["first"] or t1) - t1
        # simulate's wall_seconds runs from its start to its last cycle; verify_seconds from
        # there to the end of the summary's timing (the verification and the summary).
        return t_traj, total, int(res.summary["cycles"]), float(res.summary["wall_seconds"]), res.summary

    _instrument()
    run(args.seeds[0], 1.0)  # compile or load every kernel
    best: dict[str, float] | None = None
    for _ in range(args.repeats):
        TOTALS.clear()
        parts: dict[str, float] = defaultdict(float)
        cycles = python_cycles = stops = 0
        for seed in args.seeds:
            t_traj, total, n, loop_wall, s = run(seed, args.time_cap)
            cycles += n
            python_cycles += n - int(s["compiled_cycles"])
            stops += int(s["r_stops"])
            parts["setup"] += t_traj
            parts["wall"] += total
            parts["loop_wall"] += loop_wall
        run_py = TOTALS["run"] - TOTALS["load"] - TOTALS["store"]
        # The loop's Python around run_cycles (the argument list, the plant's arrays) is small
        # and stays with the loop.
        row = {
            "setup": parts["setup"] + TOTALS["setup_sim"],
            "compiled loop": run_py,
            "loop entry and exit": TOTALS["load"] + TOTALS["store"],
            "decision cycles": parts["loop_wall"] - TOTALS["run"] - TOTALS["setup_sim"],
            "verification": TOTALS["verify"],
            "summary": parts["wall"] - parts["loop_wall"] - TOTALS["verify"],
        }
        row["total"] = parts["setup"] + parts["wall"]
        if best is None or row["total"] < best["total"]:
            best = row
            meta = (cycles, python_cycles, stops)
    assert best is not None
    cycles, python_cycles, stops = meta
    print(f"approach {args.approach}, set {args.constraints}, seeds {args.seeds}, cap {args.time_cap:g} s: "
          f"{cycles} cycles ({python_cycles} through Supervisor.update), {stops} stops; "
          f"best of {args.repeats} repeats")
    print(f"{'part':22s} {'seconds':>8s} {'share':>7s} {'us/cycle':>9s}")
    for key, sec in best.items():
        share = sec / best["total"] * 100
        print(f"{key:22s} {sec:8.3f} {share:6.1f}% {sec / cycles * 1e6:9.2f}")
    print(f"per decision cycle: {best['decision cycles'] / max(python_cycles, 1) * 1e6:.0f} us; "
          f"per verified stop: {best['verification'] / max(stops, 1) * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
