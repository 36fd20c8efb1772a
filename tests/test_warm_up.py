"""The study's warm-up compiles exactly kernels that its runs use, and nothing else.

:func:`safestop.simulation.run.warm_up` compiles the compiled cycle's check (and the plant,
the controller and the stop verification) from argument types it builds itself, without
running a cycle. If those types drifted from what :func:`run_cycles` passes, the warm-up would
compile copies that no run calls, and the runs would compile their own: no wrong result, only
the first-run compilation wasted twice. Each side runs in a fresh process (the kernels come
from the test session's cache), which lists the signatures every kernel was compiled for.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import pytest

from safestop.config import default_config, parse_config
from safestop.simulation import compiled_cycle as cc
from safestop.simulation.run import warm_up
from safestop.study.runner import run_study

pytestmark = pytest.mark.skipif(not cc.available(), reason="the warm-up compiles Numba kernels")

CHILD = r"""
import json, sys
from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher
from safestop.config import default_config
from safestop.simulation import compiled_cycle as cc
from safestop.study.runner import Task, run_task, warm_up_task

cfg = default_config()
cfg_json = json.dumps(cfg.model_dump(mode="json"), sort_keys=True)
approaches = tuple(cfg.study.approaches)
tasks = [Task(0, a, "paper", cfg.stop.solver) for a in approaches]


def signatures():
    sigs = {}
    for name, mod in list(sys.modules.items()):
        if name.startswith("safestop"):
            for obj in list(vars(mod).values()):
                if isinstance(obj, CPUDispatcher) and obj.signatures:
                    sigs[obj.py_func.__module__ + "." + obj.py_func.__qualname__] = sorted(map(str, obj.signatures))
    return sigs


done = {part: warm_up_task(cfg_json, tasks[0], approaches, part) for part in ("check", "rest")}
warm = signatures()
# The loop compiles here (not loaded from the cache), so it asks its callees, the check among
# them, for the argument types it passes them: a type the warm-up got wrong adds a signature.
cc.run_cycles._cache = NullCache()
for t in tasks:
    run_task(cfg_json, t)
print(json.dumps({"done": done, "warm": warm, "runs": signatures()}))
"""


def _signatures() -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_warm_up_compiles_the_signatures_the_study_runs_use():
    got = _signatures()
    warm, runs = got["warm"], got["runs"]
    assert got["done"] == {"check": True, "rest": True}
    for kernel in ("compiled_cycle.check", "forward_dynamics.plant_step", "forward_dynamics.computed_torque",
                   "_quintic_kernel.horner_many", "polyline._kernel"):
        assert any(k.endswith(kernel) for k in warm), f"the warm-up did not compile {kernel}"
    assert "safestop.simulation.compiled_cycle.run_cycles" in runs
    for name, sigs in warm.items():
        extra = set(runs[name]) - set(sigs)
        assert not extra, f"the runs compiled {name} again, for {extra}, besides the warm-up's {sigs}"


def test_warm_up_names_a_part_that_does_not_exist(panda, sample):
    with pytest.raises(ValueError, match="part must be one of .* got 'loop'"):
        warm_up(panda, sample.path, None, ("path_consistent",), None, part="loop")
    with pytest.raises(ValueError, match="approaches must name at least one"):
        warm_up(panda, sample.path, None, (), None, part="check")


def test_a_study_with_its_warm_up_gives_the_rows_of_one_without(tmp_path):
    # Two workers warm up first (compiled cycle, plant and verification on); one worker does not.
    d = default_config().model_dump(mode="json")
    d["study"].update(n_simulations=2, approaches=["path_consistent", "quintic"], constraint_sets=["paper"])
    d["simulation"].update(time_cap=3.0)
    cfg = parse_config(d)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        two = run_study(cfg, tmp_path / "two", workers=2, progress=False)
    assert not [w for w in caught if "warm-up" in str(w.message)]
    one = run_study(cfg, tmp_path / "one", workers=1, progress=False)
    assert {r["cycle_path"] for r in one} == {"compiled"}

    def stable(rows):
        return sorted(json.dumps({k: v for k, v in r.items() if "seconds" not in k and not k.endswith("_us")},
                                  sort_keys=True) for r in rows)

    assert stable(two) == stable(one)
