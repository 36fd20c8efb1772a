"""First-run compilation of the Numba kernels, measured with Numba's compile events.

    python benchmarks/bench_compile.py [--top 12]

Runs ``safestop reproduce --n 1 --workers 1`` (the four runs of one seed, both approaches and
both constraint sets, in this process) in a subprocess with an empty ``NUMBA_CACHE_DIR`` and a
fresh output folder, recording Numba's ``numba:compile`` events. Prints the compilation time
(the sum of the outermost compile events), the whole run's wall time, and the functions with the
longest compile times, inclusive of the callees they compiled, with how many signatures of each
were compiled. A function compiled more than once got literal-typed or other duplicate copies.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

from machine import machine_line

CHILD = r"""
import json, sys, time
from collections import defaultdict
from numba.core import event
rec = event.RecordingListener()
event.register("numba:compile", rec)
from safestop.cli import main
t0 = time.perf_counter()
try:
    main(["reproduce", "--n", "1", "--workers", "1", "--no-progress", "--out", sys.argv[1]])
except SystemExit:
    pass
wall = time.perf_counter() - t0
open_, total, depth = {}, 0.0, 0
incl, count = defaultdict(float), defaultdict(int)
for ts, e in rec.buffer:
    d = e.data["dispatcher"].py_func
    name = d.__module__.rsplit(".", 1)[-1] + "." + d.__qualname__
    key = (name, str(e.data["args"]))
    if e.is_start:
        open_[key] = (ts, depth)
        depth += 1
    else:
        depth -= 1
        t_start, dep = open_.pop(key)
        incl[name] += ts - t_start
        count[name] += 1
        if dep == 0:
            total += ts - t_start
print(json.dumps({"wall": wall, "compile": total, "incl": incl, "count": count}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--top", type=int, default=12)
    args = ap.parse_args()
    print(machine_line())
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(tmp, "cache"))
        out = subprocess.run([sys.executable, "-c", CHILD, os.path.join(tmp, "out")], env=env, check=True,
                             capture_output=True, text=True).stdout
    res = json.loads(out.strip().splitlines()[-1])
    print(f"safestop reproduce --n 1 --workers 1, empty kernel cache: {res['wall']:.1f} s of wall time, "
          f"{res['compile']:.1f} s of it compiling")
    print(f"{'function':50s} {'inclusive s':>11s} {'copies':>6s}")
    for name, t in sorted(res["incl"].items(), key=lambda x: -x[1])[:args.top]:
        if not name.startswith(("arrayobj.", "builtins.", "unicode.")):
            print(f"{name:50s} {t:11.2f} {res['count'][name]:6d}")


if __name__ == "__main__":
    main()
