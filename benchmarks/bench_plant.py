"""The simulated robot's plant step and controller: Pinocchio versus the compiled kernels.

Run ``python benchmarks/bench_plant.py [--robot panda] [--reps 20000]``. Prints the median
time per call [us] of

* ``Plant.step`` (2 sub-steps of ABA + friction) and ``ComputedTorqueController.torque``
  (RNEA + friction + saturation) on the Pinocchio path (``kernel=False``);
* the same two methods on the kernel path (``kernel=True``), called from Python;
* the bare ``njit`` functions :func:`~safestop.robot.forward_dynamics.plant_step` and
  :func:`~safestop.robot.forward_dynamics.computed_torque` with preallocated outputs;
* one control period (torque, then step) inside a compiled loop of 1000 periods, per period;
* for scale, one bare ``pinocchio.aba`` and ``pinocchio.rnea`` call from Python.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from machine import machine_line
from safestop import load_robot
from safestop.robot import forward_dynamics as fd
from safestop.simulation.plant import ComputedTorqueController, Plant

DT = 1e-3
N_LOOP = 1000


def median_us(fn: Callable[[], object], reps: int) -> float:
    """Median wall time of ``fn()`` over ``reps`` calls [us], after a warm-up."""
    for _ in range(min(reps, 1000)):
        fn()
    times = np.empty(reps)
    clock = time.perf_counter_ns
    for r in range(reps):
        t0 = clock()
        fn()
        times[r] = clock() - t0
    return float(np.median(times)) * 1e-3


def _make_loop():
    from numba import njit

    @njit(cache=False, nogil=True)
    def loop(table_c, grav_c, table_p, grav_p, q, qd, q_refs, qd_refs, qdd_refs, kp, kd,
             tau_max, inv_s, dt, substeps, work, tau, sat, qdd):
        n_sat = 0
        for k in range(q_refs.shape[0]):
            n_sat += fd.computed_torque(table_c, grav_c, q, qd, q_refs[k], qd_refs[k],
                                        qdd_refs[k], kp, kd, tau_max, inv_s, work, tau, sat)
            fd.plant_step(table_p, grav_p, q, qd, tau, inv_s, dt, substeps, work, q, qd, qdd)
        return n_sat

    return loop


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="panda", help="bundled robot name")
    parser.add_argument("--reps", type=int, default=20000, help="repetitions per measurement")
    args = parser.parse_args()
    print(machine_line())
    if not fd.NUMBA_ENABLED:
        raise SystemExit("numba is missing or disabled: the kernels would run as plain Python")
    fd.warmup()

    robot = load_robot(args.robot)
    n = robot.nq
    q0 = 0.5 * (robot.limits.q_min + robot.limits.q_max)
    rng = np.random.default_rng(0)
    qd0 = rng.uniform(-0.5, 0.5, n)
    q_ref, qd_ref, qdd_ref = q0 + 0.01, qd0 + 0.02, rng.uniform(-1.0, 1.0, n)
    tau_hold = rng.uniform(-5.0, 5.0, n)

    rows: list[tuple[str, float, float]] = []
    plants = {k: Plant(robot, q0, kernel=k) for k in (False, True)}
    ctrls = {k: ComputedTorqueController(robot, kernel=k) for k in (False, True)}

    def step(plant: Plant) -> Callable[[], None]:
        def run() -> None:
            plant.q, plant.qd = q0, qd0  # the same state every call
            plant.step(tau_hold, DT)
        return run

    t_step = {k: median_us(step(p), args.reps) for k, p in plants.items()}
    t_torque = {k: median_us(lambda c=c: c.torque(q0, qd0, q_ref, qd_ref, qdd_ref), args.reps)
                for k, c in ctrls.items()}
    rows.append(("Pinocchio, Plant / Controller (kernel=False)", t_step[False], t_torque[False]))
    rows.append(("kernels via Plant / Controller (kernel=True)", t_step[True], t_torque[True]))

    ctrl, plant = ctrls[True], plants[True]
    table, grav = plant.chain._table, plant.chain.gravity
    work = fd.aba_workspace(n)
    q1, qd1, qdd1, tau = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    sat = np.empty(n, dtype=np.bool_)
    inv_s = 1.0 / plant.smoothing
    kp, kd = float(ctrl.gains.kp), float(ctrl.gains.kd)
    t_bare_step = median_us(lambda: fd.plant_step(table, grav, q0, qd0, tau_hold, inv_s, DT,
                                                  plant.substeps, work, q1, qd1, qdd1), args.reps)
    t_bare_torque = median_us(lambda: fd.computed_torque(table, grav, q0, qd0, q_ref, qd_ref,
                                                         qdd_ref, kp, kd, ctrl.tau_max, inv_s,
                                                         work, tau, sat), args.reps)
    rows.append(("bare njit functions from Python", t_bare_step, t_bare_torque))

    loop = _make_loop()
    t = np.arange(N_LOOP)[:, None] * DT
    w = 2.0 * np.pi * np.linspace(0.1, 0.2, n)
    q_refs = q0 + 0.2 * np.sin(w * t)
    qd_refs = 0.2 * w * np.cos(w * t)
    qdd_refs = -0.2 * w * w * np.sin(w * t)

    def run_loop() -> None:
        loop(table, grav, table, grav, q0.copy(), np.zeros(n), q_refs, qd_refs, qdd_refs, kp,
             kd, ctrl.tau_max, inv_s, DT, plant.substeps, work, tau, sat, qdd1)

    run_loop()  # compile
    t_loop = median_us(run_loop, max(20, args.reps // 200)) / N_LOOP

    model = robot.pin_model
    data = model.createData()
    t_aba = median_us(lambda: pin.aba(model, data, q0, qd0, tau_hold), args.reps)
    t_rnea = median_us(lambda: pin.rnea(model, data, q0, qd0, qdd_ref), args.reps)

    print(f"{args.robot} (n = {n}), {plant.substeps} sub-steps, median us per call")
    print(f"{'':48s} {'Plant.step':>11s} {'torque':>9s} {'both':>9s}")
    for label, a, b in rows:
        print(f"{label:48s} {a:11.2f} {b:9.2f} {a + b:9.2f}")
    print(f"{'compiled loop of ' + str(N_LOOP) + ' periods (per period)':48s} "
          f"{'':11s} {'':9s} {t_loop:9.2f}")
    print(f"for scale: pinocchio.aba {t_aba:.2f} us, pinocchio.rnea {t_rnea:.2f} us per call")


if __name__ == "__main__":
    main()
