"""Compiled sampling of quintic stops (optional, needs Numba): the states at the checked
instants of several candidate stop times in one call. Reference: :meth:`QuinticStop.joint_state`."""

from __future__ import annotations

import math

import numpy as np

from safestop.numba_support import FALSE as _FULL
from safestop.numba_support import ONE, ZERO, optional_njit
from safestop.numba_support import TRUE as _EARLY

sample_states = None
first_feasible = None
violation = None
stopping_distance = None
horner = None
horner_many = None

njit = optional_njit()

if njit is not None:

    @njit(cache=True, inline="always")
    def _horner_at(poly, m, tau):
        """(q, qd, qdd) of joint ``m`` at tau: the same operations in the same order as
        :meth:`QuinticStop._horner` on NumPy arrays, so the same values bit for bit (the tests
        check it)."""
        c0, c1, c2, c3, c4, c5 = poly[0, m], poly[1, m], poly[2, m], poly[3, m], poly[4, m], poly[5, m]
        return (c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5)))),
                c1 + tau * (2.0 * c2 + tau * (3.0 * c3 + tau * (4.0 * c4 + tau * 5.0 * c5))),
                2.0 * c2 + tau * (6.0 * c3 + tau * (12.0 * c4 + tau * 20.0 * c5)))

    @njit(cache=True)
    def horner_many(poly, taus):  # noqa: F811
        """:func:`horner` at every entry of ``taus`` (T,): (q, qd, qdd), each (T, nq)."""
        nq = poly.shape[1]
        n = taus.shape[0]
        q = np.empty((n, nq))
        qd = np.empty((n, nq))
        qdd = np.empty((n, nq))
        for k in range(n):
            for m in range(nq):
                q[k, m], qd[k, m], qdd[k, m] = _horner_at(poly, m, taus[k])
        return q, qd, qdd

    @njit(cache=True, _nrt=False)
    def horner_into(poly, tau, q, qd, qdd):
        """:func:`horner` written into the (nq,) arrays ``q``, ``qd``, ``qdd`` (no allocation:
        the compiled cycle's stopping command)."""
        for m in range(poly.shape[1]):
            q[m], qd[m], qdd[m] = _horner_at(poly, m, tau)

    @njit(cache=True)
    def horner(poly, tau):  # noqa: F811
        """(q, qd, qdd) at tau of the polynomials with coefficients ``poly`` (6, nq), lowest first."""
        nq = poly.shape[1]
        q, qd, qdd = np.empty(nq), np.empty(nq), np.empty(nq)
        horner_into(poly, tau, q, qd, qdd)
        return q, qd, qdd

    from safestop.robot.kernels import (
        _U0,
        FRICTION_GIVEN_SIGN,
        RNEA_CHUNK,
        SINCOS_LIBRARY,
        SINCOS_VECTOR,
        point_kinematics_batch_into,
        point_kinematics_workspace,
        rnea_batch_into,
        rnea_workspace,
    )
    from safestop.robot.regressor import box_bound_after_rnea, box_bound_into

    @njit(cache=True, _nrt=False)
    def _torques(table, gravity, bq, bqd, bqdd, bs, out, work, nb, trig, bx):
        """The joint torques of the first ``nb`` rows of the block into ``out``: the model's (the
        RNEA), or with a box ``bx`` (``RegressorBox.compiled``) their largest magnitude over its
        models (``robot.regressor.box_bound_after_rnea``, which reuses the RNEA's recursion for a
        block of one chunk; the blocks of the search are). ``bx`` None is pruned when compiling:
        the nominal test is the RNEA alone."""
        rnea_batch_into(table, gravity, bq, bqd, bqdd, bs, FRICTION_GIVEN_SIGN, out, work, nb, trig)
        if bx is not None:
            if nb <= RNEA_CHUNK:
                box_bound_after_rnea(bx, work, bqd, bs, nb, out)
            else:
                box_bound_into(bx, bq, bqd, bqdd, bs, nb, out)

    # Instants per batched RNEA after the probe. Each call costs about as much as one state
    # beyond its states, so a feasible test (every instant) wants few calls, an infeasible one
    # (which returns at its first violated block) small blocks; 10 was the fastest of 5-19 on
    # the study's captured searches (``benchmarks/bench_quintic_search.py``), and the block
    # size changes no result: a test's value is a max, its sign exact.
    _BLOCK = np.int64(10)

    #: ``screen`` argument of the tests and the search: the screened test (the default of the
    #: package) or every instant with the C library's sine and cosine (the reference).
    SCREENED, UNSCREENED = _EARLY, _FULL

    # A screened ratio r~ (the RNEA with trig.sincos, within 1 ulp of the C library's) differs
    # from the exact one r by at most this times (1 + r~). The observed bound is some 1e-15
    # (tests/test_stops.py measures it on random stops); six orders of magnitude of margin.
    _SCREEN_TOL = 1e-9

    # Without reference counting (Numba's ``_nrt`` compiler option, see kernels._jit):
    # these allocate nothing, and the increments and decrements of their array arguments at
    # every call, for every instant of every test, were about 5 % of approach (2)'s cycle.
    @njit(cache=True, _nrt=False)
    def _coefficients(v0, a0, T, c3, c4, c5):
        """(c3, c4, c5) of the return-to-start quintic of duration T, written into the arrays."""
        for m in range(v0.shape[0]):
            c3[m] = -6.0 * v0[m] / T**2 - 1.5 * a0[m] / T
            c4[m] = 8.0 * v0[m] / T**3 + 1.5 * a0[m] / T**2
            c5[m] = -3.0 * v0[m] / T**4 - 0.5 * a0[m] / T**3

    @njit(cache=True, _nrt=False, inline="always")
    def _instant(q0, v0, a0, T, c3, c4, c5, u, j, k, bq, bqd, bqdd, bs):
        """Write the state of the stop at instant ``u[j] T`` into row ``k`` of the block."""
        nq = q0.shape[0]
        tau = u[j] * T
        for m in range(nq):
            bq[k, m] = q0[m] + tau * (v0[m] + tau * (a0[m] / 2 + tau * (c3[m] + tau * (c4[m] + tau * c5[m]))))
            v = v0[m] + tau * (a0[m] + tau * (3 * c3[m] + tau * (4 * c4[m] + tau * 5 * c5[m])))
            bqd[k, m] = v
            bqdd[k, m] = a0[m] + tau * (6 * c3[m] + tau * (12 * c4[m] + tau * 20 * c5[m]))
            if j == u.shape[0] - 1:
                # Sign of the motion just before rest: first non-zero derivative.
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
            bs[k, m] = sg

    @njit(cache=True)
    def _sample(q0, v0, a0, ts, u, q, qd, qdd, sign):
        n_inst = u.shape[0]
        nq = q0.shape[0]
        c3 = np.empty(nq)
        c4 = np.empty(nq)
        c5 = np.empty(nq)
        for b in range(ts.shape[0]):
            _coefficients(v0, a0, ts[b], c3, c4, c5)
            for j in range(n_inst):
                _instant(q0, v0, a0, ts[b], c3, c4, c5, u, j, b * n_inst + j, q, qd, qdd, sign)

    @njit(cache=True, _nrt=False)
    def _finite_state(q0, v0, a0):
        """Whether every entry of the stop's start (q0, v0, a0) is finite."""
        for m in range(q0.shape[0]):
            if not (math.isfinite(q0[m]) and math.isfinite(v0[m]) and math.isfinite(a0[m])):
                return False
        return True

    @njit(cache=True, _nrt=False, inline="always")
    def _block_worst(out, nb, tau_max, worst, early, probe, at):
        """max(worst, the torque ratios |tau| / tau_max of the first ``nb`` rows of ``out``); with
        ``early``, ``probe[0]`` is set to the instant ``probe[at + k]`` of a row k found violating.
        Per joint the largest |tau| over the rows, then one division: the same max bit for bit
        (a correctly rounded division by a positive number is monotonic; NaN skipped alike)."""
        for m in range(out.shape[1]):
            amx = -1.0
            kk = ZERO
            for k in range(nb):
                a = abs(out[k, m])
                if a > amx:
                    amx = a
                    kk = k
            if amx >= 0.0:
                r = amx / tau_max[m]
                if r > worst:
                    worst = r
                    if early and r > 1.0:
                        probe[0] = probe[at + kk]
        return worst

    @njit(cache=True, _nrt=False)
    def _exact_ratios(table, gravity, q0, v0, a0, tau_max, u, T, c3, c4, c5, bq, bqd, bqdd, bs, out, probe, work,
                      nc, early, worst, bx=None):
        """max(worst, the exact torque ratios of the ``nc`` instants listed at ``probe[1 + block:]``)
        (the C library's sine and cosine), in blocks of the block arrays' size; with ``early``,
        ``probe[0]`` is set to an instant found violating. The screened test's last step."""
        block = bq.shape[0]
        c0 = ZERO
        while c0 < nc:
            nb = min(block, nc - c0)
            for k in range(nb):
                _instant(q0, v0, a0, T, c3, c4, c5, u, probe[1 + block + c0 + k], k, bq, bqd, bqdd, bs)
            _torques(table, gravity, bq, bqd, bqdd, bs, out, work, nb, SINCOS_LIBRARY, bx)
            worst = _block_worst(out, nb, tau_max, worst, early, probe, 1 + block + c0)
            c0 += nb
        return worst

    @njit(cache=True, _nrt=False)
    def _violation_probed(table, gravity, q0, v0, a0, tau_max, qdd_max, u, T, early, bq, bqd, bqdd, bs, out,
                          probe, work, c3, c4, c5, worst0, screen, bx=None):
        """max ratio - 1 of the quintic stop of duration T.

        The value is a max, so the order in which the instants are evaluated does not change
        it. Without ``early`` every instant is evaluated. With ``early`` the test returns at
        the first violated limit, with a positive number that is a lower bound of the value
        (its sign is exact): the accelerations first (a polynomial each), then the instant
        ``probe[0]`` alone (the one that violated last: a too-short stop fails at the same few
        instants of one search), then the others in blocks of ``_BLOCK`` (one batched RNEA
        each). ``probe[0]`` is set to the instant found violating; ``probe`` holds at least
        ``_BLOCK + 1`` integers; ``work`` is the RNEA's work array (``kernels.rnea_workspace``);
        ``c3``, ``c4``, ``c5`` (nq,) hold the quintic's coefficients (overwritten). ``worst0`` >= 0
        is the torque ratio of the first instant, when the caller knows it: with u[0] = 0 that
        instant is the stop's start, (q0, v0, a0), whatever T, so a search evaluates it once
        (:func:`_start_ratio`) instead of in every test; a negative ``worst0`` evaluates it here.
        Compiled without reference counting: it allocates nothing.

        With ``screen`` (:data:`SCREENED`), the blocks' RNEAs use the vectorised sine and cosine
        (``kernels.SINCOS_VECTOR``, 1.7x faster for a block), whose ratios r~ are within
        d = ``_SCREEN_TOL`` (1 + max r~) of the exact ones, and the value is still exact, bit for
        bit: a block with r~ > 1 + d violates for sure (an early test returns r~ - d - 1, a lower
        bound); an instant whose every r~ is below max(max r~ - 2 d, worst - d), with worst the
        exact max so far, cannot be the max, and the others (usually one per block) get their
        exact ratios (C library) in one batched RNEA at the end (:func:`_exact_ratios`), so that
        the max, and so the value, is the one of evaluating every instant exactly. ``probe``
        then holds at least ``3 block + 1`` integers (the candidates after the block's).

        With a parameter box ``bx`` (``RegressorBox.compiled``; None: the nominal model, and its
        branches are pruned when compiling), every torque is its largest magnitude over the box's
        models (:func:`_torques`), and the test is not screened (the screen's bound is the RNEA's).
        """
        if bx is not None:
            screen = _FULL
        nq = q0.shape[0]
        n_inst = u.shape[0]
        # The max below skips NaN ratios (a comparison with NaN is false), so a state that is
        # not finite would pass as feasible: it fails every test instead.
        if not _finite_state(q0, v0, a0):
            return math.inf
        _coefficients(v0, a0, T, c3, c4, c5)
        worst = -1.0
        for m in range(nq):
            if qdd_max[m] == math.inf:
                # |qdd| / inf is 0 (or NaN, which the max skips): the torque ratios, all >= 0,
                # decide, so a set without acceleration limits (``paper``) skips the loop.
                continue
            # max_j |acc_j| / qdd_max is max_j (|acc_j| / qdd_max) bit for bit (a correctly
            # rounded division by a positive number is monotonic), with one division, not 20.
            amx = -1.0
            for j in range(n_inst):
                tau = u[j] * T
                acc = abs(a0[m] + tau * (6 * c3[m] + tau * (12 * c4[m] + tau * 20 * c5[m])))
                if acc > amx:
                    amx = acc
            if amx >= 0.0:
                r = amx / qdd_max[m]
                if r > worst:
                    worst = r
        if early and worst > 1.0:
            return worst - 1.0
        first = ZERO
        if worst0 >= 0.0:
            first = ONE  # the start, evaluated by the caller
            if worst0 > worst:
                worst = worst0
            if early and worst > 1.0:
                return worst - 1.0
        skip = -1
        if early:
            jp = probe[0]
            _instant(q0, v0, a0, T, c3, c4, c5, u, jp, ZERO, bq, bqd, bqdd, bs)
            _torques(table, gravity, bq, bqd, bqdd, bs, out, work, ONE, SINCOS_LIBRARY, bx)
            for m in range(nq):
                r = abs(out[0, m]) / tau_max[m]
                if r > worst:
                    worst = r
            if worst > 1.0:
                return worst - 1.0
            skip = jp
        block = bq.shape[0]
        trig = SINCOS_VECTOR if screen else SINCOS_LIBRARY
        nc = ZERO  # screened candidates waiting for their exact ratios, at probe[1 + block:]
        amax = -1.0  # max screened ratio so far
        # int64 from the start: with literal 0s Numba's type inference first compiles a copy of
        # ``_instant`` for the literals, then the int64 one.
        j = first
        while j < n_inst:
            if nc > block:
                # Room for the next block's candidates (at most 2 block are kept).
                worst = _exact_ratios(table, gravity, q0, v0, a0, tau_max, u, T, c3, c4, c5, bq, bqd, bqdd, bs,
                                      out, probe, work, nc, early, worst, bx)
                nc = ZERO
                if early and worst > 1.0:
                    return worst - 1.0
            nb = ZERO
            while nb < block and j < n_inst:
                if j != skip:
                    _instant(q0, v0, a0, T, c3, c4, c5, u, j, nb, bq, bqd, bqdd, bs)
                    probe[1 + nb] = j
                    nb += 1
                j += 1
            _torques(table, gravity, bq, bqd, bqdd, bs, out, work, nb, trig, bx)
            if screen:
                # Each instant's screened ratio into out[k, 0], NaN if one of its joints' is (the
                # row's torques are not needed again: candidates are evaluated anew); by the
                # reciprocal of the limit, 2 ulp more error, far inside the screen's bound.
                for m in range(nq):
                    inv = 1.0 / tau_max[m]
                    for k in range(nb):
                        r = abs(out[k, m]) * inv
                        if m == 0:
                            out[k, 0] = r
                        elif r > out[k, 0]:
                            out[k, 0] = r
                        elif not r == r:
                            out[k, 0] = math.nan
                mb = -1.0
                kb = ZERO
                for k in range(nb):
                    if out[k, 0] > mb:
                        mb = out[k, 0]
                        kb = k
                if mb > amax:
                    amax = mb
                d = _SCREEN_TOL * (1.0 + amax)
                if early and mb > 1.0 + d:
                    probe[0] = probe[1 + kb]
                    return mb - d - 1.0
                lim = max(amax - 2.0 * d, worst - d)
                for k in range(nb):
                    # Not below: also a NaN ratio, which only the exact evaluation can skip.
                    if not out[k, 0] < lim:
                        probe[1 + block + nc] = probe[1 + k]
                        nc += 1
                continue
            worst = _block_worst(out, nb, tau_max, worst, early, probe, ONE)
            if early and worst > 1.0:
                return worst - 1.0
        if nc > 0:
            worst = _exact_ratios(table, gravity, q0, v0, a0, tau_max, u, T, c3, c4, c5, bq, bqd, bqdd, bs, out,
                                  probe, work, nc, early, worst, bx)
        return worst - 1.0

    @njit(cache=True, _nrt=False)
    def _start_ratio(table, gravity, q0, v0, a0, tau_max, u, T, bq, bqd, bqdd, bs, out, work, c3, c4, c5, bx=None):
        """The torque ratio max |tau_m| / tau_max_m of the first instant when it is the start (u[0] = 0),
        else -1. Its state is that of :func:`_instant` for any T, bit for bit (tau = 0)."""
        nq = q0.shape[0]
        if u.shape[0] < 2 or u[0] != 0.0:
            return -1.0
        if not _finite_state(q0, v0, a0):
            return -1.0  # the test rejects the state before any instant
        _coefficients(v0, a0, T, c3, c4, c5)
        for m in range(nq):
            if not (math.isfinite(c3[m]) and math.isfinite(c4[m]) and math.isfinite(c5[m])):
                return -1.0  # 0 * inf: leave the instant to each test
        _instant(q0, v0, a0, T, c3, c4, c5, u, ZERO, ZERO, bq, bqd, bqdd, bs)
        _torques(table, gravity, bq, bqd, bqdd, bs, out, work, ONE, SINCOS_LIBRARY, bx)
        worst = -1.0
        for m in range(nq):
            r = abs(out[0, m]) / tau_max[m]
            if r > worst:
                worst = r
        # A NaN ratio is skipped by the max in every test too; -1 would mean "not known".
        return max(worst, 0.0)

    @njit(cache=True, _nrt=False)
    def _violation(table, gravity, q0, v0, a0, tau_max, qdd_max, u, T, early, b, probe, work, coef, screen, bx=None):
        """:func:`_violation_probed` probing the first instant after the start, in the work arrays
        of :func:`search_workspace`."""
        probe[0] = min(1, u.shape[0] - 1)
        return _violation_probed(table, gravity, q0, v0, a0, tau_max, qdd_max, u, T, early, b[0], b[1], b[2], b[3],
                                 b[4], probe, work, coef[0], coef[1], coef[2], -1.0, screen, bx)

    @njit(cache=True)
    def distance_workspace(n, nq, n_pts):
        """The work arrays of :func:`_stopping_distance_in` for ``n`` instants, ``nq`` joints
        and ``n_pts`` points: (states (2, n, nq), coefficients (3, nq), scratch (13, n): row 0
        the instants' tau, then the integrand, rows 1-12 one robot SSL's end points and
        velocities by coordinate, positions and velocities (2, n, n_pts, 3), the point
        kinematics' work array)."""
        return (np.empty((2, n, nq)), np.empty((3, nq)), np.empty((13, n)), np.empty((2, n, n_pts, 3)),
                point_kinematics_workspace(nq))

    @njit(cache=True)
    def _stopping_distance(table, points, q0, v0, a0, T, n, idx, radius, out, capsule=False):
        """S_s of eq. (3): composite Simpson over n (odd) instants of eq. (8) along the stop (with
        ``capsule``, of the capsule bound max(|a_dot|, |b_dot|) + |omega| r_v instead)."""
        states, coef, scratch, pv, kin = distance_workspace(n, q0.shape[0], points.shape[0])
        _stopping_distance_in(table, points, q0, v0, a0, T, n, idx, radius, out, capsule, states, coef, scratch, pv,
                              kin)

    @njit(cache=True, _nrt=False, inline="always")
    def _end_speed(g, j, r, capsule):
        """max(|a_dot|, |b_dot|) of eq. (8) at instant ``j`` of one SSL (radius ``r``), from its end
        points and velocities by coordinate (``g`` rows 1-12: a, b, a_dot, b_dot); with
        ``capsule``, the capsule bound instead."""
        dx = g[4, j] - g[1, j]
        dy = g[5, j] - g[2, j]
        dz = g[6, j] - g[3, j]
        L = math.sqrt(dx * dx + dy * dy + dz * dz)
        wx = g[10, j] - g[7, j]
        wy = g[11, j] - g[8, j]
        wz = g[12, j] - g[9, j]
        if L > 1e-12:
            ux, uy, uz = dx / L, dy / L, dz / L
            dot = ux * wx + uy * wy + uz * wz
            dux = (wx - ux * dot) / L * r
            duy = (wy - uy * dot) / L * r
            duz = (wz - uz * dot) / L * r
        else:
            dux = duy = duz = 0.0
        if capsule:
            sa = math.sqrt(g[7, j] ** 2 + g[8, j] ** 2 + g[9, j] ** 2)
            sb = math.sqrt(g[10, j] ** 2 + g[11, j] ** 2 + g[12, j] ** 2)
            spin = math.sqrt(dux * dux + duy * duy + duz * duz)  # |omega_perp| r_v
            sa += spin
            sb += spin
        else:
            sa = math.sqrt((g[7, j] - dux) ** 2 + (g[8, j] - duy) ** 2 + (g[9, j] - duz) ** 2)
            sb = math.sqrt((g[10, j] + dux) ** 2 + (g[11, j] + duy) ** 2 + (g[12, j] + duz) ** 2)
        return max(sa, sb)

    @njit(cache=True, _nrt=False)
    def _stopping_distance_in(table, points, q0, v0, a0, T, n, idx, radius, out, capsule, states, coef, scratch,
                              pv, kin):
        """:func:`_stopping_distance` in the work arrays of :func:`distance_workspace`."""
        nq = q0.shape[0]
        q = states[0]
        qd = states[1]
        c3, c4, c5 = coef[0], coef[1], coef[2]
        taus = scratch[0]
        _coefficients(v0, a0, T, c3, c4, c5)
        # Each instant's tau once, not once per joint (a division each: a fifth of this loop).
        for j in range(n):
            taus[j] = T * j / (n - 1)
        for j in range(n):
            tau = taus[j]
            for m in range(nq):
                q[j, m] = q0[m] + tau * (v0[m] + tau * (a0[m] / 2 + tau * (c3[m] + tau * (c4[m] + tau * c5[m]))))
                qd[j, m] = v0[m] + tau * (a0[m] + tau * (3 * c3[m] + tau * (4 * c4[m] + tau * 5 * c5[m])))
        pos = pv[0]
        vel = pv[1]
        point_kinematics_batch_into(table, points, q, qd, pos, vel, SINCOS_LIBRARY, kin)
        h = T / (n - 1)
        un = np.uint64(n)
        f = scratch[0]  # the integrand (the taus are used)
        for k in range(idx.shape[0]):
            ia = idx[k, 0]
            ib = idx[k, 1]
            r = radius[k]
            # The SSL's ends by coordinate, each a contiguous row, and the integrand in a loop
            # of its own: LLVM vectorises it (the square roots and divisions of all instants at
            # once), which it did not over (n, n_pts, 3) rows with the sum in the same loop.
            # The same operations per instant, and the sum in the same order: the same bits.
            for j in range(n):
                for c in range(3):
                    scratch[1 + c, j] = pos[j, ia, c]
                    scratch[4 + c, j] = pos[j, ib, c]
                    scratch[7 + c, j] = vel[j, ia, c]
                    scratch[10 + c, j] = vel[j, ib, c]
            if capsule:
                for j in range(_U0, un):
                    f[j] = _end_speed(scratch, j, r, True)
            else:
                for j in range(_U0, un):
                    f[j] = _end_speed(scratch, j, r, False)
            acc = 0.0
            for j in range(n):
                w = 1.0 if (j == 0 or j == n - 1) else (4.0 if j % 2 == 1 else 2.0)
                acc += w * f[j]
            out[k] = acc * h / 3.0

    @njit(cache=True)
    def search_workspace(nq, block):
        """The work arrays of :func:`_first_feasible_in` for ``nq`` joints and blocks of
        ``block`` instants: (blocks (5, block, nq), probe order and screened candidates
        (3 block + 1,), RNEA work, coefficients (3, nq))."""
        return (np.empty((5, block, nq)), np.empty(3 * block + 1, dtype=np.int64), rnea_workspace(nq),
                np.empty((3, nq)))

    @njit(cache=True)
    def _first_feasible(table, gravity, q0, v0, a0, tau_max, qdd_max, u, grid, tol, hint, block, screen, bx=None):
        b, probe, work, coef = search_workspace(q0.shape[0], block)
        return _first_feasible_in(table, gravity, q0, v0, a0, tau_max, qdd_max, u, grid, tol, hint, b, probe, work,
                                  coef, screen, bx)

    @njit(cache=True, _nrt=False)
    def _first_feasible_in(table, gravity, q0, v0, a0, tau_max, qdd_max, u, grid, tol, hint, b, probe, work, coef,
                           screen, bx=None):
        """:func:`_first_feasible` in the work arrays of :func:`search_workspace` (its block
        size is theirs); ``screen`` and ``bx`` as in :func:`_violation_probed` (the same result with
        or without the screen)."""
        bq, bqd, bqdd, bs, out = b[0], b[1], b[2], b[3], b[4]
        probe[0] = min(1, u.shape[0] - 1)
        c3, c4, c5 = coef[0], coef[1], coef[2]
        w0 = _start_ratio(table, gravity, q0, v0, a0, tau_max, u, grid[0], bq, bqd, bqdd, bs, out, work, c3, c4, c5,
                          bx)
        evals = 0
        for idx in range(grid.shape[0]):
            evals += 1
            v = _violation_probed(table, gravity, q0, v0, a0, tau_max, qdd_max, u, grid[idx], _EARLY,
                                  bq, bqd, bqdd, bs, out, probe, work, c3, c4, c5, w0, screen, bx)
            if v <= 0.0:
                # A feasible test ran to the end, so v is the exact violation at grid[idx].
                if idx == 0:
                    return grid[0], True, evals, v
                lo = grid[idx - 1]
                # Every test is a sign test that stops at the first violated instant. The
                # infeasible side's exact violation is computed only when regula falsi needs it
                # (a wide bracket); ``scale`` keeps the Illinois halvings it would have had.
                # The tested instants, and so t_s, are those of evaluating every test in full.
                vlo = math.nan
                lo_exact = False
                scale = 1.0
                hi = grid[idx]
                vhi = v
                v_hi = v  # exact (vhi is scaled by the Illinois steps)
                # Warm start: the caller's prediction of t_s (extrapolated from the last cycles)
                # usually lies within a few tol of the new boundary. Bracket it with steps that
                # grow fourfold, inside the grid interval, before refining.
                if lo < hint < hi:
                    d = tol
                    a = hint - d
                    first_below_infeasible = False
                    while a > lo:
                        va = _violation_probed(table, gravity, q0, v0, a0, tau_max, qdd_max, u, a, _EARLY,
                                               bq, bqd, bqdd, bs, out, probe, work, c3, c4, c5, w0, screen, bx)
                        evals += 1
                        if va > 0.0:
                            lo, lo_exact, scale = a, False, 1.0
                            first_below_infeasible = d == tol
                            break
                        hi, vhi, v_hi = a, va, va
                        d *= 4.0
                        a = hint - d
                    if first_below_infeasible:
                        # hint - tol is infeasible: the boundary is above it.
                        d = tol
                        b = hint + d
                        while b < hi:
                            vb = _violation_probed(table, gravity, q0, v0, a0, tau_max, qdd_max, u, b, _EARLY,
                                                   bq, bqd, bqdd, bs, out, probe, work, c3, c4, c5, w0, screen, bx)
                            evals += 1
                            if vb <= 0.0:
                                hi, vhi, v_hi = b, vb, vb
                                break
                            lo, lo_exact, scale = b, False, 1.0
                            d *= 4.0
                            b = hint + d
                side = 0
                while hi - lo > tol:
                    w = hi - lo
                    if w > 4 * tol and not lo_exact:
                        vlo = scale * _violation_probed(table, gravity, q0, v0, a0, tau_max, qdd_max, u, lo,
                                                        _FULL, bq, bqd, bqdd, bs, out, probe, work, c3, c4, c5, w0,
                                                        screen, bx)
                        lo_exact = True
                        evals += 1
                    if w > 4 * tol and vhi != vlo:
                        t = hi - vhi * w / (vhi - vlo)
                        t = min(max(t, lo + 0.1 * w), hi - 0.1 * w)
                    else:
                        t = 0.5 * (lo + hi)
                    evals += 1
                    vt = _violation_probed(table, gravity, q0, v0, a0, tau_max, qdd_max, u, t, _EARLY,
                                           bq, bqd, bqdd, bs, out, probe, work, c3, c4, c5, w0, screen, bx)
                    if vt <= 0.0:
                        hi = t
                        vhi = vt
                        v_hi = vt
                        if side == 1:
                            if lo_exact:
                                vlo *= 0.5
                            else:
                                scale *= 0.5
                        side = 1
                    else:
                        lo, lo_exact, scale = t, False, 1.0
                        if side == -1:
                            vhi *= 0.5
                        side = -1
                return hi, True, evals, v_hi
        return grid[grid.shape[0] - 1], False, evals, math.nan

    def first_feasible(chain, q0, v0, a0, tau_max, qdd_max, u, grid, tol, hint=0.0, block=_BLOCK,  # noqa: F811
                       screen=True, box=None):
        """(t_s, found, tests, violation at t_s): the violation is exact when found, else NaN.

        ``block`` is the number of instants per batched RNEA and ``screen`` whether the tests are
        screened with the vectorised sine and cosine (:func:`_violation_probed`); both change the
        time, not the result. ``box``: a :class:`~safestop.robot.regressor.RegressorBox`, to meet
        the limits for every model of its set (None: the nominal model)."""
        if box is None:
            t, ok, n, v = _first_feasible(chain._table, chain.gravity, q0, v0, a0, tau_max, qdd_max, u, grid, tol,
                                          float(hint), int(block), SCREENED if screen else UNSCREENED)
        else:
            t, ok, n, v = _first_feasible(chain._table, chain.gravity, q0, v0, a0, tau_max, qdd_max, u, grid, tol,
                                          float(hint), int(block), UNSCREENED, box.compiled)
        return float(t), bool(ok), int(n), float(v)

    def violation(chain, q0, v0, a0, tau_max, qdd_max, u, T, screen=True, box=None):  # noqa: F811
        """The exact violation max ratio - 1 of the stop of duration T (``screen``, ``box``: as in
        :func:`first_feasible`, the same value with or without the screen)."""
        b, probe, work, coef = search_workspace(q0.shape[0], _BLOCK)
        if box is None:
            return float(_violation(chain._table, chain.gravity, q0, v0, a0, tau_max, qdd_max, u, float(T), _FULL,
                                    b, probe, work, coef, SCREENED if screen else UNSCREENED))
        return float(_violation(chain._table, chain.gravity, q0, v0, a0, tau_max, qdd_max, u, float(T), _FULL,
                                b, probe, work, coef, UNSCREENED, box.compiled))

    def stopping_distance(chain, idx, radius, q0, v0, a0, T, n, capsule=False):  # noqa: F811
        out = np.empty(idx.shape[0])
        _stopping_distance(chain._table, chain._points, q0, v0, a0, float(T), int(n), idx, radius, out,
                           bool(capsule))
        return out

    def sample_states(q0, v0, a0, ts, u):  # noqa: F811
        n = ts.shape[0] * u.shape[0]
        nq = q0.shape[0]
        q = np.empty((n, nq))
        qd = np.empty((n, nq))
        qdd = np.empty((n, nq))
        sign = np.empty((n, nq))
        _sample(q0, v0, a0, ts, u, q, qd, qdd, sign)
        return q, qd, qdd, sign
