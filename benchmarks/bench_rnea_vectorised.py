"""Does vectorising the batched RNEA pay? The kernel as shipped against a SIMD build of it.

    python benchmarks/bench_rnea_vectorised.py [--batch 20 1300] [--reps 20000] [--repeats 3]

``kernels.rnea_batch_into`` loops over the joints outside and over the states of the batch
inside, so its inner loops are the kind LLVM's loop vectoriser handles. It does not vectorise
them: each inner loop reads and writes some 30 rows of one work array at offsets known only at
run time, and the runtime alias checks that this needs exceed LLVM's default budget (the remark
is "loop not vectorized: too many memory checks needed"). The ``vectorised`` build lifts the
budget (LLVM's ``-runtime-memory-check-threshold`` and ``-vectorize-memory-check-threshold``,
options of the whole process, so only in a child process here) and compiles the same Python
function; the ``shipped`` build compiles it in a child without them. The children alternate
(``--repeats`` each), with no kernel cache, and report:

* the packed (``v*pd``) and scalar (``v*sd``) multiply/add/subtract instructions of the build;
* the median time per state for each batch size (20 is a feasibility test of approach (2),
  about 1300 the dense verification of a ``franka`` stop), on the same seeded states;
* whether the torques of the two builds are the same bit for bit (no fast-math: each lane does
  the scalar operations in the same order);
* the part of a state that no vectorisation of these loops touches: the sine and cosine of every
  joint angle (libm, called from a compiled loop over the same states).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from machine import machine_line


def _sincos_ns_per_state(q: np.ndarray, reps: int) -> float:
    import math

    import numba

    @numba.njit
    def sincos(q, out):
        for t in range(q.shape[0]):
            for i in range(q.shape[1]):
                out[t, i] = math.cos(q[t, i]) + math.sin(q[t, i])

    out = np.empty_like(q)
    sincos(q, out)
    times = []
    for _ in range(reps):
        t0 = time.perf_counter_ns()
        sincos(q, out)
        times.append(time.perf_counter_ns() - t0)
    return float(np.median(times)) / q.shape[0]


def _child(build: str, batches: list[int], reps: int, out_dir: Path) -> None:
    import llvmlite.binding as llvm

    if build == "vectorised":
        llvm.set_option("", "--runtime-memory-check-threshold=100000")
        llvm.set_option("", "--vectorize-memory-check-threshold=100000")
    import numba

    from safestop.robot import build_panda
    from safestop.robot import kernels as k
    from safestop.robot.chain import SerialChain

    robot = build_panda()
    chain = SerialChain.from_robot(robot)
    fn = numba.njit(fastmath=False, nogil=True)(k.rnea_batch_into.py_func)
    rng = np.random.default_rng(0)
    n, lim = robot.nq, robot.limits
    result = {"ns_per_state": {}}
    for n_t in batches:
        q = rng.uniform(lim.q_min, lim.q_max, (n_t, n))
        qd = rng.uniform(-lim.qd_max, lim.qd_max, (n_t, n))
        qdd = rng.uniform(-5.0, 5.0, (n_t, n))
        sign, out, work = np.sign(qd), np.empty((n_t, n)), np.empty((15 + 15 * n, n_t))
        args = (chain._table, chain.gravity, q, qd, qdd, sign, k.FRICTION_GIVEN_SIGN, out, work)
        fn(*args)
        times = []
        for _ in range(max(200, reps * batches[0] // n_t)):
            t0 = time.perf_counter_ns()
            fn(*args)
            times.append(time.perf_counter_ns() - t0)
        result["ns_per_state"][str(n_t)] = float(np.median(times)) / n_t
        result.setdefault("sincos_ns_per_state", {})[str(n_t)] = _sincos_ns_per_state(q, max(200, reps // 10))
        np.save(out_dir / f"{build}_{n_t}.npy", out)
    asm = next(iter(fn.inspect_asm().values()))
    result["packed"] = len(re.findall(r"\tv(?:mul|add|sub)pd", asm))
    result["scalar"] = len(re.findall(r"\tv(?:mul|add|sub)sd", asm))
    (out_dir / f"{build}.json").write_text(json.dumps(result))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, nargs="+", default=[20, 1300])
    ap.add_argument("--reps", type=int, default=20000, help="calls for the smallest batch")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--child", choices=["shipped", "vectorised"], help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    args = ap.parse_args()
    print(machine_line())
    if args.child:
        _child(args.child, args.batch, args.reps, Path(args.out))
        return
    runs: dict[str, list[dict]] = {"shipped": [], "vectorised": []}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            for build in runs:
                cmd = [sys.executable, __file__, "--child", build, "--out", tmp, "--reps", str(args.reps),
                       "--batch", *map(str, args.batch)]
                subprocess.run(cmd, check=True)
                runs[build].append(json.loads((Path(tmp) / f"{build}.json").read_text()))
        same = {n_t: np.array_equal(np.load(Path(tmp) / f"shipped_{n_t}.npy"),
                                    np.load(Path(tmp) / f"vectorised_{n_t}.npy")) for n_t in args.batch}
    print(f"{args.repeats} alternated runs per build; medians over them")
    print(f"{'batch':>6s} {'shipped ns/state':>17s} {'vectorised ns/state':>20s} {'speed-up':>8s} same")
    for n_t in args.batch:
        a, b = (float(np.median([r["ns_per_state"][str(n_t)] for r in runs[x]])) for x in runs)
        print(f"{n_t:6d} {a:17.1f} {b:20.1f} {a / b:7.2f}x {'yes' if same[n_t] else 'NO'}")
    for build, rs in runs.items():
        print(f"{build}: {rs[0]['packed']} packed and {rs[0]['scalar']} scalar multiply/add/subtract instructions")
    for n_t in args.batch:
        sc = float(np.median([r["sincos_ns_per_state"][str(n_t)] for rs in runs.values() for r in rs]))
        print(f"batch {n_t}: the {n_t}x7 sines and cosines alone take {sc:.1f} ns per state")


if __name__ == "__main__":
    main()
