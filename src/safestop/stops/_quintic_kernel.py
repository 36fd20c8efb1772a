"""Compiled sampling of quintic stops (optional, needs Numba): the states at the checked
instants of several candidate stop times in one call. Reference: :meth:`QuinticStop.joint_state`."""

from __future__ import annotations

import os

import numpy as np

sample_states = None
first_feasible = None
violation = None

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

    from safestop.robot.kernels import FRICTION_GIVEN_SIGN, rnea_batch

    @njit(cache=True)
    def _violation(table, gravity, q0, v0, a0, tau_max, qdd_max, u, T, early, bq, bqd, bqdd, bs, out):
        """max ratio - 1 of the quintic stop of duration T; stops at the first violation."""
        nq = q0.shape[0]
        n_inst = u.shape[0]
        c3 = np.empty(nq)
        c4 = np.empty(nq)
        c5 = np.empty(nq)
        for m in range(nq):
            c3[m] = -6.0 * v0[m] / T**2 - 1.5 * a0[m] / T
            c4[m] = 8.0 * v0[m] / T**3 + 1.5 * a0[m] / T**2
            c5[m] = -3.0 * v0[m] / T**4 - 0.5 * a0[m] / T**3
        worst = -1.0
        for j in range(n_inst):
            tau = u[j] * T
            for m in range(nq):
                bq[0, m] = q0[m] + tau * (v0[m] + tau * (a0[m] / 2 + tau * (c3[m] + tau * (c4[m] + tau * c5[m]))))
                v = v0[m] + tau * (a0[m] + tau * (3 * c3[m] + tau * (4 * c4[m] + tau * 5 * c5[m])))
                bqd[0, m] = v
                acc = a0[m] + tau * (6 * c3[m] + tau * (12 * c4[m] + tau * 20 * c5[m]))
                bqdd[0, m] = acc
                if j == n_inst - 1:
                    jerk = 6 * c3[m] + 24 * c4[m] * T + 60 * c5[m] * T * T
                    snap = 24 * c4[m] + 120 * c5[m] * T
                    if jerk != 0.0:
                        sg = 1.0 if jerk > 0 else -1.0
                    elif snap != 0.0:
                        sg = -1.0 if snap > 0 else 1.0
                    else:
                        sg = 1.0 if c5[m] > 0 else (-1.0 if c5[m] < 0 else 0.0)
                else:
                    sg = 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)
                bs[0, m] = sg
                r = abs(acc) / qdd_max[m]
                if r > worst:
                    worst = r
            rnea_batch(table, gravity, bq, bqd, bqdd, bs, FRICTION_GIVEN_SIGN, out)
            for m in range(nq):
                r = abs(out[0, m]) / tau_max[m]
                if r > worst:
                    worst = r
            if early and worst > 1.0:
                return worst - 1.0
        return worst - 1.0

    @njit(cache=True)
    def _first_feasible(table, gravity, q0, v0, a0, tau_max, qdd_max, u, grid, tol, hint):
        nq = q0.shape[0]
        bq = np.empty((1, nq))
        bqd = np.empty((1, nq))
        bqdd = np.empty((1, nq))
        bs = np.empty((1, nq))
        out = np.empty((1, nq))
        evals = 0
        for idx in range(grid.shape[0]):
            evals += 1
            v = _violation(table, gravity, q0, v0, a0, tau_max, qdd_max, u, grid[idx], True,
                           bq, bqd, bqdd, bs, out)
            if v <= 0.0:
                if idx == 0:
                    return grid[0], True, evals
                lo = grid[idx - 1]
                # The infeasible side's violation, exactly (no early exit), for regula falsi.
                vlo = _violation(table, gravity, q0, v0, a0, tau_max, qdd_max, u, lo, False,
                                 bq, bqd, bqdd, bs, out)
                hi = grid[idx]
                vhi = v
                # Warm start: the previous cycle's t_s usually sits next to the new boundary,
                # so a narrow bracket around it saves most of the refinement.
                d = 2e-3 * hint
                if lo < hint - d and hint + d < hi:
                    a = hint - d
                    b = hint + d
                    va = _violation(table, gravity, q0, v0, a0, tau_max, qdd_max, u, a, False, bq, bqd, bqdd, bs, out)
                    evals += 1
                    if va <= 0.0:
                        hi, vhi = a, va
                    else:
                        lo, vlo = a, va
                        vb = _violation(table, gravity, q0, v0, a0, tau_max, qdd_max, u, b, False,
                                        bq, bqd, bqdd, bs, out)
                        evals += 1
                        if vb <= 0.0:
                            hi, vhi = b, vb
                        else:
                            lo, vlo = b, vb
                side = 0
                while hi - lo > tol:
                    w = hi - lo
                    if w > 4 * tol and vhi != vlo:
                        t = hi - vhi * w / (vhi - vlo)
                        t = min(max(t, lo + 0.1 * w), hi - 0.1 * w)
                    else:
                        t = 0.5 * (lo + hi)
                    evals += 1
                    vt = _violation(table, gravity, q0, v0, a0, tau_max, qdd_max, u, t, False,
                                    bq, bqd, bqdd, bs, out)
                    if vt <= 0.0:
                        hi = t
                        vhi = vt
                        if side == 1:
                            vlo *= 0.5
                        side = 1
                    else:
                        lo = t
                        vlo = vt
                        if side == -1:
                            vhi *= 0.5
                        side = -1
                return hi, True, evals
        return grid[grid.shape[0] - 1], False, evals

    def first_feasible(chain, q0, v0, a0, tau_max, qdd_max, u, grid, tol, hint=0.0):  # noqa: F811
        t, ok, n = _first_feasible(chain._table, chain.gravity, q0, v0, a0, tau_max, qdd_max, u, grid, tol,
                                   float(hint))
        return float(t), bool(ok), int(n)

    def violation(chain, q0, v0, a0, tau_max, qdd_max, u, T):  # noqa: F811
        nq = q0.shape[0]
        b = np.empty((5, 1, nq))
        return float(_violation(chain._table, chain.gravity, q0, v0, a0, tau_max, qdd_max, u, float(T), False,
                                b[0], b[1], b[2], b[3], b[4]))

    def sample_states(q0, v0, a0, ts, u):  # noqa: F811
        n = ts.shape[0] * u.shape[0]
        nq = q0.shape[0]
        q = np.empty((n, nq))
        qd = np.empty((n, nq))
        qdd = np.empty((n, nq))
        sign = np.empty((n, nq))
        _sample(q0, v0, a0, ts, u, q, qd, qdd, sign)
        return q, qd, qdd, sign
