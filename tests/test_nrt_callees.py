"""Kernels compiled without reference counting compile in any order, in a fresh kernel cache.

Numba compiles a callee for a new signature with its caller's ``_nrt`` flag when the callee sets
none of its own. So a kernel without the flag, first compiled from a caller with ``_nrt=False``,
is compiled without reference counting too, and if it allocates, the compilation fails. Whether
that happens depends on what compiled the callee first in the process, or loaded it from the
kernel cache: ``QuinticStop.stopping_distance`` failed to compile when it was the first kernel a
process with an empty cache called (the point kinematics allocated its work array), and passed
when anything else had compiled the point kinematics before it. The rule that makes the order
not matter: every kernel that a kernel without reference counting calls either sets ``_nrt``
itself or is inlined into its caller (``inline="always"``, compiled with the caller's flags
always, so an allocation in it fails at once, in every order).
"""

from __future__ import annotations

import importlib
import json
import os
import pkgutil
import subprocess
import sys
import types

import numpy as np
import pytest

import safestop
from safestop.numba_support import optional_njit

pytestmark = pytest.mark.skipif(optional_njit() is None, reason="needs Numba")


def _dispatchers() -> dict[str, object]:
    from numba.core.registry import CPUDispatcher

    found = {}
    for info in pkgutil.walk_packages(safestop.__path__, "safestop."):
        mod = importlib.import_module(info.name)
        for obj in vars(mod).values():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__.startswith("safestop"):
                found[f"{obj.py_func.__module__}.{obj.py_func.__qualname__}"] = obj
    return found


def _callees(disp) -> set:
    """The compiled functions a kernel's body names: globals, and attributes of the modules it names."""
    from numba.core.registry import CPUDispatcher

    fn = disp.py_func
    names: set[str] = set()
    stack = [fn.__code__]
    while stack:
        code = stack.pop()
        names.update(code.co_names)
        stack.extend(c for c in code.co_consts if isinstance(c, types.CodeType))
    glb = fn.__globals__
    objs = [glb[n] for n in names if n in glb]
    mods = [o for o in objs if isinstance(o, types.ModuleType)]
    objs += [getattr(m, n) for m in mods for n in names if hasattr(m, n)]
    return {o for o in objs if isinstance(o, CPUDispatcher) and o is not disp}


def test_every_callee_of_a_kernel_without_reference_counting_sets_its_own_flag_or_is_inlined():
    kernels = _dispatchers()
    without = {name: d for name, d in kernels.items() if d.targetoptions.get("_nrt") is False}
    assert "safestop.simulation.compiled_cycle.run_cycles" in without  # the rule has something to check
    bad = []
    for name, disp in sorted(without.items()):
        for callee in _callees(disp):
            opts = callee.targetoptions
            if "_nrt" not in opts and opts.get("inline") != "always":
                bad.append(f"{name} calls {callee.py_func.__module__}.{callee.py_func.__qualname__}")
    assert not bad, "callees that inherit _nrt=False when first compiled from their caller:\n" + "\n".join(bad)


VALUES = r"""
import numpy as np
from safestop.config import default_config
from safestop.factory import make_robot
from safestop.robot.chain import SerialChain
from safestop.stops import _quintic_kernel as qk


def values():
    robot = make_robot(default_config())
    chain = SerialChain.from_robot(robot)
    idx = np.ascontiguousarray(robot.ssl_point_index)
    rad = np.ascontiguousarray(robot.ssl_radii, dtype=float)
    q0 = np.linspace(-0.5, 0.7, robot.nq)
    v0 = np.linspace(0.3, -0.2, robot.nq)
    a0 = np.linspace(-0.1, 0.4, robot.nq)
    return [[float(x).hex() for x in qk.stopping_distance(chain, idx, rad, q0, v0, a0, 0.31, 41, capsule)]
            for capsule in (False, True)]
"""


def test_the_quintic_swept_distance_compiles_first_in_an_empty_kernel_cache(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")}
    child = VALUES + "\nimport json\nprint(json.dumps(values()))\n"
    out = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, timeout=600, env=env)
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    ns: dict = {}
    exec(VALUES, ns)  # the same numbers, bit for bit, from this process's kernels
    assert got == ns["values"]()
    d = np.array([[float.fromhex(x) for x in row] for row in got])
    assert np.isfinite(d).all() and (d >= 0).all() and (d > 0).any()  # the base's SSL does not move
