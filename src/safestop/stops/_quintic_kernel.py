"""Compiled sampling of quintic stops (optional, needs Numba): the states at the checked
instants of several candidate stop times in one call. Reference: :meth:`QuinticStop.joint_state`."""

from __future__ import annotations

import os

import numpy as np

sample_states = None

try:  # pragma: no cover - exercised when numba is installed
    if os.environ.get("SAFESTOP_NO_NUMBA"):
        raise ImportError("disabled by SAFESTOP_NO_NUMBA")
    from numba import njit
except ImportError:  # pragma: no cover
    njit = None

if njit is not None:

    @njit(cache=True)
    def _sample(q0, v0, a0, ts, u, q, qd, qdd, sign):
        n_inst = u.shape[0]
        nq = q0.shape[0]
        for b in range(ts.shape[0]):
            T = ts[b]
            for m in range(nq):
                c3 = -6.0 * v0[m] / T**2 - 1.5 * a0[m] / T
                c4 = 8.0 * v0[m] / T**3 + 1.5 * a0[m] / T**2
                c5 = -3.0 * v0[m] / T**4 - 0.5 * a0[m] / T**3
                for j in range(n_inst):
                    r = b * n_inst + j
                    tau = u[j] * T
                    q[r, m] = q0[m] + tau * (v0[m] + tau * (a0[m] / 2 + tau * (c3 + tau * (c4 + tau * c5))))
                    v = v0[m] + tau * (a0[m] + tau * (3 * c3 + tau * (4 * c4 + tau * 5 * c5)))
                    qd[r, m] = v
                    qdd[r, m] = a0[m] + tau * (6 * c3 + tau * (12 * c4 + tau * 20 * c5))
                    if j == n_inst - 1:
                        # Sign of the motion just before rest: first non-zero derivative.
                        jerk = 6 * c3 + 24 * c4 * T + 60 * c5 * T * T
                        snap = 24 * c4 + 120 * c5 * T
                        if jerk != 0.0:
                            s = 1.0 if jerk > 0 else -1.0
                        elif snap != 0.0:
                            s = -1.0 if snap > 0 else 1.0
                        else:
                            s = 1.0 if c5 > 0 else (-1.0 if c5 < 0 else 0.0)
                    else:
                        s = 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)
                    sign[r, m] = s

    def sample_states(q0, v0, a0, ts, u):  # noqa: F811
        n = ts.shape[0] * u.shape[0]
        nq = q0.shape[0]
        q = np.empty((n, nq))
        qd = np.empty((n, nq))
        qdd = np.empty((n, nq))
        sign = np.empty((n, nq))
        _sample(q0, v0, a0, ts, u, q, qd, qdd, sign)
        return q, qd, qdd, sign
