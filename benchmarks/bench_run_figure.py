"""Fig. 2 of one run (``plot_run``): the figure as drawn now against the way it was drawn before.

    python benchmarks/bench_run_figure.py [--seed 0] [--approach quintic] [--constraints franka]
                                          [--repeats 3]

Records the study's run of (seed, approach, set) (``run_task`` with an example folder, as the
study records its example runs and its replays), then writes its Fig. 2 to PNG in two variants,
alternated, in one process:

* ``now``: :func:`safestop.plots.run_figure` as shipped: the stops of each panel as one
  ``PolyCollection`` outside the layout, the legends at a fixed place;
* ``before``: the same figure with what it had before 8b408ce put back: one ``axvspan`` patch per
  stop and panel, and ``loc="best"`` for the legends of the radius and person panels.

Prints the simulated cycles and stops, and the median seconds per figure of each variant.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import PolyCollection

import safestop.plots as plots
from machine import machine_line
from safestop.config import default_config
from safestop.plots import run_figure
from safestop.study.runner import Task, run_task


def _as_before(fig) -> None:
    """Put back one axvspan per stop and the searched legend places."""
    for i, ax in enumerate(fig.axes):
        for c in [c for c in ax.collections if isinstance(c, PolyCollection)]:
            for p in c.get_paths():
                ax.axvspan(p.vertices[:, 0].min(), p.vertices[:, 0].max(), color="tab:red", alpha=0.13, lw=0)
            c.remove()
        if i in (2, 4) and ax.get_legend() is not None:
            ax.get_legend().set_loc("best")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--approach", default="quintic")
    ap.add_argument("--constraints", default="franka")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(machine_line())
    cfg = default_config()
    cfg_json = json.dumps(cfg.model_dump(mode="json"), sort_keys=True)
    captured = []
    shipped = plots.plot_run
    # run_task plots its example run with safestop.plots.plot_run: keep the arguments instead.
    plots.plot_run = lambda series, summary, path, waypoints: captured.append((series, summary, waypoints))
    with tempfile.TemporaryDirectory() as tmp:
        try:
            run_task(cfg_json, Task(args.seed, args.approach, args.constraints, "exact"), tmp)
        finally:
            plots.plot_run = shipped
        series, summary, waypoints = captured[0]
        times: dict[str, list[float]] = {"now": [], "before": []}
        for _ in range(args.repeats):
            for name in times:
                t0 = time.perf_counter()
                fig = run_figure(series, summary, waypoints)
                if name == "before":
                    _as_before(fig)
                fig.savefig(Path(tmp) / f"{name}.png", dpi=130)
                plt.close(fig)
                times[name].append(time.perf_counter() - t0)
    print(f"{args.approach} / {args.constraints}, seed {args.seed}: {series['t'].size} cycles, "
          f"{summary['r_stops']} stops; median over {args.repeats} repeats")
    now, before = (float(np.median(times[k])) for k in ("now", "before"))
    print(f"before {before:.2f} s, now {now:.2f} s per figure ({before / now:.1f}x)")


if __name__ == "__main__":
    main()
