"""Numba, when it is there: one place that decides whether compiled kernels are used.

Numba is an optional dependency (extra ``fast``). Set ``SAFESTOP_NO_NUMBA=1`` to run every
kernel's reference implementation instead (the tests compare the two).
"""

from __future__ import annotations

import os

import numpy as np

#: ``True``, ``False``, ``0`` and ``1`` for the arguments of compiled kernels. Numba types a literal
#: argument at a call site (``True``, ``0``) as a constant and compiles a separate copy of the
#: callee for it, seconds of first-run compilation each; NumPy scalars are typed as plain
#: ``bool`` / ``int64``, so every call site shares one copy of the same code.
TRUE, FALSE, ZERO, ONE = np.bool_(True), np.bool_(False), np.int64(0), np.int64(1)


def optional_njit():
    """``numba.njit``, or None when Numba is missing or disabled by ``SAFESTOP_NO_NUMBA``."""
    if os.environ.get("SAFESTOP_NO_NUMBA"):
        return None
    try:
        from numba import njit
    except ImportError:  # pragma: no cover - exercised without numba
        return None
    return njit


def njit_or_plain(*args, **kwargs):
    """``numba.njit(...)`` when available; otherwise a decorator that leaves the function as is."""
    njit = optional_njit()
    if njit is not None:
        return njit(*args, **kwargs)
    if args and callable(args[0]):
        return args[0]
    return lambda f: f
