"""Compiled feasibility test and search for approach (1) (optional, needs Numba).

The same arithmetic as :meth:`PathConsistentStopProblem.ratios` (which is the reference
and the fallback), fused into one loop that stops at the first violated instant. The
tests check that both agree to round-off. Set ``SAFESTOP_NO_NUMBA=1`` to disable.
"""

from __future__ import annotations

import math

import numpy as np

from safestop.numba_support import TRUE as _EARLY
from safestop.numba_support import call_omitting, optional_njit

KERNEL = None

njit = optional_njit()


if njit is not None:
    @njit(cache=True, _nrt=False)
    def _violation(g0, gd0, gdd0, h, A, B, C, DQ, DDQ, FV, FC, tau_max, qdd_max, n_inst, ts, early, bt=None):
        """max ratio - 1 of approach (1)'s stop of duration ``ts`` (with ``early``: its sign, from
        the first violated instant on).

        ``bt``: None (the nominal model), or the half-widths (DA, DB, DC, DFV, DFC) of a parameter
        box's :class:`~safestop.paths.path_dynamics.RobustTables`, whose centre's tables are then
        A, B, C: the torque's bound over the box in place of the torque. With None the box's
        branches are pruned when compiling: the nominal arithmetic is that of the kernel before
        the box, bit for bit (tests/test_robust.py)."""
        if bt is not None:
            DA, DB, DC, DFV, DFC = bt
        if not (math.isfinite(g0) and math.isfinite(gd0) and math.isfinite(gdd0)):
            # A table index from NaN is undefined and the max below skips NaN ratios: a state
            # that is not finite fails every test (callers reject it before, check_path_state).
            return math.inf
        k = -(gd0 + gdd0 * ts) / (ts * ts)
        gdd_end = gdd0 + 2.0 * k * ts
        if gdd_end != 0.0:
            final_sign = -1.0 if gdd_end > 0.0 else 1.0
        else:
            final_sign = 1.0 if k > 0.0 else (-1.0 if k < 0.0 else 0.0)
        n_nodes = A.shape[0]
        nq = A.shape[1]
        worst = -1.0
        for jj in range(n_inst):
            # A stop too short to be feasible brakes hardest at its end (gamma_ddot is linear in
            # time and largest in magnitude there): the early test looks there first.
            j = n_inst - 1 - jj if early else jj
            tau = ts * j / (n_inst - 1)
            g = g0 + tau * (gd0 + tau * (gdd0 * 0.5 + tau * k / 3.0))
            if j == n_inst - 1:
                gd = 0.0
                s = final_sign
            else:
                gd = gd0 + tau * (gdd0 + tau * k)
                s = 1.0 if gd > 0.0 else (-1.0 if gd < 0.0 else 0.0)
            gdd = gdd0 + 2.0 * k * tau
            x = min(max(g, 0.0), 1.0) / h
            i = min(int(x), n_nodes - 2)
            f = x - i
            gd2 = gd * gd
            for m in range(nq):
                a = A[i, m] + f * (A[i + 1, m] - A[i, m])
                b = B[i, m] + f * (B[i + 1, m] - B[i, m])
                c = C[i, m] + f * (C[i + 1, m] - C[i, m])
                dq = DQ[i, m] + f * (DQ[i + 1, m] - DQ[i, m])
                sdq = 1.0 if dq > 0.0 else (-1.0 if dq < 0.0 else 0.0)
                torque = a * gdd + b * gd2 + c + FV[m] * dq * gd + FC[m] * sdq * s
                r = abs(torque)
                if bt is not None:
                    da = DA[i, m] + f * (DA[i + 1, m] - DA[i, m])
                    db = DB[i, m] + f * (DB[i + 1, m] - DB[i, m])
                    dc = DC[i, m] + f * (DC[i + 1, m] - DC[i, m])
                    r = r + (da * abs(gdd) + db * gd2 + dc + DFV[m] * abs(dq * gd) + DFC[m] * abs(sdq * s))
                r = r / tau_max[m]
                if r > worst:
                    worst = r
                if qdd_max[m] != math.inf:
                    ddq = DDQ[i, m] + f * (DDQ[i + 1, m] - DDQ[i, m])
                    r = abs(dq * gdd + ddq * gd2) / qdd_max[m]
                    if r > worst:
                        worst = r
            if early and worst > 1.0:
                return worst - 1.0
        return worst - 1.0

    @njit(cache=True, _nrt=False)
    def _first_feasible(g0, gd0, gdd0, h, A, B, C, DQ, DDQ, FV, FC, tau_max, qdd_max, n_inst, grid, tol, hint,
                        bt=None):
        """First feasible stop time on ``grid``, refined to ``tol`` (warm-started at ``hint``);
        ``bt`` as in :func:`_violation`."""
        evals = 0
        for idx in range(grid.shape[0]):
            t = grid[idx]
            evals += 1
            v = _violation(g0, gd0, gdd0, h, A, B, C, DQ, DDQ, FV, FC, tau_max, qdd_max, n_inst, t, _EARLY, bt)
            if v <= 0.0:
                # A feasible test never stops early: v is the exact violation at the feasible end.
                if idx == 0:
                    return t, True, evals, v
                lo = grid[idx - 1]
                hi = t
                v_hi = v
                # Warm start: bracket the caller's guess with steps growing fourfold (only the
                # sign of each test matters here, so every test may stop early).
                if lo < hint < hi:
                    d = tol
                    below = True
                    while True:
                        x = hint - d if below else hint + d
                        if not lo < x < hi:
                            break
                        evals += 1
                        vx = _violation(g0, gd0, gdd0, h, A, B, C, DQ, DDQ, FV, FC, tau_max, qdd_max, n_inst, x,
                                        _EARLY, bt)
                        if vx <= 0.0:
                            hi = x
                            v_hi = vx
                            if not below:
                                break
                        else:
                            lo = x
                            if below:
                                if d == tol:
                                    below = False  # the boundary is above hint - tol
                                    continue
                                break
                        d *= 4.0
                while hi - lo > tol:
                    mid = 0.5 * (lo + hi)
                    evals += 1
                    v = _violation(g0, gd0, gdd0, h, A, B, C, DQ, DDQ, FV, FC, tau_max, qdd_max, n_inst, mid,
                                   _EARLY, bt)
                    if v <= 0.0:
                        hi = mid
                        v_hi = v
                    else:
                        lo = mid
                return hi, True, evals, v_hi
        return grid[grid.shape[0] - 1], False, evals, math.nan

    class _Kernel:
        """Thin wrappers taking the problem's argument tuple."""

        @staticmethod
        def violation(args: tuple, t_s: float, early: bool, bt: tuple | None = None) -> float:
            """``bt``: the box's half-width tables, as in :func:`_violation` (None: nominal)."""
            return float(call_omitting(_violation, *args, float(t_s), early, bt))

        @staticmethod
        def first_feasible(args: tuple, grid: np.ndarray, tol: float, hint: float = 0.0, bt: tuple | None = None
                           ) -> tuple[float, bool, int, float]:
            """(t_s, found, tests, exact violation at t_s or NaN when not found)."""
            t, ok, n, v = call_omitting(_first_feasible, *args, grid, float(tol), float(hint), bt)
            return float(t), bool(ok), int(n), float(v)

    KERNEL = _Kernel()
