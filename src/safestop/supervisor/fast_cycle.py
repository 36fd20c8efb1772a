"""The supervisor's ordinary cycle in one compiled call: :meth:`Supervisor.update` at compiled speed.

With the stops planned ahead (``planning = "ahead"``), most cycles of the library's supervisor
decide nothing: the robot moves (or resumes) under its law, the planned stop of this cycle's
braking instant is ready, the data are good, nobody is in danger and no monitor fires. Such an
*ordinary cycle* does the same work whatever the approach: the law's gamma at t, S_r from the
path table, r_SZ, the person's speed window and S_h, the forward kinematics of the measured
configuration and the closest pair, the danger test, the command from the path at the law's
state and the tracking monitor. In Python that is 90-110 us, mostly glue around kernels that
are compiled already; :func:`ordinary_cycle` does all of it in one compiled call, with the same
kernels and formulas the Python cycle calls (:mod:`safestop.timing.laws`,
:mod:`safestop.separation.protective_distance`, :mod:`safestop.supervisor.cycle`, the speed
window's :func:`~safestop.supervisor.monitors._step`, the path table's swept distance, the
chain's point kinematics, :func:`~safestop.geometry.distance_kernel.closest_pair`'s kernel, the
path reference), so its numbers are the Python cycle's, bit for bit.

The cycles that follow a decision are compiled alike: :func:`braking_cycle` while the robot
reacts or brakes (no check: it is committed to its stop), :func:`rest_cycle` while it waits at
rest for the way to clear (the check of the resume law that would start now). The three share
the input checks, the speed window's step, the check and the tracking monitor
(``_inputs``, ``_observe``, ``_separation``, ``_tracking_ok``).

The call decides whether the cycle is ordinary. When it is not (bad or stale data, a person
too fast, the end of the path, danger, a tracking fault, a robot moving at rest, the cycle that
comes to rest), it says why (:data:`WHY`) and the supervisor runs the cycle in Python from an
unchanged state. The
call changes nothing but its work arrays, with one exception that the Python cycle would make
alike: when the person's data are good it steps their speed window, exactly as
``HumanSpeedMonitor.update`` would, and the supervisor records the step; the Python cycle that
follows sees the stamp already taken (a stamp that is not newer adds nothing) and computes the
same estimate and S_h speed from it.

Deny by default: the fast path runs only on settings :data:`SUPPORTED` lists field by field
(:func:`refusal`), for the supervisor class itself (a subclass may change any step), on a
:class:`~safestop.paths.quintic_path.QuinticPath` with a compiled chain, and Numba is needed.
Anything else runs every cycle in Python, and :attr:`Supervisor.fast_cycle_refusal` says why.
"""

from __future__ import annotations

import math

import numpy as np

from safestop.numba_support import optional_njit
from safestop.stops.base import ShiftedStop
from safestop.stops.path_consistent import PathConsistentStop
from safestop.stops.quintic import QuinticStop
from safestop.stops.time_optimal import TimeOptimalStop
from safestop.supervisor.cycle import STOPPED as STOPPED_STATE
from safestop.supervisor.support_rules import Rule, any_value, field_refusal, one_of, only
from safestop.timing.laws import CubicStopLaw, NominalLaw

njit = optional_njit()

#: What :func:`ordinary_cycle` found (``out[STATUS]``): the cycle is ordinary, or why the
#: Python cycle must run it.
ORDINARY, ROBOT_STATE, HUMAN_DATA, END_OF_PATH, TOO_FAST, DANGER, TRACKING, AT_REST, REST_FAULT = range(9)
WHY = ("ordinary", "measured robot state not finite", "human data not finite, negative, stale or from the future",
       "end of the path", "person too fast", "danger", "tracking error", "the stop comes to rest",
       "the robot moves while at rest")

# The constants (``par``): set at set-up.
(P_EPS, P_MAX_AGE, P_XI, P_V_H, P_V_MAX, P_GATE, P_MAX_OUT, P_WINDOW, P_MIN_SAMPLES, P_MIN_SPAN, P_NOISE_FACTOR,
 P_MEMORY, P_SPEED_MODEL, P_MONITOR, P_TRACKING, P_TRACKING_LIMIT, P_H) = range(17)
N_PAR = 17
# The law and the planned stop (``plan``): set when either changes.
(L_KIND, L_T0, L_G0, L_RATE, L_BLEND, L_STATE, L_RESUME_END, E_GAMMA, E_TS, E_BRAKE_AT) = range(10)
N_PLAN = 10
#: The law codes of ``plan[L_KIND]``.
LAW_NOMINAL, LAW_RESUME = 0, 1

# The stop being executed (``brake``), for :func:`braking_cycle`: the state's code, when it starts
# braking and comes to rest, the stop's kind and shift, and its cubic law on the path (or, for
# the quintic stop, t_start and t_s).
(B_STATE, B_START, B_END, B_KIND, B_SHIFT, B_T0, B_G0, B_GD0, B_GDD0, B_TS, B_K) = range(11)
N_BRAKE = 11
#: The stop codes of ``brake[B_KIND]``.
STOP_CUBIC, STOP_QUINTIC, STOP_TIME_OPTIMAL = 0, 1, 2
# The rest monitor (``rest``), for :func:`rest_cycle`: whether it is on, its limit, and the time
# of the last measured configuration (whether there is one).
(R_ON, R_LIMIT, R_PREV_T, R_HAS_PREV) = range(4)
N_REST = 4
# What the call found (``out``).
(STATUS, G, GD, GDD, MARGIN, K, J, DIST, S_H, AGE, V, NOISE_MARGIN, ESTIMATE, NOTE, EVENT, OBSERVED, SPEED, NOISE,
 PEAK, PEAK_T, STATE_AFTER) = range(21)
N_OUT = 21
#: Values larger than this in the inputs are not taken (their sums could overflow, which the
#: Python cycle's finiteness test of the sums would reject): such a cycle runs in Python.
_HUGE = 1e150

_NUMBER = "a number the fast path reads as it is"
_PYTHON = "used only by the cycles that decide something, which run in Python"
_PLANNED = "read by the planning of the stops, whose results the fast path takes as they are"

#: For each settings class, every field and the values the fast path implements.
SUPPORTED: dict[str, dict[str, Rule]] = {
    "SupervisorSettings": {
        "period": any_value("the watchdog's limit, read in the fast path's time check"),
        "separation": any_value("checked field by field (SeparationParameters)"),
        "nominal_rate": any_value("read from the timing law"),
        "resume_blend": any_value("read from the timing law"),
        "max_data_age": any_value(_NUMBER),
        "resume_hysteresis": any_value(_PYTHON + " (the resume check at rest)"),
        "resume_dwell": any_value(_PYTHON + " (the resume check at rest)"),
        "start_stopped": any_value(_PYTHON),
        "fallback": any_value(_PLANNED),
        "verified_stops": any_value(_PLANNED),
        "tracking_limit": any_value(_NUMBER + " (None: no tracking monitor)"),
        "rest_speed_limit": any_value("the rest monitor checks at rest only, in Python; the fast path keeps "
                                      "its joint-speed history"),
        "human_speed_max": any_value(_NUMBER + " (None: no speed window)"),
        "human_speed_window": any_value("read from the speed window"),
        "human_speed_memory": any_value(_NUMBER),
        "human_noise_factor": any_value(_NUMBER),
        "planning": only("ahead", "the fast path reads the stops planned ahead; a stop planned in the cycle "
                         "is a solve"),
        "plan_spacing": any_value(_PLANNED),
        "plan_horizon": any_value(_PLANNED),
        "watchdog_periods": any_value("the watchdog's limit, read in the fast path's time check"),
        "rest_in_period": any_value("applied to the braking call's command after it, as in Python"),
        "extrapolated_cycles": any_value(_PYTHON + " (a late call)"),
        "budget": any_value("counted by the latency measures, not by the cycle"),
    },
    "SeparationParameters": {
        "reaction_time": any_value(_PLANNED + " (the braking instants)"),
        "human_speed": any_value(_NUMBER),
        "xi": any_value(_NUMBER),
        "speed_model": one_of(("constant", "iso13855"), "the fast path takes its code (human_separation)"),
    },
}


def refusal(sup, supervisor_class: type) -> str:
    """Why the supervisor ``sup`` cannot run its ordinary cycles compiled ('' when it can);
    ``supervisor_class`` is :class:`~safestop.supervisor.Supervisor` itself."""
    from safestop.paths.quintic_path import QuinticPath

    if njit is None:
        return "Numba is not available (or SAFESTOP_NO_NUMBA is set)"
    if type(sup) is not supervisor_class:
        return f"a subclass of Supervisor ({type(sup).__name__}) may change any step of the cycle"
    s = sup.settings
    for obj in (s, s.separation):
        why = field_refusal(obj, SUPPORTED, "supervisor's fast path")
        if why:
            return why
    if type(sup.path) is not QuinticPath:
        return f"path type {type(sup.path).__name__} (the fast path evaluates QuinticPath's quintic segments)"
    if sup.chain is None:
        return "no compiled kinematic chain for this robot"
    return ""


if njit is not None:
    from safestop.geometry.distance_kernel import _FLOOR, _PAR2, _closest
    from safestop.paths.path_dynamics import _swept_into
    from safestop.paths.quintic_path import _reference_into
    from safestop.robot.kernels import SINCOS_LIBRARY, point_kinematics_batch_into
    from safestop.separation.protective_distance import human_separation, zone_radius
    from safestop.stops._quintic_kernel import horner_into
    from safestop.stops.time_optimal import time_optimal_state
    from safestop.supervisor.cycle import REACTING as REACTING_CODE
    from safestop.supervisor.cycle import STOPPED as STOPPED_CODE
    from safestop.supervisor.cycle import data_age, is_danger, path_done, top_of_cycle
    from safestop.supervisor.monitors import _step, max_abs_diff, window_filled
    from safestop.supervisor.speed_pool import speed_choice
    from safestop.timing.laws import cubic_state, nominal_state, resume_state

    @njit(cache=True, _nrt=False)
    def _copy_rows(dst, src):
        """Copy the (n, 3) ``src`` into ``dst``; False at a value that is not finite or above
        :data:`_HUGE` in size."""
        for i in range(src.shape[0]):
            for c in range(3):
                x = src[i, c]
                if not abs(x) <= _HUGE:
                    return False
                dst[i, c] = x
        return True

    @njit(cache=True, _nrt=False)
    def _copy_vector(dst, src, lo):
        """Copy the (n,) ``src`` into ``dst``; False at a value that is not finite, above
        :data:`_HUGE` or below ``lo``."""
        for i in range(src.shape[0]):
            x = src[i]
            if not (lo <= x <= _HUGE):
                return False
            dst[i] = x
        return True

    @njit(cache=True, _nrt=False, inline="always")
    def _inputs(par, t, q, qd, has_qd, ha, hb, hr, stamp, qc, qdc, hac, hbc, hrc, out):
        """The data checks of Supervisor.update, copying the inputs into ``qc`` .. ``hrc``:
        :data:`ORDINARY` or why the Python cycle must run (no traceback, no silently wrong
        number: any doubt is a cycle for the Python path, which names the problem). The shapes
        first: the caller checked the arrays' types and dimensions only, and the copies write
        by them. The robot's state whole before the person's: a status past ROBOT_STATE says
        that q (and qd) are good, which the Python cycle then takes as checked."""
        eps = par[P_EPS]
        out[OBSERVED] = 0.0
        nq, m = qc.shape[0], hac.shape[0]
        if (q.shape[0] != nq or (has_qd and qd.shape[0] != nq) or not _copy_vector(qc, q, -_HUGE)
                or (has_qd and not _copy_vector(qdc, qd, -_HUGE))):
            return ROBOT_STATE
        if (m == 0 or ha.shape[0] != m or ha.shape[1] != 3 or hb.shape[0] != m or hb.shape[1] != 3
                or hr.shape[0] != m):
            return HUMAN_DATA
        age = t - stamp
        if not (_copy_rows(hac, ha) and _copy_rows(hbc, hb) and _copy_vector(hrc, hr, 0.0)
                and -eps <= age <= par[P_MAX_AGE] + eps):
            return HUMAN_DATA
        return ORDINARY

    @njit(cache=True, _nrt=False, inline="always")
    def _observe(par, stamp, last_stamp, speed, noise, peak, peak_t, buf_t, buf_p, sums, xref, st, hac, hbc, out):
        """The human-speed monitor (HumanSpeedMonitor.update and PersonSpeed.observe) on the
        checked data: steps the window, writes what the monitor and the person record into
        ``out`` and returns the speed and noise margin S_h uses."""
        event = 0
        if stamp > last_stamp:
            sp, ns, event = _step(buf_t, buf_p, sums, xref, st, stamp, hac, hbc, par[P_GATE], par[P_MAX_OUT],
                                  par[P_WINDOW])
            if sp >= 0.0:
                speed, noise = sp, ns
            last_stamp = stamp
        est = speed if window_filled(buf_t, st, par[P_MIN_SAMPLES], par[P_MIN_SPAN]) else math.nan
        v_used, noise_margin, note, peak, peak_t = speed_choice(est, noise, par[P_V_H], par[P_V_MAX],
                                                                par[P_NOISE_FACTOR], par[P_MEMORY], peak, peak_t,
                                                                stamp)
        out[OBSERVED] = 1.0
        out[EVENT] = event
        out[SPEED] = speed
        out[NOISE] = noise
        out[PEAK] = peak
        out[PEAK_T] = peak_t
        out[ESTIMATE] = est
        out[NOTE] = note
        out[V] = v_used
        out[NOISE_MARGIN] = noise_margin
        return v_used, noise_margin

    @njit(cache=True, _nrt=False, inline="always")
    def _speed(par, stamp, last_stamp, speed, noise, peak, peak_t, v_used, noise_margin, buf_t, buf_p, sums, xref, st,
               hac, hbc, out):
        """:func:`_observe` when the speed window is on (``par[P_MONITOR]``): whether the person is
        within the monitored maximum, and the speed and noise margin S_h uses (``v_used`` and
        ``noise_margin`` as given when the window is off)."""
        if par[P_MONITOR] == 0.0:
            return True, v_used, noise_margin
        v_used, noise_margin = _observe(par, stamp, last_stamp, speed, noise, peak, peak_t, buf_t, buf_p, sums, xref,
                                        st, hac, hbc, out)
        return not out[ESTIMATE] > par[P_V_MAX], v_used, noise_margin

    @njit(cache=True, _nrt=False, inline="always")
    def _law_state(plan, t):
        """(gamma, gamma_dot, gamma_ddot) at ``t`` of the law that ``plan`` holds."""
        if plan[L_KIND] == LAW_NOMINAL:
            return nominal_state(plan[L_T0], plan[L_G0], plan[L_RATE], t)
        return resume_state(plan[L_T0], plan[L_G0], plan[L_RATE], plan[L_BLEND], t)

    @njit(cache=True, _nrt=False, inline="always")
    def _separation(par, plan, s_s, t, g, stamp, v_used, noise_margin, w_table, chain, points, ssl_index, r_v, qc,
                    hac, hbc, hrc, pos, vel, zero, dkin, off_b, out, r_sz, s_r):
        """Supervisor._scheduled_check at the path parameter ``g``: the zone of the planned stop
        (``plan``'s ``E_*``, ``s_s``: S_r and r_SZ into ``s_r`` and ``r_sz``) and the SSM test of the
        measured ``qc`` against the person's SSLs; returns the margin, with the check's figures in
        ``out``."""
        _swept_into(w_table, par[P_H], g, plan[E_GAMMA], s_r)
        for i in range(r_sz.shape[0]):
            r_sz[i] = zone_radius(r_v[i], s_r[i], s_s[i], par[P_XI])
        age = data_age(t, stamp)
        s_h = human_separation(v_used, plan[E_BRAKE_AT] - t, plan[E_TS], age, noise_margin, int(par[P_SPEED_MODEL]))
        for j in range(hrc.shape[0]):
            off_b[j] = hrc[j] + s_h
        nq = qc.shape[0]
        point_kinematics_batch_into(chain, points, qc.reshape(1, nq), zero.reshape(1, nq), pos, vel, SINCOS_LIBRARY,
                                    dkin)
        margin, k, j, dist = _closest(pos[0], ssl_index, hac, hbc, r_sz, off_b, _PAR2, _FLOOR)
        out[MARGIN], out[K], out[J], out[DIST], out[S_H], out[AGE] = margin, k, j, dist, s_h, age
        out[V], out[NOISE_MARGIN] = v_used, noise_margin
        return margin

    # (Not marked for Numba's inlining: its inline pass fails on a call to it from the cycles'
    # functions, "Calling a closure with *args is unsupported"; LLVM may still inline it.)
    @njit(cache=True, _nrt=False)
    def _speed_and_check(par, plan, s_s, t, g, stamp, last_stamp, speed, noise, peak, peak_t, v_used, noise_margin,
                         buf_t, buf_p, sums, xref, st, w_table, chain, points, ssl_index, r_v, qc, hac, hbc, hrc, pos,
                         vel, zero, dkin, off_b, out, r_sz, s_r):
        """:func:`_speed`, then, if the person is within the monitored maximum, :func:`_separation`
        with the speed it chose: (within, margin)."""
        ok, v_used, noise_margin = _speed(par, stamp, last_stamp, speed, noise, peak, peak_t, v_used, noise_margin,
                                          buf_t, buf_p, sums, xref, st, hac, hbc, out)
        if not ok:
            return False, math.nan
        return True, _separation(par, plan, s_s, t, g, stamp, v_used, noise_margin, w_table, chain, points,
                                 ssl_index, r_v, qc, hac, hbc, hrc, pos, vel, zero, dkin, off_b, out, r_sz, s_r)

    @njit(cache=True, _nrt=False, inline="always")
    def _tracking_ok(par, qc, cq):
        """The tracking monitor (``TrackingMonitor.check``) on the measured ``qc`` and the command ``cq``."""
        if par[P_TRACKING] != 0.0:
            worst, _ = max_abs_diff(qc, cq)
            return worst <= par[P_TRACKING_LIMIT]
        return True

    @njit(cache=True, _nrt=False)
    def ordinary_cycle(par, plan, s_s, t, q, qd, has_qd, ha, hb, hr, stamp, last_stamp, speed, noise, peak, peak_t,
                       v_used, noise_margin, buf_t, buf_p, sums, xref, st, w_table, waypoints, delta, chain, points,
                       ssl_index, r_v, qc, qdc, hac, hbc, hrc, pos, vel, zero, dkin, off_b, out, cq, cqd, cqdd, r_sz,
                       s_r):
        """The supervisor's cycle at ``t`` while moving or resuming, if it is ordinary.

        ``par`` holds the constants, ``plan`` the law and the planned stop of this cycle's braking
        instant (``P_*``, ``L_*``, ``E_*``), ``s_s`` its stopping distances. ``q`` (``qd`` when
        ``has_qd``) is the measured state, ``ha``, ``hb``, ``hr`` and ``stamp`` the person's data,
        then the person's speed state: the window's last stamp, speed and noise, the peak speed and
        its time, and the speed and noise margin S_h uses (read without the speed window), and the
        window's arrays (``HumanSpeedMonitor``'s). Then the path's and the robot's tables and the
        work arrays (``qc`` .. ``off_b``: the inputs' contiguous copies, the kinematics' and the
        test's).

        Writes ``out``: ``STATUS`` (:data:`ORDINARY` or why not, :data:`WHY`) and the check's and
        the speed window's figures; for an ordinary cycle and one that finds danger, the command
        (q, qd, qdd) into ``cq``, ``cqd``, ``cqdd`` and r_SZ and S_r into ``r_sz`` and ``s_r``.
        With ``out[OBSERVED]`` the speed window took the sample (``out[EVENT]``, ``SPEED``,
        ``NOISE``, ``PEAK``, ``PEAK_T``, ...: what the monitor and the person record), whatever
        the status.
        """
        eps = par[P_EPS]
        status = _inputs(par, t, q, qd, has_qd, ha, hb, hr, stamp, qc, qdc, hac, hbc, hrc, out)
        if status != ORDINARY:
            out[STATUS] = status
            return
        # Supervisor._update: the transition at the top of a resuming cycle (to moving at the end of
        # the blend: the state alone changes), the end of the path.
        out[STATE_AFTER] = top_of_cycle(int(plan[L_STATE]), t, math.inf, math.inf, plan[L_RESUME_END], eps)
        g, gd, gdd = _law_state(plan, t)
        out[G], out[GD], out[GDD] = g, gd, gdd
        if path_done(g) or not g == g:  # (NaN: the Python cycle decides)
            out[STATUS] = END_OF_PATH
            return
        ok, margin = _speed_and_check(par, plan, s_s, t, g, stamp, last_stamp, speed, noise, peak, peak_t, v_used,
                                      noise_margin, buf_t, buf_p, sums, xref, st, w_table, chain, points, ssl_index,
                                      r_v, qc, hac, hbc, hrc, pos, vel, zero, dkin, off_b, out, r_sz, s_r)
        if not ok:
            out[STATUS] = TOO_FAST
            return
        # Supervisor._command and the tracking monitor: the command is the law's whether or not the
        # check fails (a decision commits to a stop that begins braking at t* > t).
        _reference_into(waypoints, delta, g, gd, gdd, cq, cqd, cqdd)
        if not _tracking_ok(par, qc, cq):
            out[STATUS] = TRACKING
        elif is_danger(margin) or not margin == margin:
            out[STATUS] = DANGER
        else:
            out[STATUS] = ORDINARY

    @njit(cache=True, _nrt=False)
    def braking_cycle(par, plan, brake, poly, t, q, qd, has_qd, ha, hb, hr, stamp, last_stamp, speed, noise, peak,
                      peak_t, buf_t, buf_p, sums, xref, st, waypoints, delta, qc, qdc, hac, hbc, hrc, out, cq, cqd,
                      cqdd):
        """The supervisor's cycle at ``t`` while it reacts or brakes, if it is ordinary: no check
        (the robot is committed to its stop), the data checks and the person's speed window as
        in :func:`ordinary_cycle`, the command and the tracking monitor.

        ``brake`` (``B_*``) holds the state's code, the stop's phase boundaries and the stop
        being executed: while reacting the command is the law's (``plan``, as in
        :func:`ordinary_cycle`); while stopping, the path-consistent stop's cubic law on the path
        (:func:`~safestop.timing.laws.cubic_state`, then the path reference), the time-optimal
        stop's steps ``poly`` (:func:`~safestop.stops.time_optimal.time_optimal_state`, then the
        path reference) or the quintic stop's polynomials ``poly`` (``QuinticStop.state_at``), at
        ``t`` minus the stop's shift.
        ``out[STATE_AFTER]`` is the state after the transition at the top of the cycle
        (:func:`~safestop.supervisor.cycle.top_of_cycle`); the cycle at which the robot comes to
        rest is not ordinary (the Python cycle enters the rest). ``out[G]`` is the command's
        path parameter (NaN off the path's parametrisation: the quintic stop)."""
        eps = par[P_EPS]
        status = _inputs(par, t, q, qd, has_qd, ha, hb, hr, stamp, qc, qdc, hac, hbc, hrc, out)
        if status != ORDINARY:
            out[STATUS] = status
            return
        # Supervisor._update: the transitions at the top of the cycle (reacting to stopping: the
        # state alone changes, and the supervisor prepares the rest as it does while stopping).
        state = top_of_cycle(int(brake[B_STATE]), t, brake[B_START], brake[B_END], math.inf, eps)
        if state == STOPPED_CODE:
            out[STATUS] = AT_REST
            return
        out[STATE_AFTER] = state
        if not _speed(par, stamp, last_stamp, speed, noise, peak, peak_t, 0.0, 0.0, buf_t, buf_p, sums, xref, st, hac,
                      hbc, out)[0]:
            out[STATUS] = TOO_FAST
            return
        # Supervisor._command.
        kind = brake[B_KIND]
        if state == REACTING_CODE:
            g, gd, gdd = _law_state(plan, t)
            _reference_into(waypoints, delta, g, gd, gdd, cq, cqd, cqdd)
        elif kind == STOP_CUBIC:
            g, gd, gdd = cubic_state(brake[B_T0], brake[B_G0], brake[B_GD0], brake[B_GDD0], brake[B_TS], brake[B_K],
                                     t - brake[B_SHIFT])
            _reference_into(waypoints, delta, g, gd, gdd, cq, cqd, cqdd)
        elif kind == STOP_TIME_OPTIMAL:
            g, gd, gdd = time_optimal_state(poly, brake[B_T0], brake[B_TS], t - brake[B_SHIFT])
            _reference_into(waypoints, delta, g, gd, gdd, cq, cqd, cqdd)
        else:
            tau = min(max(t - brake[B_SHIFT] - brake[B_T0], 0.0), brake[B_TS])
            horner_into(poly, tau, cq, cqd, cqdd)
            g = math.nan
        out[G] = g
        out[STATUS] = ORDINARY if _tracking_ok(par, qc, cq) else TRACKING


    @njit(cache=True, _nrt=False, inline="always")
    def _still(rest, prev_q, qc, qdc, has_qd, t, zero):
        """The rest monitor (``Supervisor._joint_speed`` and ``RestMonitor.check``): whether the
        joint speed (measured, else the difference of successive measured q, formed in ``qdc``)
        is within the limit. A speed that cannot be formed (no earlier q, the time not after it)
        passes; a difference too large to divide, as the Python cycle finds it, does not."""
        if not has_qd:
            t_prev = rest[R_PREV_T]
            if rest[R_HAS_PREV] == 0.0 or not t > t_prev:
                return True
            dt = t - t_prev
            big = 0.0
            for i in range(qc.shape[0]):
                big = max(big, abs(qc[i] - prev_q[i]))
            if not big < 1e300 * min(dt, 1.0):
                return False
            for i in range(qc.shape[0]):
                qdc[i] = (qc[i] - prev_q[i]) / dt
        worst, _ = max_abs_diff(qdc, zero)  # (RestMonitor.check's test, against zeros)
        return worst <= rest[R_LIMIT]

    @njit(cache=True, _nrt=False)
    def rest_cycle(par, plan, s_s, rest, rest_q, prev_q, t, q, qd, has_qd, ha, hb, hr, stamp, last_stamp, speed,
                   noise, peak, peak_t, v_used, noise_margin, buf_t, buf_p, sums, xref, st, w_table, waypoints, delta,
                   chain, points, ssl_index, r_v, qc, qdc, hac, hbc, hrc, pos, vel, zero, dkin, off_b, out, cq, cqd,
                   cqdd, r_sz, s_r):
        """The supervisor's cycle at ``t`` at rest (``stopped``, nothing latched), if it is ordinary:
        the input checks, the rest monitor (``rest``, the last measured configuration ``prev_q``),
        the person's speed window, the check of the resume law that would start at t (``plan``: the
        law, and the stop of its first braking instant) as in :func:`ordinary_cycle`, and the
        command that holds the rest configuration ``rest_q``, with the tracking monitor. Danger is
        not a decision at rest: the margin is in ``out[MARGIN]``, and the supervisor decides
        whether the way is clear (and resumes after the dwell, in Python)."""
        status = _inputs(par, t, q, qd, has_qd, ha, hb, hr, stamp, qc, qdc, hac, hbc, hrc, out)
        if status != ORDINARY:
            out[STATUS] = status
            return
        if rest[R_ON] != 0.0 and not _still(rest, prev_q, qc, qdc, has_qd, t, zero):
            out[STATUS] = REST_FAULT
            return
        g, gd, gdd = _law_state(plan, t)  # (the resume law's start: the rest point)
        out[G], out[GD], out[GDD] = g, gd, gdd
        if not _speed_and_check(par, plan, s_s, t, g, stamp, last_stamp, speed, noise, peak, peak_t, v_used,
                                noise_margin, buf_t, buf_p, sums, xref, st, w_table, chain, points, ssl_index, r_v, qc,
                                hac, hbc, hrc, pos, vel, zero, dkin, off_b, out, r_sz, s_r)[0]:
            out[STATUS] = TOO_FAST
            return
        # Supervisor._command at rest, and the tracking monitor.
        for i in range(cq.shape[0]):
            cq[i] = rest_q[i]
            cqd[i] = 0.0
            cqdd[i] = 0.0
        out[STATUS] = ORDINARY if _tracking_ok(par, qc, cq) else TRACKING


__all__ = ["SUPPORTED", "WHY", "braking_cycle", "ordinary_cycle", "refusal", "rest_cycle"]


class FastCycle:
    """What :func:`ordinary_cycle`, :func:`braking_cycle` and :func:`rest_cycle` need of one
    supervisor, prebuilt: the constants, the tables, the work arrays and the compiled entry
    points for their types.

    The dispatcher of a compiled function types every argument at every call (tens of
    microseconds for some forty arguments); the entry point of the overload does not. The
    law's and the planned stop's figures are written when the law or the stop changes
    (:meth:`set_law`, :meth:`set_entry`), the work arrays of the person's SSLs when their number
    changes (:meth:`arguments`).

    Parameters
    ----------
    sup
        The supervisor (one that :func:`refusal` accepts).
    """

    def __init__(self, sup) -> None:
        from safestop.robot.kernels import point_kinematics_workspace

        s, sep, robot = sup.settings, sup.settings.separation, sup.robot
        nq, n_ssl = robot.nq, robot.n_ssl
        self.nq, self.n_ssl = nq, n_ssl
        #: The shapes of the command's three arrays and of r_SZ with S_r, allocated as one each.
        self.q3, self.ssl2 = (3, nq), (2, n_ssl)
        mon = sup._solo.monitor
        par = np.zeros(N_PAR)
        par[P_EPS] = sup._eps
        par[P_MAX_AGE] = s.max_data_age
        par[P_XI] = sep.xi
        par[P_V_H] = sep.human_speed
        par[P_SPEED_MODEL] = sep.speed_model_code
        par[P_MONITOR] = mon is not None
        if mon is not None:
            par[P_V_MAX] = s.human_speed_max
            par[P_GATE], par[P_MAX_OUT], par[P_WINDOW] = mon.gate, float(mon.max_outliers), mon.window
            par[P_MIN_SAMPLES], par[P_MIN_SPAN] = float(mon.min_samples), mon.min_span
        par[P_NOISE_FACTOR] = s.human_noise_factor
        par[P_MEMORY] = s.human_speed_memory
        par[P_TRACKING] = s.tracking_limit is not None
        par[P_TRACKING_LIMIT] = s.tracking_limit if s.tracking_limit is not None else math.inf
        par[P_H] = float(sup.pd.h)
        self.par = par
        self.plan = np.full(N_PLAN, math.nan)
        self.s_s = np.zeros(n_ssl)
        #: The watchdog's limit [s] and the time tolerance, as the Python cycle's time check uses them.
        self.late_limit = sup.late_call_limit + sup._eps
        chain, path = sup.chain, sup.path
        self.tables = (np.ascontiguousarray(sup.pd.W, dtype=float), np.ascontiguousarray(path.waypoints, dtype=float),
                       np.ascontiguousarray(path.delta, dtype=float), chain._table, chain._points,
                       np.ascontiguousarray(robot.ssl_point_index, dtype=np.int64),
                       np.ascontiguousarray(robot.ssl_radii, dtype=float))
        n_pts = chain._points.shape[0]
        self._robot_work = (np.empty(nq), np.empty(nq))
        self._kin_work = (np.empty((1, n_pts, 3)), np.empty((1, n_pts, 3)), np.zeros(nq),
                          point_kinematics_workspace(chain._table.shape[0]))
        self.out = np.zeros(N_OUT)
        self._no_window = (np.zeros(3), np.zeros((3, 2, 3)), np.zeros((3, 3, 3)), np.zeros((2, 3)), np.zeros(5))
        #: The law, state and schedule that ``plan`` holds (None: none yet).
        self.law = self.state = self.schedule = None
        self.state_code = -1
        #: The law's start [s], and the planned stop (``ScheduledStop``) that ``plan`` holds.
        self.start = math.nan
        self.entry = None
        #: The stop :func:`braking_cycle` executes (``brake``, and ``poly`` for a quintic stop), and
        #: the state it was written for (None: none yet).
        self.brake = np.full(N_BRAKE, math.nan)
        self._no_poly = np.zeros((6, nq))
        self.poly = self._no_poly
        self.brake_stop = self.brake_state = None
        #: The rest monitor for :func:`rest_cycle` (``R_*``: the time of the last q written per cycle).
        self.rest = np.zeros(N_REST)
        if sup._rest is not None:
            self.rest[R_ON], self.rest[R_LIMIT] = 1.0, sup._rest.limit
        #: The resume schedule whose first stops are all planned (the rest cycle's precondition),
        #: and the check at rest: the resume law and its first planned stop (``rest_at``), in their
        #: own ``rest_plan`` and ``rest_s_s`` (set while the robot brakes, ``rest_figures`` their
        #: diagnostics), so that the cycle that comes to rest finds them written.
        self.rest_schedule = self.rest_at = None
        self.rest_plan = np.full(N_PLAN, math.nan)
        self.rest_s_s = np.zeros(n_ssl)
        self.rest_figures = (False, "")
        self._path = sup.path
        self._m = -1
        self._window = None
        self._entry_point = self.brake_entry = self.rest_entry = None
        # The entry point, compiled (or loaded from the kernel cache) at set-up, not in a cycle:
        # its types do not depend on the number of SSLs or on the window's arrays.
        self.arguments(1, None)
        self._m = -1
        #: Cycles run compiled (of them, reacting or stopping: ``n_brake_cycles``; at rest:
        #: ``n_rest_cycles``; the decisions to stop and the resumes, made after the call without the
        #: Python cycle: ``n_decisions``, ``n_resumes``), and the cycles that went to Python after a
        #: call, by :data:`WHY` (one that came to rest, then went to Python from its call at rest,
        #: counts under both reasons).
        self.n_cycles = self.n_brake_cycles = self.n_rest_cycles = self.n_decisions = self.n_resumes = 0
        self.n_python = [0] * len(WHY)
        #: Checks of calls that went to Python (danger, tracking) that the Python cycle took as made.
        self.n_checks_taken = 0

    def set_law(self, law, state, state_code: int, start: float, schedule) -> None:
        """The law that runs (a ``NominalLaw`` or a ``ResumeLaw``), the state and its code, the
        law's start and its schedule."""
        if type(law) is NominalLaw:
            _write_law(self.plan, LAW_NOMINAL, law.t0, law.gamma0, law.rate, 0.0, state_code, math.inf)
        else:
            # (the resume's end as Supervisor._update computes it)
            _write_law(self.plan, LAW_RESUME, law.t_start, law.gamma0, law.rate, law.blend, state_code,
                       law.t_start + law.blend if state_code == 4 else math.inf)
        self.law, self.state, self.start, self.schedule = law, state, start, schedule
        self.state_code = state_code
        self.entry = None

    def set_entry(self, entry) -> None:
        """The planned stop of this cycle's braking instant (a ``ScheduledStop`` of the schedule)."""
        #: The entry's figures in the diagnostics (flagged, the fallback's kind).
        self.figures = _write_entry(self.plan, self.s_s, self.start, entry)
        self.entry = entry  # (its stop is read only if a check is: most are never executed)

    def set_brake(self, stop, state, state_code: int) -> bool:
        """The stop being executed and the state (reacting or stopping) for :func:`braking_cycle`;
        False for a stop it does not execute (the Python cycle then runs): only the
        path-consistent and the time-optimal stops on the supervisor's path and the quintic
        stop, shifted or not."""
        # (The classes are imported with the module: an import in a cycle costs it 5-20 us each.)
        planned, shift = (stop.planned, stop.shift) if type(stop) is ShiftedStop else (stop, 0.0)
        b = self.brake
        if type(planned) is PathConsistentStop and type(planned.law) is CubicStopLaw and planned.pd.path is self._path:
            law = planned.law
            b[B_KIND], b[B_T0], b[B_G0], b[B_GD0], b[B_GDD0], b[B_TS], b[B_K] = (
                STOP_CUBIC, law.t_start, law.gamma0, law.gamma_dot0, law.gamma_ddot0, law.t_s, law.k)
            poly = self._no_poly
        elif type(planned) is QuinticStop:
            poly = planned.polynomial
            if poly.shape != self._no_poly.shape or poly.dtype != np.float64 or not poly.flags.c_contiguous:
                return False
            b[B_KIND], b[B_T0], b[B_TS] = STOP_QUINTIC, planned.t_start, planned.t_s
        elif type(planned) is TimeOptimalStop and planned.pd.path is self._path:
            poly = planned.steps  # (the kernel's stop argument: the quintic's polynomials, or these)
            b[B_KIND], b[B_T0], b[B_TS] = STOP_TIME_OPTIMAL, planned.t_start, planned.t_s
        else:
            return False
        b[B_STATE], b[B_SHIFT], b[B_START], b[B_END] = state_code, shift, stop.t_start, stop.t_end
        self.brake_stop, self.brake_state, self.poly = stop, state, poly
        return True

    def takes(self, m: int, mon) -> bool:
        """Whether the calls take ``m`` human SSLs and the speed window ``mon`` (None: none), their
        arguments built again (:meth:`arguments`) if either changed. The window's arrays change
        only with its ``_buf_p``, which is tested by identity: most cycles make two comparisons.
        A window without the arrays of ``m`` SSLs (before its first sample, or after the person's
        SSLs changed in number) gets them here, emptied (``HumanSpeedMonitor.size_for``), as
        its ``update`` would before the sample the call then takes: so the first call of a run
        is compiled too. The caller makes the call right after."""
        if m == self._m and (mon is None or mon._buf_p is self._window[1]):
            return True
        if m == 0:
            return False
        if mon is not None:
            mon.size_for(m)
        self.arguments(m, mon)
        return True

    def arguments(self, m: int, mon) -> tuple:
        """The arguments after the person's data and the entry point, for ``m`` human SSLs and
        the speed window ``mon`` (None: none), built again if either changed (the supervisor
        asks through :meth:`takes`). Those of :func:`braking_cycle` are ``brake_middle`` and
        ``brake_entry``, built with them, and :func:`rest_cycle` takes the ordinary cycle's."""
        window = (mon._buf_t, mon._buf_p, mon._sums, mon._xref, mon._st) if mon is not None else self._no_window
        if m != self._m or self._window is None or any(x is not y for x, y in zip(window, self._window)):
            self._m, self._window = m, window
            hum = (np.empty((m, 3)), np.empty((m, 3)), np.empty(m))
            self._middle = (*window, *self.tables, *self._robot_work, *hum, *self._kin_work, np.empty(m), self.out)
            self.brake_middle = (*window, self.tables[1], self.tables[2], *self._robot_work, *hum, self.out)
            self._entry_point = self._entry_point or self._compile()
            self.brake_entry = self.brake_entry or self._compile_brake()
            self.rest_entry = self.rest_entry or self._compile_rest()
        return self._middle, self._entry_point

    def _compile(self):
        """The entry point of :func:`ordinary_cycle` for the types of its arguments."""
        f8, boolean, any1, any2, of = _argument_types()
        head = (of(self.par), of(self.plan), of(self.s_s), f8, any1, any1, boolean, any2, any2, any1, *(f8,) * 8)
        return _overload(ordinary_cycle, head, self._middle, 5)

    def set_rest(self, law0, schedule, entry) -> None:
        """The check at rest for :func:`rest_cycle`: the resume law from the rest point (started
        at 0, ``law0``; each cycle starts it at t, ``rest_plan[L_T0]``), its schedule, whose first
        stops are all planned, and the entry of its first braking instant (each cycle writes its
        braking instant, ``rest_plan[E_BRAKE_AT]``)."""
        _write_law(self.rest_plan, LAW_RESUME, law0.t_start, law0.gamma0, law0.rate, law0.blend, STOPPED_STATE,
                   math.inf)
        self.rest_figures = _write_entry(self.rest_plan, self.rest_s_s, 0.0, entry)
        self.rest_schedule, self.rest_at = schedule, entry

    def _compile_rest(self):
        """The entry point of :func:`rest_cycle` for the types of its arguments."""
        f8, boolean, any1, any2, of = _argument_types()
        head = (of(self.par), of(self.plan), of(self.s_s), of(self.rest), any1, any1, f8, any1, any1, boolean, any2,
                any2, any1, *(f8,) * 8)
        return _overload(rest_cycle, head, self._middle, 5)

    def _compile_brake(self):
        """The entry point of :func:`braking_cycle` for the types of its arguments."""
        f8, boolean, any1, any2, of = _argument_types()
        head = (of(self.par), of(self.plan), of(self.brake), of(self.poly), f8, any1, any1, boolean, any2, any2, any1,
                *(f8,) * 6)
        return _overload(braking_cycle, head, self.brake_middle, 3)


def _write_law(pl: np.ndarray, kind: float, t0: float, g0: float, rate: float, blend: float, state_code: int,
               resume_end: float) -> None:
    """A timing law into a plan (``L_*``)."""
    pl[L_KIND], pl[L_T0], pl[L_G0], pl[L_RATE], pl[L_BLEND] = kind, t0, g0, rate, blend
    pl[L_STATE], pl[L_RESUME_END] = state_code, resume_end


def _write_entry(pl: np.ndarray, s_s: np.ndarray, start: float, entry) -> tuple[bool, str]:
    """A planned stop (``ScheduledStop``) of a law started at ``start`` into a plan (``E_*``) and
    its stopping distances; returns its figures in the diagnostics (flagged, the fallback's kind)."""
    pl[E_GAMMA] = entry.gamma
    pl[E_TS] = entry.plan.t_s
    pl[E_BRAKE_AT] = start + entry.brake_time  # (as Supervisor._scheduled_check adds them)
    s_s[:] = entry.stopping_distance
    p = entry.plan
    return p.flagged and True, p.fallback.kind if p.fallback is not None else ""


def _argument_types() -> tuple:
    """Numba's types of the cycles' arguments: float64, boolean, float64 arrays of 1 and 2
    dimensions in any layout (the caller's), and ``numba.typeof``."""
    import numba
    from numba import types

    f8 = types.float64
    return f8, types.boolean, types.Array(f8, 1, "A"), types.Array(f8, 2, "A"), numba.typeof


def _overload(kernel, head: tuple, middle: tuple, n_out: int):
    """The entry point of ``kernel``'s overload for the argument types ``head``, those of the
    prebuilt arrays ``middle`` and ``n_out`` output vectors (compiled, or loaded from Numba's
    cache, once per process): the dispatcher would type every argument at every call."""
    import numba

    sig = (*head, *(numba.typeof(x) for x in middle), *(numba.typeof(np.empty(1)),) * n_out)
    if sig not in kernel.overloads:
        kernel.compile(sig)
    return kernel.get_overload(sig)

__all__ += ["FastCycle"]
