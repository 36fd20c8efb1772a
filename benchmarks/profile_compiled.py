"""Where a compiled simulated cycle spends its time, by ``perf`` samples, per compiled function.

    python benchmarks/profile_compiled.py [--constraints paper] [--approach quintic]
                                          [--seeds 0 1 2 3 4 5] [--time-cap 30] [--top 25]

``perf`` cannot name the functions that Numba compiles: they live in anonymous JIT memory. This
script runs ``perf record`` (Linux ``perf``, 5.9 or later) on a child process that runs the
study's closed loop (the study configuration, the compiled cycle) for the given seeds. The child
first runs one short simulation so that every kernel is compiled or loaded, then enables the
sampling through perf's control FIFO, runs the seeds, and disables it again; before it exits it
writes ``perf``'s JIT symbol map (``perf-<pid>.map`` in the temporary directory ``perf`` reads)
with the address of every function in Numba's code libraries. The parent prints the child's us
per simulated cycle and the ``perf report`` of the symbols with the most samples, Numba's mangled
names cut to the module and function.

Functions loaded from Numba's on-disk cache cannot be located in memory, so the child uses an
empty kernel cache of its own (first-run compilation, about 30 s, comes before the sampling).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import machine_line


def _child(args: argparse.Namespace) -> None:
    import gc

    from numba.core.registry import CPUDispatcher

    from safestop.config import default_config
    from safestop.factory import (
        make_constraints,
        make_generator,
        make_human,
        make_options,
        make_robot,
        make_solver_from,
        make_supervisor_settings,
    )
    from safestop.simulation.run import simulate

    cfg = default_config()
    robot = make_robot(cfg)
    gen = make_generator(cfg, robot)

    def run(seed: int, cap: float) -> tuple[float, int]:
        opts = make_options(cfg)
        opts.time_cap = cap
        path = gen.sample(seed).path
        t0 = time.perf_counter()
        res = simulate(robot, path, make_constraints(cfg, robot, args.constraints), args.approach,
                       make_solver_from(cfg), human=make_human(cfg), settings=make_supervisor_settings(cfg),
                       options=opts)
        return time.perf_counter() - t0, res.summary["cycles"]

    run(args.seeds[0], 1.0)  # compile every kernel before sampling
    with open(args.ctl, "w") as ctl, open(args.ack) as ack:
        ctl.write("enable\n")
        ctl.flush()
        ack.readline()
        wall, cycles = 0.0, 0
        for seed in args.seeds:
            w, c = run(seed, args.time_cap)
            wall += w
            cycles += c
        ctl.write("disable\n")
        ctl.flush()
        ack.readline()
    print(f"{args.approach} {args.constraints}: {wall / cycles * 1e6:.1f} us per simulated cycle over "
          f"{cycles} cycles (seeds {args.seeds})")
    # perf's JIT map: one line per function, "start size name", sizes up to the next start.
    found: dict[int, str] = {}
    for obj in gc.get_objects():
        if not isinstance(obj, CPUDispatcher):
            continue
        for cres in obj.overloads.values():
            lib = cres.library
            module = getattr(lib, "_final_module", None)
            if module is None:
                continue
            for fn in module.functions:
                if not fn.is_declaration:
                    addr = lib.get_pointer_to_function(fn.name)
                    if addr:
                        found[addr] = fn.name
    items = sorted(found.items())
    map_path = Path(tempfile.gettempdir()) / f"perf-{os.getpid()}.map"
    with open(map_path, "w") as fh:
        for k, (addr, name) in enumerate(items):
            size = items[k + 1][0] - addr if k + 1 < len(items) else 4096
            fh.write(f"{addr:x} {min(size, 1 << 20):x} {name}\n")
    print(f"map {map_path}")


def _short(symbol: str) -> str:
    """``safestop.robot.kernels.rnea_batch_into`` from Numba's mangled name (others unchanged)."""
    m = re.match(r"_ZN((?:\d+[A-Za-z_][A-Za-z0-9_]*)+)", symbol)
    if not m:
        return symbol
    parts, rest = [], m.group(1)
    while rest and rest[0].isdigit():
        n = int(re.match(r"\d+", rest).group(0))
        rest = rest[len(str(n)):]
        parts.append(rest[:n])
        rest = rest[n:]
    return ".".join(parts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--constraints", default="paper", choices=["paper", "franka"])
    ap.add_argument("--approach", default="quintic")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5])
    ap.add_argument("--time-cap", type=float, default=30.0)
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--frequency", type=int, default=4000, help="samples per second")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--ctl", help=argparse.SUPPRESS)
    ap.add_argument("--ack", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(args)
        return
    if shutil.which("perf") is None:
        raise SystemExit("profile_compiled: Linux perf is not installed")
    print(machine_line())
    with tempfile.TemporaryDirectory() as tmp:
        ctl, ack, data = Path(tmp) / "ctl", Path(tmp) / "ack", Path(tmp) / "perf.data"
        os.mkfifo(ctl)
        os.mkfifo(ack)
        cmd = ["perf", "record", "-F", str(args.frequency), "-D", "-1", "--control", f"fifo:{ctl},{ack}",
               "-o", str(data), "--", sys.executable, __file__, "--child", "--ctl", str(ctl), "--ack", str(ack),
               "--constraints", args.constraints, "--approach", args.approach, "--time-cap", str(args.time_cap),
               "--seeds", *map(str, args.seeds)]
        env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / "numba-cache")}
        child = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        lines = child.stdout.strip().splitlines()
        maps = [Path(ln[4:]) for ln in lines if ln.startswith("map ")]
        print("\n".join(ln for ln in lines if not ln.startswith("map ")))
        if child.returncode != 0:
            raise SystemExit(f"profile_compiled: the profiled run failed (exit {child.returncode})")
        try:
            report = subprocess.run(["perf", "report", "-i", str(data), "--no-children", "--sort", "symbol",
                                     "--stdio"], capture_output=True, text=True, check=True).stdout
        finally:
            for path in maps:
                path.unlink(missing_ok=True)
    rows = [ln for ln in report.splitlines() if ln.strip() and not ln.startswith("#") and "%" in ln]
    print(f"{'samples':>8s}  symbol")
    for ln in rows[: args.top]:
        pct, _, sym = ln.strip().partition(" ")
        sym = re.split(r"\s{2,}", sym.split("]", 1)[-1].strip())[0]
        print(f"{pct:>8s}  {_short(sym)}")


if __name__ == "__main__":
    main()
