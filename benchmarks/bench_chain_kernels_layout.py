"""The batched chain kernels in their chunked, vectorised layout against the layout before it.

    python benchmarks/bench_chain_kernels_layout.py [--baseline 3890ab7] [--batch 1 10 20 41 1300]
        [--repeats 3]

``kernels.rnea_batch_into`` and ``kernels.point_kinematics_batch`` loop over the joints outside
and over the states of a batch inside. Up to 3890ab7 every per-state quantity was a row of a
(rows, T) work array and the indices were signed: LLVM's loop vectoriser gave up ("too many
memory checks needed": the rows' distances were known only at run time), and lifting its budget
(an LLVM option of the whole process) vectorised the loops without making them faster. Now the
states go in chunks of ``kernels._CHUNK``, each joint has a block of rows at a fixed distance
from its parent's, and the indices are unsigned, so the loops vectorise without runtime checks.

The benchmark loads the kernels module of ``--baseline`` from git (``git show``) beside today's,
and times both in alternated child processes (``--repeats`` each, no kernel cache), each kernel
called in a compiled loop (no dispatcher overhead), on the same seeded Panda states. It prints
the median ns per state of each kernel for each batch size (1 is the controller, 10 a block of
approach (2)'s stop-time search, 20 a whole feasibility test, 41 the swept distance's instants,
1300 the dense verification of a ``franka`` stop), the packed and scalar multiply/add/subtract
instructions of each build, and whether the two give the same numbers bit for bit.
"""

from __future__ import annotations

import argparse
import importlib.util
import inspect
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from machine import machine_line

ROOT = Path(__file__).resolve().parents[1]


def _load(build: str, baseline: str, tmp: Path):
    if build == "now":
        from safestop.robot import kernels

        return kernels
    src = tmp / f"kernels_{baseline}.py"
    src.write_text(subprocess.run(["git", "show", f"{baseline}:src/safestop/robot/kernels.py"], cwd=ROOT,
                                  check=True, capture_output=True, text=True).stdout)
    spec = importlib.util.spec_from_file_location(f"kernels_{baseline}", src)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # Numba's cache locates a module through sys.modules
    spec.loader.exec_module(mod)
    return mod


def _child(build: str, baseline: str, batches: list[int], reps: int, out_dir: Path) -> None:
    import warnings

    warnings.filterwarnings("ignore", message="Inspection disabled")  # a warm cache: counts from the first run
    import numba

    from safestop.robot import build_panda
    from safestop.robot.chain import SerialChain

    k = _load(build, baseline, out_dir)
    rnea, fk = k.rnea_batch_into, k.point_kinematics_batch

    params = inspect.signature(rnea.py_func).parameters
    if "trig" in params:  # since robot.trig: time the vectorised sine and cosine (the C library's are the old numbers)
        trig = k.SINCOS_VECTOR

        @numba.njit
        def rnea_loop(table, g, q, qd, qdd, sign, out, work, reps):
            for _ in range(reps):
                rnea(table, g, q, qd, qdd, sign, k.FRICTION_GIVEN_SIGN, out, work, q.shape[0], trig)

        @numba.njit
        def fk_loop(table, points, q, qd, pos, vel, reps):
            for _ in range(reps):
                fk(table, points, q, qd, pos, vel, trig)
    elif "n_t" in params:  # since 9645cb5: the row count
        @numba.njit
        def rnea_loop(table, g, q, qd, qdd, sign, out, work, reps):
            for _ in range(reps):
                rnea(table, g, q, qd, qdd, sign, k.FRICTION_GIVEN_SIGN, out, work, q.shape[0])
    else:
        @numba.njit
        def rnea_loop(table, g, q, qd, qdd, sign, out, work, reps):
            for _ in range(reps):
                rnea(table, g, q, qd, qdd, sign, k.FRICTION_GIVEN_SIGN, out, work)

    if "trig" not in params:
        @numba.njit
        def fk_loop(table, points, q, qd, pos, vel, reps):
            for _ in range(reps):
                fk(table, points, q, qd, pos, vel)

    robot = build_panda()
    chain = SerialChain.from_robot(robot)
    table, points = chain._table, chain._points
    rng = np.random.default_rng(0)
    n, lim = robot.nq, robot.limits
    result: dict = {"rnea": {}, "fk": {}}
    for n_t in batches:
        q = rng.uniform(lim.q_min, lim.q_max, (n_t, n))
        qd = rng.uniform(-lim.qd_max, lim.qd_max, (n_t, n))
        qdd = rng.uniform(-5.0, 5.0, (n_t, n))
        sign, out = np.sign(qd), np.empty((n_t, n))
        work = k.rnea_workspace(n) if hasattr(k, "rnea_workspace") else np.empty((15 + 15 * n, n_t))
        pos, vel = np.empty((n_t, points.shape[0], 3)), np.empty((n_t, points.shape[0], 3))
        calls = max(20, reps // n_t)
        for name, loop, a in (("rnea", rnea_loop, (table, chain.gravity, q, qd, qdd, sign, out, work)),
                              ("fk", fk_loop, (table, points, q, qd, pos, vel))):
            loop(*a, 1)
            times = []
            for _ in range(5):
                t0 = time.perf_counter_ns()
                loop(*a, calls)
                times.append((time.perf_counter_ns() - t0) / calls / n_t)
            result[name][str(n_t)] = float(np.median(times))
        np.save(out_dir / f"{build}_{n_t}.npy", np.concatenate([out.ravel(), pos.ravel(), vel.ravel()]))
    for name, fn in (("rnea", rnea), ("fk", fk)):
        asm = "\n".join(fn.inspect_asm().values())
        result[f"{name}_packed"] = len(re.findall(r"\tv(?:mul|add|sub)pd", asm))
        result[f"{name}_scalar"] = len(re.findall(r"\tv(?:mul|add|sub)sd", asm))
    (out_dir / f"{build}.json").write_text(json.dumps(result))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="3890ab7", help="the commit whose kernels module is compared")
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 10, 20, 41, 1300])
    ap.add_argument("--reps", type=int, default=200000, help="states per timed loop")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--child", choices=["before", "now"], help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(args.child, args.baseline, args.batch, args.reps, Path(args.out))
        return
    print(machine_line())
    runs: dict[str, list[dict]] = {"before": [], "now": []}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            for build in runs:
                cmd = [sys.executable, __file__, "--child", build, "--baseline", args.baseline, "--out", tmp,
                       "--reps", str(args.reps), "--batch", *map(str, args.batch)]
                subprocess.run(cmd, check=True, env={**os.environ, "NUMBA_CACHE_DIR": tmp})
                runs[build].append(json.loads((Path(tmp) / f"{build}.json").read_text()))
        same = {n_t: np.array_equal(np.load(Path(tmp) / f"before_{n_t}.npy"), np.load(Path(tmp) / f"now_{n_t}.npy"))
                for n_t in args.batch}
    print(f"{args.repeats} alternated runs per build ({args.baseline} / today's tree); medians over them; ns per state")
    print(f"{'batch':>6s} {'RNEA before':>12s} {'now':>7s} {'speed-up':>8s} {'FK before':>10s} {'now':>7s} "
          f"{'speed-up':>8s} same")
    for n_t in args.batch:
        r = [float(np.median([x["rnea"][str(n_t)] for x in runs[b]])) for b in runs]
        f = [float(np.median([x["fk"][str(n_t)] for x in runs[b]])) for b in runs]
        print(f"{n_t:6d} {r[0]:12.0f} {r[1]:7.0f} {r[0] / r[1]:7.2f}x {f[0]:10.0f} {f[1]:7.0f} {f[0] / f[1]:7.2f}x "
              f"{'yes' if same[n_t] else 'NO'}")
    for build, rs in runs.items():
        print(f"{build}: RNEA {rs[0]['rnea_packed']} packed / {rs[0]['rnea_scalar']} scalar, FK "
              f"{rs[0]['fk_packed']} packed / {rs[0]['fk_scalar']} scalar multiply/add/subtract instructions")


if __name__ == "__main__":
    main()
