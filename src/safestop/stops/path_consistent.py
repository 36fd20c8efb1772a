"""Approach (1): the path-consistent cubic stop of Section 3, eq. (4).

q_s(t) = q(gamma_s), qd_s = q'(gamma_s) gamma_s_dot, qdd_s = q''(gamma_s) gamma_s_dot^2 +
q'(gamma_s) gamma_s_ddot, with gamma_s the cubic of :class:`CubicStopLaw`. The torques of
eq. (7) along it come from the path tables of :class:`PathDynamics` (computed once per path),
so one feasibility test costs n_instants x nq multiply-adds.
"""

from __future__ import annotations

import math
from functools import cached_property, lru_cache

import numpy as np

from safestop.numba_support import optional_njit, plain
from safestop.paths.path_dynamics import PathDynamics
from safestop.stops import _pc_kernel
from safestop.stops.base import Stop, StopProblem
from safestop.stops.constraints import ConstraintSet
from safestop.timing.laws import CubicStopLaw, cubic_gamma_end, cubic_k, cubic_reversal_gamma

_reversal = plain(cubic_reversal_gamma)
_njit = optional_njit()
cubic_stopping_distance_into = None
if _njit is not None:
    from safestop.paths.path_dynamics import _swept_into

    @_njit(cache=True, _nrt=False)
    def cubic_stopping_distance_into(W, h, t_start, g0, gd0, gdd0, ts, out, tmp):  # noqa: F811
        """S_s of the cubic stop (:meth:`PathConsistentStop.stopping_distance`) into ``out``
        (``tmp``: work of the same length); the compiled cycle's check calls it too.

        A reversing stop sweeps its two legs, added as NumPy adds two arrays.
        """
        k = cubic_k(gd0, gdd0, ts)
        g_end = cubic_gamma_end(g0, gd0, gdd0, ts, k)
        g_rev = cubic_reversal_gamma(t_start, g0, gd0, gdd0, ts, k)
        if g_rev == g_rev:
            _swept_into(W, h, g0, g_rev, out)
            _swept_into(W, h, g_rev, g_end, tmp)
            for i in range(out.shape[0]):
                out[i] = out[i] + tmp[i]
            return
        _swept_into(W, h, g0, g_end, out)


def check_path_state(gamma: float, gamma_dot: float, gamma_ddot: float, t_start: float) -> None:
    """Reject a state at t* that is not a state on the path (cheap on the hot path)."""
    if 0.0 <= gamma <= 1.0 and math.isfinite(gamma_dot + gamma_ddot + t_start):
        return
    for name, v in (("gamma", gamma), ("gamma_dot", gamma_dot), ("gamma_ddot", gamma_ddot), ("t_start", t_start)):
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v!r}")
    raise ValueError(f"gamma must lie in [0, 1], got {gamma!r}")


@lru_cache(maxsize=16)
def _instants(n: int) -> np.ndarray:
    """u_j = j / (n - 1): the checked instants as fractions of t_s (read-only, shared)."""
    u = np.linspace(0.0, 1.0, n)
    u.flags.writeable = False
    return u


class PathConsistentStop(Stop):
    """A cubic stop along the path (approach 1)."""

    approach = "path_consistent"

    def __init__(self, pd: PathDynamics, law: CubicStopLaw) -> None:
        self.pd = pd
        self.law = law
        self.t_start = law.t_start
        self.t_s = law.t_s

    def path_gamma(self, t: float) -> float:
        return float(self.law.state(t)[0])

    def state_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) at one time: the per-cycle fast path of :meth:`joint_state`."""
        return self.pd.path.joint_reference(*self.law.state(t))

    def joint_state(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        g, gd, gdd = self.law.evaluate(t)
        path = self.pd.path
        dq = path.dq(g)
        return path.q(g), dq * gd[:, None], dq * gdd[:, None] + path.ddq(g) * (gd * gd)[:, None]

    def coulomb_sign(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        g, gd, _ = self.law.evaluate(t)
        motion = np.where(t >= self.t_end, self.law.final_motion_sign(), np.sign(gd))
        return np.sign(self.pd.path.dq(g)) * motion[:, None]

    def dense_state(self, t):
        """:meth:`joint_state` and :meth:`coulomb_sign` with one evaluation of the law and of
        the path (the same doubles as the two)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        g, gd, gdd = self.law.evaluate(t)
        q, dq, ddq = self.pd.path.derivatives(g)
        motion = np.where(t >= self.t_end, self.law.final_motion_sign(), np.sign(gd))
        return (q, dq * gd[:, None], dq * gdd[:, None] + ddq * (gd * gd)[:, None],
                np.sign(dq) * motion[:, None])

    def _reversal_gamma(self) -> float | None:
        """gamma where gamma_dot changes sign inside the stop, if it does."""
        law = self.law
        g = _reversal(law.t_start, law.gamma0, law.gamma_dot0, law.gamma_ddot0, law.t_s, law.k)
        return None if g != g else g

    def stopping_distance(self) -> np.ndarray:
        law, pd = self.law, self.pd
        if cubic_stopping_distance_into is not None:
            out, tmp = np.empty(pd.W.shape[1]), np.empty(pd.W.shape[1])
            cubic_stopping_distance_into(pd.W, pd.h, law.t_start, law.gamma0, law.gamma_dot0, law.gamma_ddot0,
                                         law.t_s, out, tmp)
            return out
        g_end = law.gamma_end
        g_rev = self._reversal_gamma()
        if g_rev is None:
            return pd.swept_distance(law.gamma0, g_end)
        return pd.swept_distance(law.gamma0, g_rev) + pd.swept_distance(g_rev, g_end)

    @cached_property
    def final_configuration(self) -> np.ndarray:
        return self.pd.path.q(self.law.gamma_end)

    @property
    def gamma_start(self) -> float:
        return float(self.law.gamma0)

    @property
    def resume_gamma(self) -> float:
        return min(max(float(self.law.gamma_end), 0.0), 1.0)  # (np.clip costs a cycle 10-40 us)


class PathConsistentStopProblem(StopProblem):
    """Problem (5)-(6) for approach (1) from the path state (gamma, gamma_dot, gamma_ddot) at t*."""

    def __init__(self, pd: PathDynamics, constraints: ConstraintSet, t_start: float,
                 gamma: float, gamma_dot: float, gamma_ddot: float, *, use_kernel: bool = True) -> None:
        self.pd = pd
        self.constraints = constraints
        self.t_start = float(t_start)
        self.gamma, self.gamma_dot, self.gamma_ddot = float(gamma), float(gamma_dot), float(gamma_ddot)
        check_path_state(self.gamma, self.gamma_dot, self.gamma_ddot, t_start)
        self.u = _instants(constraints.n_instants)
        self._kernel = _pc_kernel.KERNEL if use_kernel else None
        self._tau_max = constraints.tau_max
        self._qdd_max = constraints.qdd_max
        self._known: tuple[float, float] | None = None
        box = constraints.box(pd.robot)
        # Over a set of models: the tables of its parameter box (robust_tables), else None.
        self.tables = None if box is None else pd.robust_tables(box)
        tb = self.tables
        # The kernel's half-width tables (None: nominal; _pc_kernel._violation).
        self._bt = None if tb is None else (tb.da, tb.db, tb.dc, tb.dfv, tb.dfc)

    @property
    def motion(self):
        return self.pd.path.joint_reference(self.gamma, self.gamma_dot, self.gamma_ddot)

    def law(self, t_s: float) -> CubicStopLaw:
        return CubicStopLaw(self.t_start, self.gamma, self.gamma_dot, self.gamma_ddot, t_s)

    def stop(self, t_s: float) -> PathConsistentStop:
        return PathConsistentStop(self.pd, self.law(t_s))

    def ratios(self, t_s: float) -> np.ndarray:
        law = self.law(t_s)
        t = self.t_start + self.u * t_s
        g, gd, gdd = law.evaluate(t)
        sign = np.sign(gd)
        sign[-1] = law.final_motion_sign()
        r = self.pd.torque_bound(g, gd, gdd, sign, self.tables) / self._tau_max
        if self.constraints.acceleration is not None:
            qdd = self.pd.joint_acceleration(g, gd, gdd)
            r = np.concatenate([r, np.abs(qdd) / self._qdd_max], axis=1)
        return r

    def violation(self, t_s: float) -> float:
        if self._known is not None and self._known[0] == t_s:
            return self._known[1]  # the solver and the supervisor both check the chosen t_s
        if self._kernel is None:
            v = super().violation(t_s)
        else:
            v = self._kernel.violation(self._args(), t_s, False, self._bt)
        self._known = (t_s, v)
        return v

    def _args(self) -> tuple:
        pd = self.pd
        a, b, c = (pd.a, pd.b, pd.c) if self.tables is None else (self.tables.a, self.tables.b, self.tables.c)
        return (self.gamma, self.gamma_dot, self.gamma_ddot, pd.h, a, b, c, pd.dq, pd.ddq, pd.fv, pd.fc,
                self._tau_max, self._qdd_max, self.constraints.n_instants)

    def first_feasible(self, grid: np.ndarray, tol: float, hint: float | None = None) -> tuple[float, bool, int]:
        if self._kernel is None:
            return super().first_feasible(grid, tol)
        t, ok, evals, v = self._kernel.first_feasible(self._args(), grid, tol, hint or 0.0, self._bt)
        if ok:
            self._known = (t, v)  # the solver's re-check at t is then a look-up
        return t, ok, evals
