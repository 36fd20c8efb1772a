"""Approach (3): the time-optimal stop along the path, and its smooth (torque-rate) variant.

From the path state (gamma, gamma_dot) at t*, the robot brakes along q(gamma) as hard as the
constraint set allows at every instant. With x = gamma_dot and the path dynamics of
:class:`~safestop.paths.path_dynamics.PathDynamics`, joint i imposes

    -tau_max,i <= a_i(gamma) gamma_ddot + b_i x^2 + c_i + F_v,i q'_i x + f_c,i sign(q'_i x) <= tau_max,i
    -qdd_max,i <= q'_i gamma_ddot + q''_i x^2 <= qdd_max,i                      (``franka`` set)

so gamma_ddot must lie in [L(gamma, x), U(gamma, x)], the intersection of one interval per
joint and constraint. The braking law follows gamma_ddot = L, the most negative admissible
acceleration: the lower boundary integral curve of time-optimal path parameterisation
(Bobrow, Shin-McKay; TOPP-RA computes the same boundary by reachability). No admissible
trajectory slows down faster, so none comes to rest sooner along the path. Where L > U
somewhere on the way, no admissible deceleration exists: the state cannot be stopped on the
path within the limits, and the problem says so.

Integration: steps of constant acceleration, the acceleration being the less aggressive of L
at the start of the step and at its predicted end, so the limits hold at both ends of every
step (torques between the ends deviate by O(dt^2); the 0.1 ms verification measures it). A
step changes the speed by at most ``dv`` (5 %) of itself, within [dt, 10 dt] (dt = 0.2 ms);
the smooth variant uses fixed steps of dt.

The smooth variant also bounds the rate of every joint torque, |d tau_i / dt| <= tau_dot_max,i
(Franka: 1000 N m/s). The dominant term of d tau_i / dt is a_i gamma_dddot, so the path jerk is
limited to J = margin * min_i tau_dot_max,i / |a_i|: the acceleration ramps from gamma_ddot(t*)
(continuous at t*) towards L at rate J, and near rest it ramps back to zero so that it reaches
zero together with the speed (switching when x <= gamma_ddot^2 / (2 J)).
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np

from safestop.numba_support import call_omitting, formula, njit_or_plain, plain
from safestop.paths.path_dynamics import PathDynamics
from safestop.stops.base import Stop, StopProblem
from safestop.stops.constraints import ConstraintSet
from safestop.stops.path_consistent import PathConsistentStopProblem, check_path_state

#: Accuracy of the step-end limits of the braking law (relative), plain and smooth variants.
PLAIN_TOLERANCE = 2e-2
SMOOTH_TOLERANCE = 2e-2

#: Outcome codes of the braking integration.
STOPPED, INADMISSIBLE, TOO_LONG, PATH_END = 0, 1, 2, 3
STATUS_TEXT = {STOPPED: "stopped", INADMISSIBLE: "no admissible deceleration", TOO_LONG: "not at rest in time",
               PATH_END: "reached the end of the path"}


@njit_or_plain(cache=True, _nrt=False)
def _half_line(alpha, beta, lo, hi):
    """[lo, hi] intersected with {u : alpha u <= beta} (an empty result has lo > hi)."""
    if abs(alpha) <= 1e-12:
        return (lo, hi) if beta >= 0.0 else (1.0, -1.0)
    if alpha > 0.0:
        return lo, min(hi, beta / alpha)
    return max(lo, beta / alpha), hi


@njit_or_plain(cache=True, _nrt=False)
def _abs_interval(a, d, r, t):
    """{u : |a u + r| + d |u| <= t} for d >= 0: an interval (convex in u); lo > hi when empty."""
    # u >= 0: (a + d) u <= t - r and (d - a) u <= t + r.
    lo1, hi1 = _half_line(a + d, t - r, 0.0, math.inf)
    lo1, hi1 = _half_line(d - a, t + r, lo1, hi1)
    # u <= 0: (a - d) u <= t - r and -(a + d) u <= t + r.
    lo2, hi2 = _half_line(a - d, t - r, -math.inf, 0.0)
    lo2, hi2 = _half_line(-(a + d), t + r, lo2, hi2)
    if lo1 > hi1:
        return lo2, hi2
    if lo2 > hi2:
        return lo1, hi1
    return lo2, hi1


@njit_or_plain(cache=True, _nrt=False)
def _bounds(g, x, h, A, B, C, DQ, DDQ, FV, FC, tau_max, qdd_max, tau_dot_max, bt=None, qddd_max=None):
    """(L, U, J): admissible path acceleration interval at (gamma, gamma_dot), and jerk bound.

    ``qddd_max``: None, or the joint jerk limits, whose dominant term q'_i gamma_dddot also
    bounds the path jerk J (the ``executable`` set; None is pruned when compiling).

    ``bt``: None (the nominal model), or the half-width tables (DA, DB, DC, DFV, DFC) of a
    parameter box's :class:`~safestop.paths.path_dynamics.RobustTables`, whose centre's tables
    are then A, B, C: every model of the box within its limit. Joint i then admits the
    gamma_ddot of |a gamma_ddot + r| + da |gamma_ddot| <= tau_max - (db x^2 + dc + friction's
    half-width), an interval (:func:`_abs_interval`). With None the box's branch is pruned when
    compiling: the nominal arithmetic is unchanged, bit for bit.
    """
    if bt is not None:
        DA, DB, DC, DFV, DFC = bt
    n_nodes = A.shape[0]
    xx = min(max(g, 0.0), 1.0) / h
    i = min(int(xx), n_nodes - 2)
    f = xx - i
    lo = -math.inf
    hi = math.inf
    jmax = math.inf
    x2 = x * x
    sx = 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 1.0)  # at rest: the sign of the motion just ended
    for m in range(A.shape[1]):
        a = A[i, m] + f * (A[i + 1, m] - A[i, m])
        b = B[i, m] + f * (B[i + 1, m] - B[i, m])
        c = C[i, m] + f * (C[i + 1, m] - C[i, m])
        dq = DQ[i, m] + f * (DQ[i + 1, m] - DQ[i, m])
        sdq = 1.0 if dq > 0.0 else (-1.0 if dq < 0.0 else 0.0)
        r = b * x2 + c + FV[m] * dq * x + FC[m] * sdq * sx
        tm = tau_max[m]
        if bt is not None:
            da = DA[i, m] + f * (DA[i + 1, m] - DA[i, m])
            db = DB[i, m] + f * (DB[i + 1, m] - DB[i, m])
            dc = DC[i, m] + f * (DC[i + 1, m] - DC[i, m])
            t = tm - (db * x2 + dc + DFV[m] * abs(dq * x) + DFC[m] * abs(sdq))
            if t < 0.0:
                return 1.0, -1.0, jmax
            l1, u1 = _abs_interval(a, da, r, t)
            if l1 > u1:
                return 1.0, -1.0, jmax
            lo = max(lo, l1)
            hi = min(hi, u1)
            if abs(a) > 1e-12 and tau_dot_max[m] != math.inf:
                jmax = min(jmax, tau_dot_max[m] / (abs(a) + da))
        elif abs(a) > 1e-12:
            l1 = (-tm - r) / a
            u1 = (tm - r) / a
            if a < 0.0:
                l1, u1 = u1, l1
            lo = max(lo, l1)
            hi = min(hi, u1)
            if tau_dot_max[m] != math.inf:
                jmax = min(jmax, tau_dot_max[m] / abs(a))
        elif abs(r) > tm:
            return 1.0, -1.0, jmax  # no s_ddot can help: inadmissible
        if qddd_max is not None:
            dqa = abs(DQ[i, m] + f * (DQ[i + 1, m] - DQ[i, m]))
            if dqa > 1e-12:
                jmax = min(jmax, qddd_max[m] / dqa)
        qm = qdd_max[m]
        if qm != math.inf:
            ddq = DDQ[i, m] + f * (DDQ[i + 1, m] - DDQ[i, m])
            rr = ddq * x2
            if abs(dq) > 1e-12:
                l1 = (-qm - rr) / dq
                u1 = (qm - rr) / dq
                if dq < 0.0:
                    l1, u1 = u1, l1
                lo = max(lo, l1)
                hi = min(hi, u1)
            elif abs(rr) > qm:
                return 1.0, -1.0, jmax
    return lo, hi, jmax


@njit_or_plain(cache=True, _nrt=False)
def _brake(g0, x0, acc0, h, A, B, C, DQ, DDQ, FV, FC, tau_max, qdd_max, tau_dot_max, smooth, margin,
           dt_min, dv, t_max, out_s, out_x, out_a, out_j, out_dt, bt=None, qddd_max=None):
    """Integrate the braking law; returns (steps, status, gamma where it failed).

    Step k starts at (out_s, out_x, out_a) and lasts out_dt with constant jerk out_j (zero
    for the bang-bang law, whose acceleration is constant per step). ``bt`` and ``qddd_max``
    as in :func:`_bounds`.
    """
    s = g0
    x = x0
    acc = acc0
    n = 0
    cap = out_s.shape[0]
    t = 0.0
    ending = False
    while True:
        if n >= cap or t >= t_max:
            return n, 2, s
        lo, hi, jmax = _bounds(s, x, h, A, B, C, DQ, DDQ, FV, FC, tau_max, qdd_max, tau_dot_max, bt, qddd_max)
        if lo > hi:
            return n, 1, s
        if lo == -math.inf:
            # No joint moves with the path here (q' = 0, e.g. at a waypoint): the robot is at
            # rest whatever gamma_dot is, so the stop ends now.
            out_s[n] = s
            out_x[n] = x
            out_a[n] = 0.0
            out_j[n] = 0.0
            out_dt[n] = 0.0
            return n + 1, 0, s
        if smooth:
            dt = dt_min
            jm = margin * jmax
            if not ending and acc < 0.0 and x <= acc * acc / (2.0 * jm):
                ending = True
            if ending:
                # The jerk that brings the acceleration and the speed to zero together from here
                # (x = acc^2 / (2 j)): the switch above lags by up to one step, and a constant jm
                # would then leave the stop ending with a deceleration of up to sqrt(2 jm |acc| dt).
                # Not clamped at zero: the step then ends where the speed does, acceleration zero.
                a_end = acc + (acc * acc / (2.0 * x) if x > 0.0 else jm) * dt
            else:
                a_end = acc - jm * dt
            # The torque limits come first: the rate bound yields where L moves faster than J.
            a_end = min(max(a_end, lo), hi)
            a0 = acc
            jerk = (a_end - a0) / dt
        else:
            # Step: the speed may change by at most ``dv`` of itself, between dt and 10 dt.
            dt = dt_min
            if lo < 0.0:
                dt = min(max(dv * x / (-lo), dt_min), 10.0 * dt_min)
            # Predict the end of the step with L at its start, then take the gentler of the two.
            # A step that reaches rest within dt ends at rest, where the x^2 terms of the limits
            # vanish: near a waypoint (q' -> 0) L there differs from L at the start by more than
            # the law's tolerance (2.4-2.6 % in joint acceleration, Panda, ``franka``); of L at
            # rest only a deceleration is kept.
            a = lo
            xp = x + lo * dt
            at_rest = not xp > 0.0
            if not at_rest or lo < 0.0:
                if at_rest:
                    sp, xp = s + 0.5 * x * x / (-lo), 0.0
                else:
                    sp = s + x * dt + 0.5 * lo * dt * dt
                lp, hp, _ = _bounds(sp, xp, h, A, B, C, DQ, DDQ, FV, FC, tau_max, qdd_max, tau_dot_max, bt,
                                    qddd_max)
                if lp <= hp and (lp < 0.0 or not at_rest):
                    a = max(lo, lp)
            a0 = a
            a_end = a
            jerk = 0.0
        # Speed at the end of the step; if it reaches zero inside, end the stop there.
        step = dt
        done = False
        x_end = x + a0 * dt + 0.5 * jerk * dt * dt
        if x_end <= 0.0:
            # Smallest positive root of x + a0 r + jerk r^2 / 2 = 0.
            if jerk == 0.0:
                step = x / (-a0) if a0 < 0.0 else dt
            else:
                disc = a0 * a0 - 2.0 * jerk * x
                disc = max(disc, 0.0)
                r1 = (-a0 - math.sqrt(disc)) / jerk
                r2 = (-a0 + math.sqrt(disc)) / jerk
                step = dt
                if 0.0 < r1 <= dt:
                    step = r1
                if 0.0 < r2 <= dt and r2 < step:
                    step = r2
            step = min(max(step, 0.0), dt)
            done = True
        elif smooth and ending and a_end >= 0.0:
            # Acceleration back at zero together with the speed: where the ramp reaches zero.
            if jerk > 0.0 and a0 < 0.0:
                step = min(-a0 / jerk, dt)
            done = True
        s_new = s + x * step + 0.5 * a0 * step * step + jerk * step * step * step / 6.0
        out_s[n] = s
        out_x[n] = x
        out_a[n] = a0
        out_j[n] = jerk
        out_dt[n] = step
        n += 1
        t += step
        if s_new >= 1.0:
            return n, 3, 1.0
        s = s_new
        x = 0.0 if done else x + a0 * step + 0.5 * jerk * step * step
        acc = a0 + jerk * step
        if done or x <= 0.0:
            return n, 0, s


@formula
def time_optimal_state(steps, t_start, t_s, t):
    """(gamma, gamma_dot, gamma_ddot) of a braking law of steps of constant path jerk at ``t``.

    ``steps`` holds one column per step, its rows the step's start (from ``t_start``) and the
    path state and jerk there: (t_k, s_k, x_k, a_k, j_k); ``t_s`` is the time to rest. Before
    ``t_start`` the state is the first step's start, after the rest the rest (the speed and the
    acceleration zero). The speed of a step is kept at or above zero (a NaN stays).
    """
    tau = min(max(t - t_start, 0.0), t_s)
    n = steps.shape[1]
    # The last step that starts at or before tau (np.searchsorted(..., side="right") - 1).
    lo, hi = 0, n
    if tau == tau:
        while lo < hi:
            mid = (lo + hi) // 2
            if steps[0, mid] <= tau:
                lo = mid + 1
            else:
                hi = mid
    else:  # (NaN: searchsorted puts it after every step)
        lo = n
    k = min(max(lo - 1, 0), n - 1)
    r = tau - steps[0, k]
    s, x, a, j = steps[1, k], steps[2, k], steps[3, k], steps[4, k]
    g = s + r * (x + r * (0.5 * a + r * j / 6.0))
    gd = x + r * (a + 0.5 * j * r)
    if gd <= 0.0:  # (a NaN stays; -0.0 becomes 0.0, as in the dense form)
        gd = 0.0
    gdd = a + j * r
    return g, 0.0 if tau >= t_s else gd, 0.0 if t > t_start + t_s else gdd


_time_optimal_state = plain(time_optimal_state)


class TimeOptimalStop(Stop):
    """A braking law along the path given as steps of constant path acceleration."""

    def __init__(self, pd: PathDynamics, t_start: float, s: np.ndarray, x: np.ndarray, a: np.ndarray,
                 j: np.ndarray, dt: np.ndarray, approach: str) -> None:
        self.pd = pd
        self.approach = approach
        self.t_start = float(t_start)
        self._s, self._x, self._a, self._j, self._dt = s, x, a, j, dt
        self._t = np.concatenate([[0.0], np.cumsum(dt)])
        self.t_s = float(self._t[-1])
        k, d = len(s) - 1, dt[-1]
        self.gamma_end = float(s[k] + x[k] * d + 0.5 * a[k] * d * d + j[k] * d**3 / 6.0)
        self.gamma0 = float(s[0])

    def _path_state(self, t: np.ndarray):
        tau = np.clip(np.asarray(t, dtype=float) - self.t_start, 0.0, self.t_s)
        k = np.clip(np.searchsorted(self._t, tau, side="right") - 1, 0, len(self._s) - 1)
        r = tau - self._t[k]
        a, j = self._a[k], self._j[k]
        g = self._s[k] + r * (self._x[k] + r * (0.5 * a + r * j / 6.0))
        gd = self._x[k] + r * (a + 0.5 * j * r)
        # Not np.maximum: the sign of the zero it returns for -0.0 is not documented.
        gd = np.where(gd <= 0.0, 0.0, gd)
        gdd = a + j * r
        after = np.asarray(t, dtype=float) > self.t_start + self.t_s
        return g, np.where(tau >= self.t_s, 0.0, gd), np.where(after, 0.0, gdd)

    def joint_state(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        g, gd, gdd = self._path_state(t)
        path = self.pd.path
        dq = path.dq(g)
        return path.q(g), dq * gd[:, None], dq * gdd[:, None] + path.ddq(g) * (gd * gd)[:, None]

    def state_at(self, t: float):
        """(q, qd, qdd) at one time: the per-cycle fast path of :meth:`joint_state`."""
        return self.pd.path.joint_reference(*self.path_state(t))

    def path_gamma(self, t: float) -> float:
        return self.path_state(t)[0]

    def path_state(self, t: float) -> tuple[float, float, float]:
        """(gamma, gamma_dot, gamma_ddot) at one time: :meth:`_path_state` in scalar
        arithmetic (:func:`time_optimal_state`: the same operations in the same order, so the
        same doubles), the call of every cycle of an executed stop."""
        return _time_optimal_state(self.steps, self.t_start, self.t_s, float(t))

    @cached_property
    def steps(self) -> np.ndarray:
        """The steps as :func:`time_optimal_state` takes them: rows (t_k, s_k, x_k, a_k, j_k)."""
        return np.ascontiguousarray(np.vstack([self._t[:-1], self._s, self._x, self._a, self._j]), dtype=float)

    def coulomb_sign(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        g, _, _ = self._path_state(t)
        return np.sign(self.pd.path.dq(g))  # the motion is forward until rest (the inside limit)

    def stopping_distance(self) -> np.ndarray:
        return self.pd.swept_distance(self.gamma0, self.gamma_end)

    @cached_property
    def final_configuration(self) -> np.ndarray:
        return self.pd.path.q(self.gamma_end)

    @property
    def gamma_start(self) -> float:
        return self.gamma0

    @property
    def resume_gamma(self) -> float:
        return min(max(float(self.gamma_end), 0.0), 1.0)  # (np.clip costs a cycle 10-40 us)


class TimeOptimalStopProblem(StopProblem):
    """The braking of approach (3) as a stop problem: its only candidate is the optimum.

    When no admissible deceleration exists on the way (or the robot is still moving at
    ``t_max``), the problem falls back to the cubic stop of approach (1) and says so in
    :attr:`fallback_reason`.
    """

    def __init__(self, pd: PathDynamics, constraints: ConstraintSet, t_start: float, gamma: float,
                 gamma_dot: float, gamma_ddot: float, *, smooth: bool = False, dt: float = 2e-4, dv: float = 0.05,
                 t_max: float = 2.0, tau_dot_max: np.ndarray | None = None, margin: float = 0.8) -> None:
        check_path_state(gamma, gamma_dot, gamma_ddot, t_start)
        self.pd = pd
        self.constraints = constraints
        self.t_start = float(t_start)
        self.gamma, self.gamma_dot, self.gamma_ddot = float(gamma), float(gamma_dot), float(gamma_ddot)
        commands = constraints.commands
        # A set with command-rate limits (``executable``) brakes smoothly: the bang-bang law's
        # acceleration jumps at t* and at rest, which no jerk limit allows.
        self.smooth = bool(smooth) or commands is not None
        if commands is not None and tau_dot_max is None:
            tau_dot_max = commands.torque_rate.tau_dot_max
        if self.smooth and tau_dot_max is None:
            tau_dot_max = pd.robot.limits.tau_dot_max
        self.tau_dot_max = (np.full(pd.robot.nq, np.inf) if tau_dot_max is None
                            else np.asarray(tau_dot_max, dtype=float))
        self.margin = float(margin)
        self.dt = float(dt)
        self.dv = float(dv)
        self.t_max = float(t_max)
        cap = int(math.ceil(self.t_max / self.dt)) + 8
        s, x, a, j, d = (np.empty(cap) for _ in range(5))
        box = constraints.box(pd.robot)
        self.tables = None if box is None else pd.robust_tables(box)
        tb = self.tables
        # Over a set of models: the tables of its box's centre, and its half-widths (bt).
        ta, tb_, tc, bt = (pd.a, pd.b, pd.c, None) if tb is None else (tb.a, tb.b, tb.c,
                                                                       (tb.da, tb.db, tb.dc, tb.dfv, tb.dfc))
        # The 1 kHz commands must meet the torque and acceleration limits themselves, not to the
        # law's accuracy: with command-rate limits the law brakes within (1 - tolerance) of them.
        tau_max, qdd_max = constraints.tau_max, constraints.qdd_max
        if commands is not None:
            tau_max, qdd_max = tau_max * (1.0 - SMOOTH_TOLERANCE), qdd_max * (1.0 - SMOOTH_TOLERANCE)
        n, status, where = call_omitting(_brake, self.gamma, max(self.gamma_dot, 0.0), self.gamma_ddot, pd.h, ta,
                                         tb_, tc, pd.dq, pd.ddq, pd.fv, pd.fc, tau_max, qdd_max,
                                         self.tau_dot_max, self.smooth, self.margin, self.dt, self.dv, self.t_max,
                                         s, x, a, j, d, bt, None if commands is None else commands.jerk.qddd_max)
        self.status = int(status)
        self.status_gamma = float(where)
        name = "time_optimal_smooth" if self.smooth else "time_optimal"
        if n == 0 or (self.gamma_dot <= 0.0 and not self.smooth):
            s[0], x[0], a[0], j[0], d[0], n = self.gamma, 0.0, 0.0, 0.0, 0.0, 1
            self.status = STOPPED if self.status != INADMISSIBLE else self.status
        self.braking = TimeOptimalStop(pd, t_start, s[:n].copy(), x[:n].copy(), a[:n].copy(), j[:n].copy(),
                                       d[:n].copy(), name)
        self.fallback: PathConsistentStopProblem | None = None
        self.fallback_reason = ""
        # Accuracy of the step-end limits: the plain law takes the gentler of L at both ends of a
        # step (deviation O(dt^2), below 1e-4 in tests/test_time_optimal.py); the smooth law
        # clamps its ramp to the limits of the step's start, a deviation of a few 1e-3.
        self.tolerance = SMOOTH_TOLERANCE if self.smooth else PLAIN_TOLERANCE
        self._step_violation: float | None = None
        if self.status not in (STOPPED, PATH_END):
            self.fallback = PathConsistentStopProblem(pd, constraints, t_start, gamma, gamma_dot, gamma_ddot)
            self.fallback_reason = (f"time-optimal braking: {STATUS_TEXT[self.status]} at gamma = "
                                    f"{self.status_gamma:.4f}; fell back to the cubic stop")

    @property
    def motion(self):
        return self.pd.path.joint_reference(self.gamma, self.gamma_dot, self.gamma_ddot)

    def with_margin(self, margin: float) -> TimeOptimalStopProblem:
        """The same braking from the same state with the path jerk at ``margin`` of its bound
        (the smooth law neglects all but the dominant term of the torque rate and the jerk)."""
        return TimeOptimalStopProblem(self.pd, self.constraints, self.t_start, self.gamma, self.gamma_dot,
                                      self.gamma_ddot, smooth=self.smooth, dt=self.dt, dv=self.dv, t_max=self.t_max,
                                      tau_dot_max=self.tau_dot_max, margin=margin)

    @property
    def t_opt(self) -> float:
        """Duration of the braking law (NaN when it failed)."""
        return self.braking.t_s if self.fallback is None else float("nan")

    def ratios(self, t_s: float) -> np.ndarray:
        if self.fallback is not None:
            return self.fallback.ratios(t_s)
        st = self.braking
        t = st.t_start + np.concatenate([st._t[:-1], [st.t_s]])
        g, gd, gdd = st._path_state(t)
        gdd[-1] = st._a[-1] + st._j[-1] * st._dt[-1]
        r = self.pd.torque_bound(g, gd, gdd, np.ones_like(g), self.tables) / self.constraints.tau_max
        if self.constraints.acceleration is not None:
            r = np.concatenate([r, np.abs(self.pd.joint_acceleration(g, gd, gdd)) / self.constraints.qdd_max], 1)
        return r

    def step_violation(self) -> float:
        """max ratio - 1 of the braking law at the ends of its steps (computed once)."""
        if self._step_violation is None:
            self._step_violation = float(np.max(self.ratios(self.braking.t_s))) - 1.0
        return self._step_violation

    def violation(self, t_s: float) -> float:
        """Whether the stop of ``t_s`` is the braking law and the braking law meets its limits.

        The braking law is the only candidate: no admissible stop along the path is shorter, so
        a ``t_s`` below its duration (by more than 1e-9 relative) is infeasible, by the relative
        shortfall. Otherwise the constraint ratios are recomputed at the ends of every step
        (:meth:`ratios`); they hold there up to the integration's accuracy
        (:attr:`tolerance`, O(dt^2) of the steps), which is subtracted.
        """
        if self.fallback is not None:
            return self.fallback.violation(t_s)
        t_opt = self.braking.t_s
        if not math.isfinite(t_s):
            return math.inf
        if t_s < t_opt * (1.0 - 1e-9) - 1e-12:
            return (t_opt - t_s) / max(t_opt, 1e-12)
        return self.step_violation() - self.tolerance

    def first_feasible(self, grid, tol, hint=None):
        if self.fallback is not None:
            return self.fallback.first_feasible(grid, tol, hint)
        return self.braking.t_s, True, 1

    def stop(self, t_s: float) -> Stop:
        if self.fallback is not None:
            return self.fallback.stop(t_s)
        return self.braking
