"""Batched Numba kernels versus Pinocchio called from Python, for one batch of states.

Run ``python benchmarks/bench_kernels.py [--reps 20000] [--batch 20]``. Prints the median
time per batch and per state of

* inverse dynamics: ``batch`` calls of ``pinocchio.rnea`` from a Python loop, versus one
  :meth:`SerialChain.rnea` call on the batch (and the bare kernel with a preallocated
  output, i.e. without the wrapper);
* point kinematics: ``forwardKinematics`` + frame placements and velocities from Python
  (as :func:`safestop.robot.kinematics.frame_points_and_velocities` does), versus one
  :meth:`SerialChain.point_kinematics` call.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from machine import machine_line
from safestop.robot import build_panda
from safestop.robot import kernels as k
from safestop.robot.chain import SerialChain

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def median_ns(fn: Callable[[], object], reps: int) -> float:
    """Median wall time of ``fn()`` over ``reps`` calls [ns], after a warm-up."""
    for _ in range(min(reps, 1000)):
        fn()
    times = np.empty(reps)
    clock = time.perf_counter_ns
    for r in range(reps):
        t0 = clock()
        fn()
        times[r] = clock() - t0
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=20000, help="repetitions per measurement")
    parser.add_argument("--batch", type=int, default=20, help="states per batch")
    args = parser.parse_args()
    print(machine_line())
    if not k.NUMBA_AVAILABLE:
        raise SystemExit("numba is not installed: the kernels would run as plain Python")

    robot = build_panda()
    model = robot.pin_model
    data = model.createData()
    chain = SerialChain.from_robot(robot)
    k.warmup()
    rng = np.random.default_rng(0)
    n_t, n = args.batch, robot.nq
    lim = robot.limits
    q = rng.uniform(lim.q_min, lim.q_max, (n_t, n))
    qd = rng.uniform(-lim.qd_max, lim.qd_max, (n_t, n))
    qdd = rng.uniform(-lim.qdd_max, lim.qdd_max, (n_t, n))
    sign = np.sign(qd)
    out = np.empty((n_t, n))
    fids = [int(f) for f in robot.point_frame_ids]
    pos = np.empty((n_t, len(fids), 3))
    vel = np.empty_like(pos)
    table, points, grav = chain._table, chain._points, chain.gravity

    def pin_rnea() -> None:
        for t in range(n_t):
            pin.rnea(model, data, q[t], qd[t], qdd[t])

    def pin_points() -> None:
        for t in range(n_t):
            pin.forwardKinematics(model, data, q[t], qd[t])
            for j, fid in enumerate(fids):
                pos[t, j] = pin.updateFramePlacement(model, data, fid).translation
                vel[t, j] = pin.getFrameVelocity(model, data, fid, _LWA).linear

    cases = [
        ("rnea", f"pinocchio.rnea x {n_t} (no friction)", pin_rnea),
        ("rnea", "SerialChain.rnea (friction, sign(qd))", lambda: chain.rnea(q, qd, qdd)),
        ("rnea", "SerialChain.rnea (friction, given sign)",
         lambda: chain.rnea(q, qd, qdd, sign)),
        ("rnea", "kernels.rnea_batch (bare, out given)",
         lambda: k.rnea_batch(table, grav, q, qd, qdd, sign, k.FRICTION_GIVEN_SIGN, out, k.SINCOS_LIBRARY)),
        ("rnea", "kernels.rnea_batch (bare, out given, vectorised sin/cos)",
         lambda: k.rnea_batch(table, grav, q, qd, qdd, sign, k.FRICTION_GIVEN_SIGN, out, k.SINCOS_VECTOR)),
        ("points", f"pinocchio FK + {len(fids)} frame vel x {n_t}", pin_points),
        ("points", "SerialChain.point_kinematics", lambda: chain.point_kinematics(q, qd)),
        ("points", "kernels.point_kinematics_batch (bare)",
         lambda: k.point_kinematics_batch(table, points, q, qd, pos, vel, k.SINCOS_LIBRARY)),
        ("points", "kernels.point_kinematics_batch (bare, vectorised sin/cos)",
         lambda: k.point_kinematics_batch(table, points, q, qd, pos, vel, k.SINCOS_VECTOR)),
    ]
    print(f"Panda, batch of {n_t} states, median over {args.reps} reps "
          f"(pinocchio {pin.__version__})")
    header = f"{'':7}{'method':44}{'per batch [us]':>15}{'per state [us]':>15}{'speed-up':>10}"
    print(header)
    print("-" * len(header))
    base: dict[str, float] = {}
    for group, label, fn in cases:
        t = median_ns(fn, args.reps) / 1e3
        base.setdefault(group, t)
        print(f"{group:7}{label:44}{t:15.2f}{t / n_t:15.3f}{base[group] / t:9.1f}x")


if __name__ == "__main__":
    main()
