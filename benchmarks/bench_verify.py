"""The dense verification of executed stops: compiled pieces against the NumPy/SciPy ones.

    python benchmarks/bench_verify.py [--seeds 0 1] [--constraints paper franka] [--repeats 3]

Runs the study's simulation (``run_task``: compiled cycle, recording off) of each seed, approach
(1) and (2) and constraint set, keeps the stops it verified, then times :func:`safestop.stops.verify.verify_stop`
on those stops in two variants, alternated, in one process:

* ``reference``: the quintic stop's states from NumPy (``QuinticStop._horner``, its Coulomb
  sign from a second evaluation), the path deviation from SciPy's k-d tree
  (``distance_to_polyline_reference``), as before the compiled pieces;
* ``compiled``: the compiled Horner (``_quintic_kernel.horner_many``), the sign from the same
  evaluation (``Stop.dense_state``), the compiled polyline scan (``distance_to_polyline``).

Prints per cell the stops, the median samples per stop, the median ms per stop of each variant
and whether the two give the same verification (every field, exactly; NaN equals NaN), else the largest
difference of each field that differs.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import astuple

import numpy as np

import safestop.simulation.run as run_module
from machine import machine_line
from safestop.config import default_config
from safestop.factory import make_robot
from safestop.geometry.polyline import distance_to_polyline, distance_to_polyline_reference
from safestop.robot.chain import SerialChain
from safestop.stops import _quintic_kernel
from safestop.stops import verify as verify_module
from safestop.stops.base import Stop
from safestop.stops.quintic import QuinticStop
from safestop.study.runner import Task, run_task


def _reference_dense_state(self, t):
    t = np.atleast_1d(np.asarray(t, dtype=float))
    tau = np.clip(t - self.t_start, 0.0, self.t_s)[:, None]
    q, qd, qdd = self._horner(tau)
    _, qd2, _ = self._horner(tau)  # the second evaluation the Coulomb sign used to make
    return q, qd, qdd, np.where((t >= self.t_end)[:, None], self._final_sign, np.sign(qd2))


def _variant(name: str) -> None:
    if name == "reference":
        QuinticStop.dense_state = _reference_dense_state
        verify_module.distance_to_polyline = distance_to_polyline_reference
    else:
        QuinticStop.dense_state = _compiled_dense_state
        verify_module.distance_to_polyline = distance_to_polyline


_compiled_dense_state = QuinticStop.dense_state


def _captured_stops(cfg_json: str, seed: int, approach: str, cset: str):
    """The stops that the study's run of (seed, approach, set) verified, with their arguments."""
    stops = []
    verify = run_module.verify_stop

    def capture(robot_, stop: Stop, constraints, path, *a, **k):
        stops.append((stop, constraints, path))
        return verify(robot_, stop, constraints, path, *a, **k)

    run_module.verify_stop = capture
    try:
        run_task(cfg_json, Task(seed, approach, cset, "exact"))
    finally:
        run_module.verify_stop = verify
    return stops


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--constraints", nargs="+", default=["paper", "franka"])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(machine_line())
    if _quintic_kernel.horner_many is None:
        raise SystemExit("bench_verify.py compares the compiled pieces: it needs Numba")
    cfg = default_config()
    cfg_json = json.dumps(cfg.model_dump(mode="json"), sort_keys=True)
    robot = make_robot(cfg)
    chain = SerialChain.from_robot(robot)
    print(f"seeds {args.seeds}, the study's runs; ms per verified stop (median)")
    print(f"{'approach':16s} {'set':7s} {'stops':>6s} {'samples':>8s} {'reference':>10s} {'compiled':>9s} "
          f"{'speed-up':>8s} same")
    for approach in ("path_consistent", "quintic"):
        for cset in args.constraints:
            stops = [s for seed in args.seeds for s in _captured_stops(cfg_json, seed, approach, cset)]
            if not stops:
                continue
            times = {"reference": [], "compiled": []}
            results = {}
            for _ in range(args.repeats):
                for name in times:
                    _variant(name)
                    out = []
                    for stop, constraints, path in stops:
                        t0 = time.perf_counter()
                        out.append(verify_module.verify_stop(robot, stop, constraints, path, chain=chain))
                        times[name].append(time.perf_counter() - t0)
                    results[name] = out
            _variant("compiled")
            same = all(np.array_equal(astuple(a), astuple(b), equal_nan=True)
                       for a, b in zip(results["reference"], results["compiled"]))
            # Where they differ: the largest difference of each field over the stops.
            pairs = list(zip(results["reference"], results["compiled"]))
            diff = {f: max(abs(getattr(a, f) - getattr(b, f)) for a, b in pairs)
                    for f in ("worst_torque_ratio", "worst_acceleration_ratio", "path_deviation_joint",
                              "path_deviation_tcp", "start_jump", "final_speed")}
            diff = {f: v for f, v in diff.items() if v != 0.0 and not np.isnan(v)}
            ref, new = (float(np.median(times[k])) * 1e3 for k in ("reference", "compiled"))
            samples = int(np.median([v.samples for v in results["compiled"]]))
            print(f"{approach:16s} {cset:7s} {len(stops):6d} {samples:8d} {ref:10.3f} {new:9.3f} {ref / new:7.2f}x "
                  f"{'yes' if same else 'no: ' + ', '.join(f'{f} {v:.1e}' for f, v in diff.items())}", flush=True)


if __name__ == "__main__":
    main()
