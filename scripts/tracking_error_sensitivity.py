"""How much the stored-row columns move when the plant starts 1e-15 rad away: which are chaotic.

    python scripts/tracking_error_sensitivity.py [--eps 1e-15 -1e-15 3e-15] [--every-step]

Runs the 12 rows of ``tests/data/study_baseline_3_seeds.json`` (seeds 0-2, approaches (1) and
(2), both constraint sets) on the reference path (Pinocchio's plant, as the stored-row tests do),
once as stored and once for every ``eps`` added to every joint of the plant's initial
configuration (with ``--every-step``, after every plant step instead: a model of libraries that
round differently), and prints per row each float column whose relative spread over the runs exceeds
1e-9. A column that moves by percent under a perturbation of one part in 1e15 is decided by the
plant's chaotic friction band (docs/performance.md, "The compiled plant against Pinocchio's"), so
it cannot be stored to 1e-12 across machines whose libraries round differently.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import safestop.simulation.plant as plant_module
from safestop.config import default_config
from safestop.study.runner import Task, run_task

ROWS = Path(__file__).resolve().parents[1] / "tests" / "data" / "study_baseline_3_seeds.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--eps", type=float, nargs="+", default=[1e-15, -1e-15, 3e-15])
    ap.add_argument("--every-step", action="store_true", help="perturb q after every plant step")
    args = ap.parse_args()
    rows = json.loads(ROWS.read_text())["rows"]
    cfg = default_config()
    cfg = cfg.model_copy(update={"simulation": cfg.simulation.model_copy(update={"cycle": "reference"})})
    cfg_json = json.dumps(cfg.model_dump(mode="json"), sort_keys=True)
    init, step = plant_module.Plant.__init__, plant_module.Plant.step
    shift = [0.0]

    def shifted_init(self, robot, q0, *a, **k):
        init(self, robot, q0, *a, **k)
        self.q = self.q + shift[0]

    def shifted_step(self, tau, dt):
        step(self, tau, dt)
        self.q = self.q + shift[0]

    if args.every_step:
        plant_module.Plant.step = shifted_step
    else:
        plant_module.Plant.__init__ = shifted_init
    try:
        for row in rows:
            runs = []
            for eps in [0.0, *args.eps]:
                shift[0] = eps
                runs.append(run_task(cfg_json, Task(row["seed"], row["approach"], row["constraints"], row["solver"])))
            moved = []
            for key, want in row.items():
                vals = [r[key] for r in runs]
                if not isinstance(want, float) or not all(math.isfinite(v) for v in vals) or want == 0.0:
                    continue
                spread = (max(vals) - min(vals)) / abs(want)
                if spread > 1e-9:
                    moved.append(f"{key} {spread:.2g}")
            print(f"seed {row['seed']} {row['approach']:15s} {row['constraints']:6s}: "
                  + (", ".join(moved) if moved else "no column moves by more than 1e-9"), flush=True)
    finally:
        plant_module.Plant.__init__, plant_module.Plant.step = init, step


if __name__ == "__main__":
    main()
