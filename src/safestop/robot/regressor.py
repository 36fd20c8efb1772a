"""The torque regressor over a parameter box: Y pi_shift and |Y| d, batched and compiled.

tau = Y(q, qd, qdd) pi is linear in the bodies' dynamic parameters (see
:mod:`safestop.robot.uncertainty`). For a :class:`~safestop.robot.uncertainty.ParameterBox` this
module returns, for a batch of states, the torque of the box's centre offset, Y pi_offset, and the
half-width of the torque over the box, |Y| d (elementwise absolute value): over the box,

    tau_i in tau_i(pi_0) + (Y pi_offset)_i +- (|Y| d)_i,

and both ends are reached at vertices of the box (the bound is exact, not sampled). Pinocchio's
``computeJointTorqueRegressor`` is the reference (tests/test_robust.py); the kernel computes
only the columns the box needs, in the form that costs least:

column k of body b, for joint i (an ancestor of b), is J_i(o_b) . w_bk, where w_bk = (f, n) is the
wrench body b needs per unit of its parameter k, in its own frame,

    m:       f = a_o,                          n = 0
    m c_x:   f = alpha x e_x + w x (w x e_x),  n = e_x x a_o          (and y, z)
    I_xx:    f = 0,                            n = E alpha + w x (E w), E = e_x e_x^T   (and the rest)

(Newton-Euler about the frame origin o_b, a_o its acceleration with gravity as an upward
acceleration of the base), and J_i(o_b) = (z_i x (o_b - o_i), z_i) joint i's twist at o_b, in
b's frame. So a column costs 3 or 6 multiply-adds, and a body needs no transformation of its ten
wrenches up the chain.
"""

from __future__ import annotations

import math

import numpy as np

from safestop.numba_support import njit_or_plain
from safestop.robot.chain import SerialChain
from safestop.robot.kernels import (
    FRICTION_GIVEN_SIGN,
    FRICTION_OFF,
    RNEA_CHUNK,
    SINCOS_LIBRARY,
    rnea_batch_into,
    rnea_motion_base,
    rnea_workspace,
)
from safestop.robot.model import RobotModel
from safestop.robot.uncertainty import ParameterBox

# Layout of the bound's work array, as the RNEA's (``robot.kernels``): every per-state quantity
# is a row of RNEA_CHUNK doubles, state t of a chunk at + t, and the loops run over the states
# innermost, which LLVM vectorises (AVX2: four states per instruction). Each state sees the
# same IEEE operations in the same order as in a scalar loop over its own numbers (no
# fast-math, no contraction). Rows: per joint i, from i _JOINT, its world rotation (9,
# row-major), origin (3) and axis (3); then one body's frame (its rotation 9 and origin 3) and
# unit-parameter wrenches (forces of m, m c: 12; moments of m c, I: 27); then the sums Y pi_offset
# and |Y| half per joint (2 n).
_C = np.uint64(RNEA_CHUNK)
_U0 = np.uint64(0)
#: Offsets of rows 0, 1, 2, ...: unsigned, like every index of these loops (a signed one is
#: checked for wrapping around, which keeps LLVM from vectorising).
_ROW = tuple(np.uint64(k * RNEA_CHUNK) for k in range(64))
_JOINT = np.uint64(15) * _C
_ORIGIN = np.uint64(9) * _C
_AXIS = np.uint64(12) * _C
_BODY_ROWS = 53
_FORCE = np.uint64(12) * _C  # of the body's block: force of parameter k < 4, component r, at + (3 k + r) _C
_MOMENT = np.uint64(24) * _C  # moment of parameter k = 1 .. 9 at + (3 (k - 1) + r) _C (that of m is 0)
_PAIR = np.uint64(51) * _C  # the sums over k of one body and joint (Y pi_offset, then |Y| half)


@njit_or_plain(cache=True)
def bound_workspace(n: int) -> np.ndarray:
    """The work array of the bound for a chain of ``n`` joints, any number of bodies (the
    joints' frames, one body's wrenches and the sums, for one chunk of states). Contents
    between calls are meaningless."""
    return np.empty((15 * n + _BODY_ROWS + 2 * n) * RNEA_CHUNK)


@njit_or_plain(cache=True, _nrt=False, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit_or_plain(cache=True, _nrt=False, inline="always")
def _store3(bw, o, v):
    """The three numbers ``v`` into rows o, o + _C, o + 2 _C of ``bw``."""
    bw[o] = v[0]
    bw[o + _C] = v[1]
    bw[o + _ROW[2]] = v[2]


@njit_or_plain(cache=True, _nrt=False, inline="always")
def _dot3(bw, o, a0, a1, a2):
    """a . (rows o, o + _C, o + 2 _C of ``bw``), summed left to right."""
    return a0 * bw[o] + a1 * bw[o + _C] + a2 * bw[o + _ROW[2]]


@njit_or_plain(cache=True, _nrt=False, inline="always")
def _unit_first_moment_force(x0, x1, x2, d0, d1, d2, w0, w1, w2):
    """Force alpha x e + w x (w x e) of the unit first-moment parameter along e = (x0, x1, x2),
    from the angular acceleration d and velocity w in the body frame."""
    a0, a1, a2 = _cross(d0, d1, d2, x0, x1, x2)
    v0, v1, v2 = _cross(w0, w1, w2, x0, x1, x2)
    v0, v1, v2 = _cross(w0, w1, w2, v0, v1, v2)
    return a0 + v0, a1 + v1, a2 + v2


@njit_or_plain(cache=True, _nrt=False, inline="always")
def _unit_inertia(ra, rb, d0, d1, d2, w0, w1, w2):
    """Moment E alpha + w x (E w) of the unit inertia parameter (ra, rb) (E = e_a e_b^T + e_b e_a^T,
    or e_a e_a^T on the diagonal), from the angular acceleration d and velocity w in the body
    frame. ``ra``, ``rb`` are constants at every call: the selections fold when compiling, and
    the sums that remain are those of adding into a zero vector (0.0 + x, kept as written)."""
    dd = (d0, d1, d2)
    ww = (w0, w1, w2)
    e0 = (0.0 + dd[rb]) if ra == 0 else ((0.0 + dd[ra]) if rb == 0 else 0.0)
    e1 = (0.0 + dd[rb]) if ra == 1 else ((0.0 + dd[ra]) if rb == 1 else 0.0)
    e2 = (0.0 + dd[rb]) if ra == 2 else ((0.0 + dd[ra]) if rb == 2 else 0.0)
    f0 = (0.0 + ww[rb]) if ra == 0 else ((0.0 + ww[ra]) if rb == 0 else 0.0)
    f1 = (0.0 + ww[rb]) if ra == 1 else ((0.0 + ww[ra]) if rb == 1 else 0.0)
    f2 = (0.0 + ww[rb]) if ra == 2 else ((0.0 + ww[ra]) if rb == 2 else 0.0)
    v0, v1, v2 = _cross(w0, w1, w2, f0, f1, f2)
    return e0 + v0, e1 + v1, e2 + v2


@njit_or_plain(cache=True, _nrt=False)
def _forward_into(R, p, axis, gravity, q, qd, qdd, t0, nb, bw, mw):
    """Every joint's world frame (rotation, origin, axis) into the rows of ``bw``, and its motion
    in its own frame (angular velocity and acceleration, origin acceleration with gravity) into
    those of ``mw`` where ``kernels.rnea_batch_into`` leaves it (``rnea_motion_base``), for the
    ``nb`` <= RNEA_CHUNK rows of (q, qd, qdd) from ``t0``: the bound's own recursion, for states
    that the RNEA did not just see (Rodrigues' formula for any axis)."""
    n = R.shape[0]
    for t in range(nb):
        ut = np.uint64(t)
        tt = t0 + t
        for i in range(n):
            jb = np.uint64(i) * _JOINT + ut
            mb = rnea_motion_base(i) + ut
            c = math.cos(q[tt, i])
            s = math.sin(q[tt, i])
            e0, e1, e2 = axis[i, 0], axis[i, 1], axis[i, 2]
            # Rodrigues: Rot(e, q) = c I + s [e]x + (1 - c) e e^T; rel = R_i Rot.
            r00 = (1.0 - c) * e0 * e0 + c
            r01 = (1.0 - c) * e0 * e1 + 0.0
            r02 = (1.0 - c) * e0 * e2 + 0.0
            r10 = (1.0 - c) * e1 * e0 + 0.0
            r11 = (1.0 - c) * e1 * e1 + c
            r12 = (1.0 - c) * e1 * e2 + 0.0
            r20 = (1.0 - c) * e2 * e0 + 0.0
            r21 = (1.0 - c) * e2 * e1 + 0.0
            r22 = (1.0 - c) * e2 * e2 + c
            r01 -= s * e2
            r02 += s * e1
            r10 += s * e2
            r12 -= s * e0
            r20 -= s * e1
            r21 += s * e0
            rl = (R[i, 0, 0] * r00 + R[i, 0, 1] * r10 + R[i, 0, 2] * r20,
                  R[i, 0, 0] * r01 + R[i, 0, 1] * r11 + R[i, 0, 2] * r21,
                  R[i, 0, 0] * r02 + R[i, 0, 1] * r12 + R[i, 0, 2] * r22,
                  R[i, 1, 0] * r00 + R[i, 1, 1] * r10 + R[i, 1, 2] * r20,
                  R[i, 1, 0] * r01 + R[i, 1, 1] * r11 + R[i, 1, 2] * r21,
                  R[i, 1, 0] * r02 + R[i, 1, 1] * r12 + R[i, 1, 2] * r22,
                  R[i, 2, 0] * r00 + R[i, 2, 1] * r10 + R[i, 2, 2] * r20,
                  R[i, 2, 0] * r01 + R[i, 2, 1] * r11 + R[i, 2, 2] * r21,
                  R[i, 2, 0] * r02 + R[i, 2, 1] * r12 + R[i, 2, 2] * r22)
            if i == 0:
                wp0, wp1, wp2 = 0.0, 0.0, 0.0
                dp0, dp1, dp2 = 0.0, 0.0, 0.0
                ap0, ap1, ap2 = -gravity[0], -gravity[1], -gravity[2]
                for k in range(9):
                    bw[jb + np.uint64(k) * _C] = rl[k]
                for r in range(3):
                    bw[jb + _ORIGIN + np.uint64(r) * _C] = p[0, r]
            else:
                pm = rnea_motion_base(i - 1) + ut
                wp0, wp1, wp2 = mw[pm + _ROW[9]], mw[pm + _ROW[10]], mw[pm + _ROW[11]]
                dp0, dp1, dp2 = mw[pm + _ROW[12]], mw[pm + _ROW[13]], mw[pm + _ROW[14]]
                ap0, ap1, ap2 = mw[pm + _ROW[15]], mw[pm + _ROW[16]], mw[pm + _ROW[17]]
                jp = jb - _JOINT
                for r in range(3):
                    a0 = bw[jp + np.uint64(3 * r) * _C]
                    a1 = bw[jp + np.uint64(3 * r + 1) * _C]
                    a2 = bw[jp + np.uint64(3 * r + 2) * _C]
                    for k in range(3):
                        bw[jb + np.uint64(3 * r + k) * _C] = a0 * rl[k] + a1 * rl[3 + k] + a2 * rl[6 + k]
                    bw[jb + _ORIGIN + np.uint64(r) * _C] = (bw[jp + _ORIGIN + np.uint64(r) * _C] + a0 * p[i, 0]
                                                          + a1 * p[i, 1] + a2 * p[i, 2])
            # Acceleration of this origin in the parent frame, then everything into this frame.
            px, py, pz = p[i, 0], p[i, 1], p[i, 2]
            c0, c1, c2 = _cross(wp0, wp1, wp2, px, py, pz)
            d0, d1, d2 = _cross(dp0, dp1, dp2, px, py, pz)
            g0, g1, g2 = _cross(wp0, wp1, wp2, c0, c1, c2)
            u0, u1, u2 = ap0 + d0 + g0, ap1 + d1 + g1, ap2 + d2 + g2
            for k in range(3):
                mw[mb + np.uint64(9 + k) * _C] = rl[k] * wp0 + rl[3 + k] * wp1 + rl[6 + k] * wp2
                mw[mb + np.uint64(12 + k) * _C] = rl[k] * dp0 + rl[3 + k] * dp1 + rl[6 + k] * dp2
                mw[mb + np.uint64(15 + k) * _C] = rl[k] * u0 + rl[3 + k] * u1 + rl[6 + k] * u2
            # The joint's own motion: w += e qd; alpha += e qdd + w_parent x e qd.
            w0, w1, w2 = mw[mb + _ROW[9]], mw[mb + _ROW[10]], mw[mb + _ROW[11]]
            v = qd[tt, i]
            x0, x1, x2 = _cross(w0, w1, w2, e0 * v, e1 * v, e2 * v)
            mw[mb + _ROW[12]] += e0 * qdd[tt, i] + x0
            mw[mb + _ROW[13]] += e1 * qdd[tt, i] + x1
            mw[mb + _ROW[14]] += e2 * qdd[tt, i] + x2
            mw[mb + _ROW[9]] = w0 + e0 * v
            mw[mb + _ROW[10]] = w1 + e1 * v
            mw[mb + _ROW[11]] = w2 + e2 * v
            for r in range(3):
                bw[jb + _AXIS + np.uint64(r) * _C] = (bw[jb + np.uint64(3 * r) * _C] * e0
                                                     + bw[jb + np.uint64(3 * r + 1) * _C] * e1
                                                     + bw[jb + np.uint64(3 * r + 2) * _C] * e2)


@njit_or_plain(cache=True, _nrt=False)
def _frames_from_rnea(p, axis, mw, nb, bw):
    """The joints' world frames into ``bw`` (as :func:`_forward_into`) from the rotations that
    ``kernels.rnea_batch_into`` left in its work array ``mw`` for its last chunk of ``nb`` states,
    so that the bound does not repeat the RNEA's sines, rotations and recursion; the motion is
    read where the RNEA left it. The RNEA's chain must be the box's robot's (the same frames)."""
    n = p.shape[0]
    unb = np.uint64(nb)
    for i in range(n):
        jb = np.uint64(i) * _JOINT
        mb = rnea_motion_base(i)
        p0, p1, p2 = p[i, 0], p[i, 1], p[i, 2]
        x0, x1, x2 = axis[i, 0], axis[i, 1], axis[i, 2]
        if i == 0:
            for t in range(_U0, unb):
                for k in range(9):
                    bw[jb + np.uint64(k) * _C + t] = mw[mb + np.uint64(k) * _C + t]
                bw[jb + _ORIGIN + t] = p0
                bw[jb + _ORIGIN + _C + t] = p1
                bw[jb + _ORIGIN + _ROW[2] + t] = p2
        else:
            jp = jb - _JOINT
            for t in range(_U0, unb):
                r00, r01, r02 = mw[mb + t], mw[mb + _C + t], mw[mb + _ROW[2] + t]
                r10, r11, r12 = mw[mb + _ROW[3] + t], mw[mb + _ROW[4] + t], mw[mb + _ROW[5] + t]
                r20, r21, r22 = mw[mb + _ROW[6] + t], mw[mb + _ROW[7] + t], mw[mb + _ROW[8] + t]
                for r in range(3):
                    a0 = bw[jp + np.uint64(3 * r) * _C + t]
                    a1 = bw[jp + np.uint64(3 * r + 1) * _C + t]
                    a2 = bw[jp + np.uint64(3 * r + 2) * _C + t]
                    bw[jb + np.uint64(3 * r) * _C + t] = a0 * r00 + a1 * r10 + a2 * r20
                    bw[jb + np.uint64(3 * r + 1) * _C + t] = a0 * r01 + a1 * r11 + a2 * r21
                    bw[jb + np.uint64(3 * r + 2) * _C + t] = a0 * r02 + a1 * r12 + a2 * r22
                    bw[jb + _ORIGIN + np.uint64(r) * _C + t] = (bw[jp + _ORIGIN + np.uint64(r) * _C + t] + a0 * p0
                                                              + a1 * p1 + a2 * p2)
        for t in range(_U0, unb):
            for r in range(3):
                bw[jb + _AXIS + np.uint64(r) * _C + t] = (bw[jb + np.uint64(3 * r) * _C + t] * x0
                                                         + bw[jb + np.uint64(3 * r + 1) * _C + t] * x1
                                                         + bw[jb + np.uint64(3 * r + 2) * _C + t] * x2)


@njit_or_plain(cache=True, _nrt=False)
def _bodies_into(bj, bR, bp, offset, half, n, nb, bw, mw):
    """Y pi_offset and |Y| half of the ``nb`` states of a chunk into the sums' rows of ``bw``, from
    the joints' world frames in ``bw`` and their motion in ``mw`` (``rnea_motion_base``)."""
    unb = np.uint64(nb)
    tb = np.uint64(n) * _JOINT  # the body's block
    sb = tb + np.uint64(_BODY_ROWS) * _C  # the sums: Y pi_offset of joint i at + i _C, |Y| half at + (n + i) _C
    for k in range(2 * n):
        for t in range(_U0, unb):
            bw[sb + np.uint64(k) * _C + t] = 0.0
    for b in range(bj.shape[0]):
        j = bj[b]
        jb = np.uint64(j) * _JOINT
        mb = rnea_motion_base(j)
        qx, qy, qz = bp[b, 0], bp[b, 1], bp[b, 2]
        # The body's frame (rotation and origin, world) and its unit-parameter wrenches (its frame).
        for t in range(_U0, unb):
            for r in range(3):
                a0 = bw[jb + np.uint64(3 * r) * _C + t]
                a1 = bw[jb + np.uint64(3 * r + 1) * _C + t]
                a2 = bw[jb + np.uint64(3 * r + 2) * _C + t]
                for k in range(3):
                    bw[tb + np.uint64(3 * r + k) * _C + t] = a0 * bR[b, 0, k] + a1 * bR[b, 1, k] + a2 * bR[b, 2, k]
                bw[tb + _ORIGIN + np.uint64(r) * _C + t] = (bw[jb + _ORIGIN + np.uint64(r) * _C + t] + a0 * qx
                                                          + a1 * qy + a2 * qz)
            w0, w1, w2 = mw[mb + _ROW[9] + t], mw[mb + _ROW[10] + t], mw[mb + _ROW[11] + t]
            l0, l1, l2 = mw[mb + _ROW[12] + t], mw[mb + _ROW[13] + t], mw[mb + _ROW[14] + t]
            c0, c1, c2 = _cross(w0, w1, w2, qx, qy, qz)
            d0, d1, d2 = _cross(l0, l1, l2, qx, qy, qz)
            g0, g1, g2 = _cross(w0, w1, w2, c0, c1, c2)
            u0 = mw[mb + _ROW[15] + t] + d0 + g0
            u1 = mw[mb + _ROW[16] + t] + d1 + g1
            u2 = mw[mb + _ROW[17] + t] + d2 + g2
            wb0 = bR[b, 0, 0] * w0 + bR[b, 1, 0] * w1 + bR[b, 2, 0] * w2
            wb1 = bR[b, 0, 1] * w0 + bR[b, 1, 1] * w1 + bR[b, 2, 1] * w2
            wb2 = bR[b, 0, 2] * w0 + bR[b, 1, 2] * w1 + bR[b, 2, 2] * w2
            db0 = bR[b, 0, 0] * l0 + bR[b, 1, 0] * l1 + bR[b, 2, 0] * l2
            db1 = bR[b, 0, 1] * l0 + bR[b, 1, 1] * l1 + bR[b, 2, 1] * l2
            db2 = bR[b, 0, 2] * l0 + bR[b, 1, 2] * l1 + bR[b, 2, 2] * l2
            ab0 = bR[b, 0, 0] * u0 + bR[b, 1, 0] * u1 + bR[b, 2, 0] * u2
            ab1 = bR[b, 0, 1] * u0 + bR[b, 1, 1] * u1 + bR[b, 2, 1] * u2
            ab2 = bR[b, 0, 2] * u0 + bR[b, 1, 2] * u1 + bR[b, 2, 2] * u2
            f = tb + _FORCE + t
            m = tb + _MOMENT + t
            # m: f = a_o, n = 0.
            _store3(bw, f, (ab0, ab1, ab2))
            # m c_k: f = alpha x e_k + w x (w x e_k), n = e_k x a_o (e_k's entries are numbers, as
            # in a loop over k: products with 0.0 are kept as written, those with 1.0 fold, exactly).
            _store3(bw, f + _ROW[3], _unit_first_moment_force(1.0, 0.0, 0.0, db0, db1, db2, wb0, wb1, wb2))
            _store3(bw, f + _ROW[6], _unit_first_moment_force(0.0, 1.0, 0.0, db0, db1, db2, wb0, wb1, wb2))
            _store3(bw, f + _ROW[9], _unit_first_moment_force(0.0, 0.0, 1.0, db0, db1, db2, wb0, wb1, wb2))
            _store3(bw, m, _cross(1.0, 0.0, 0.0, ab0, ab1, ab2))
            _store3(bw, m + _ROW[3], _cross(0.0, 1.0, 0.0, ab0, ab1, ab2))
            _store3(bw, m + _ROW[6], _cross(0.0, 0.0, 1.0, ab0, ab1, ab2))
            # I (xx, xy, yy, xz, yz, zz, Pinocchio's order): n = E alpha + w x (E w).
            _store3(bw, m + _ROW[9], _unit_inertia(0, 0, db0, db1, db2, wb0, wb1, wb2))
            _store3(bw, m + _ROW[12], _unit_inertia(0, 1, db0, db1, db2, wb0, wb1, wb2))
            _store3(bw, m + _ROW[15], _unit_inertia(1, 1, db0, db1, db2, wb0, wb1, wb2))
            _store3(bw, m + _ROW[18], _unit_inertia(0, 2, db0, db1, db2, wb0, wb1, wb2))
            _store3(bw, m + _ROW[21], _unit_inertia(1, 2, db0, db1, db2, wb0, wb1, wb2))
            _store3(bw, m + _ROW[24], _unit_inertia(2, 2, db0, db1, db2, wb0, wb1, wb2))
        o0, o1, o2, o3, o4 = offset[b, 0], offset[b, 1], offset[b, 2], offset[b, 3], offset[b, 4]
        o5, o6, o7, o8, o9 = offset[b, 5], offset[b, 6], offset[b, 7], offset[b, 8], offset[b, 9]
        h0, h1, h2, h3, h4 = half[b, 0], half[b, 1], half[b, 2], half[b, 3], half[b, 4]
        h5, h6, h7, h8, h9 = half[b, 5], half[b, 6], half[b, 7], half[b, 8], half[b, 9]
        for i in range(j + 1):
            # Column k of body b for joint i: J_i(o_b) . w_bk, joint i's twist at o_b in the body
            # frame; the sums over k into two rows of the body's block, then onto joint i's.
            ib = np.uint64(i) * _JOINT
            for t in range(_U0, unb):
                z0 = bw[ib + _AXIS + t]
                z1 = bw[ib + _AXIS + _C + t]
                z2 = bw[ib + _AXIS + _ROW[2] + t]
                r0 = bw[tb + _ORIGIN + t] - bw[ib + _ORIGIN + t]
                r1 = bw[tb + _ORIGIN + _C + t] - bw[ib + _ORIGIN + _C + t]
                r2 = bw[tb + _ORIGIN + _ROW[2] + t] - bw[ib + _ORIGIN + _ROW[2] + t]
                f0, f1, f2 = _cross(z0, z1, z2, r0, r1, r2)
                rb00, rb01, rb02 = bw[tb + t], bw[tb + _C + t], bw[tb + _ROW[2] + t]
                rb10, rb11, rb12 = bw[tb + _ROW[3] + t], bw[tb + _ROW[4] + t], bw[tb + _ROW[5] + t]
                rb20, rb21, rb22 = bw[tb + _ROW[6] + t], bw[tb + _ROW[7] + t], bw[tb + _ROW[8] + t]
                jf0 = rb00 * f0 + rb10 * f1 + rb20 * f2
                jf1 = rb01 * f0 + rb11 * f1 + rb21 * f2
                jf2 = rb02 * f0 + rb12 * f1 + rb22 * f2
                jn0 = rb00 * z0 + rb10 * z1 + rb20 * z2
                jn1 = rb01 * z0 + rb11 * z1 + rb21 * z2
                jn2 = rb02 * z0 + rb12 * z1 + rb22 * z2
                f = tb + _FORCE + t
                m = tb + _MOMENT + t
                # The moment of m is 0: its entry is jn . 0 + jf . f, as written for any k < 4.
                y0 = jn0 * 0.0 + jn1 * 0.0 + jn2 * 0.0
                y0 += _dot3(bw, f, jf0, jf1, jf2)
                y1 = _dot3(bw, m, jn0, jn1, jn2)
                y1 += _dot3(bw, f + _ROW[3], jf0, jf1, jf2)
                y2 = _dot3(bw, m + _ROW[3], jn0, jn1, jn2)
                y2 += _dot3(bw, f + _ROW[6], jf0, jf1, jf2)
                y3 = _dot3(bw, m + _ROW[6], jn0, jn1, jn2)
                y3 += _dot3(bw, f + _ROW[9], jf0, jf1, jf2)
                y4 = _dot3(bw, m + _ROW[9], jn0, jn1, jn2)
                y5 = _dot3(bw, m + _ROW[12], jn0, jn1, jn2)
                y6 = _dot3(bw, m + _ROW[15], jn0, jn1, jn2)
                y7 = _dot3(bw, m + _ROW[18], jn0, jn1, jn2)
                y8 = _dot3(bw, m + _ROW[21], jn0, jn1, jn2)
                y9 = _dot3(bw, m + _ROW[24], jn0, jn1, jn2)
                # Summed in k's order from 0.0, as a loop over k would.
                sh = 0.0 + y0 * o0
                sh += y1 * o1
                sh += y2 * o2
                sh += y3 * o3
                sh += y4 * o4
                sh += y5 * o5
                sh += y6 * o6
                sh += y7 * o7
                sh += y8 * o8
                sh += y9 * o9
                bd = 0.0 + abs(y0) * h0
                bd += abs(y1) * h1
                bd += abs(y2) * h2
                bd += abs(y3) * h3
                bd += abs(y4) * h4
                bd += abs(y5) * h5
                bd += abs(y6) * h6
                bd += abs(y7) * h7
                bd += abs(y8) * h8
                bd += abs(y9) * h9
                bw[tb + _PAIR + t] = sh
                bw[tb + _PAIR + _C + t] = bd
            si = sb + np.uint64(i) * _C
            hi = sb + np.uint64(n + i) * _C
            for t in range(_U0, unb):
                bw[si + t] += bw[tb + _PAIR + t]
                bw[hi + t] += bw[tb + _PAIR + _C + t]


@njit_or_plain(cache=True, _nrt=False, inline="always")
def _bound_of(bw, n, dfv, dfc, qd, sign, t0, nb, tau):
    """Rows t0 .. t0 + nb of ``tau`` become |tau + Y pi_offset| + |Y| d + rho_f (|F_v| |qd| + f_c |sign|),
    with the sums of the chunk in ``bw``."""
    sb = np.uint64(n) * _JOINT + np.uint64(_BODY_ROWS) * _C
    for t in range(nb):
        for m in range(tau.shape[1]):
            tau[t0 + t, m] = (abs(tau[t0 + t, m] + bw[sb + np.uint64(m) * _C + np.uint64(t)])
                              + bw[sb + np.uint64(n + m) * _C + np.uint64(t)] + dfv[m] * abs(qd[t0 + t, m])
                              + dfc[m] * abs(sign[t0 + t, m]))


@njit_or_plain(cache=True, _nrt=False)
def regressor_box_batch(R, p, axis, gravity, bj, bR, bp, offset, half, q, qd, qdd, out_shift, out_bound, bw, mw):
    """Y pi_offset and |Y| half for every state (rows of q, qd, qdd), into the (T, n) outputs.

    Parameters
    ----------
    R, p, axis
        (n, 3, 3), (n, 3), (n, 3): the chain's joint placements and axes (:class:`SerialChain`).
    gravity
        (3,) gravity in the world frame (zeros: the velocity and acceleration terms only).
    bj, bR, bp
        (nb,) joint each body is fixed to, (nb, 3, 3), (nb, 3) its frame in that joint's frame.
    offset, half
        (nb, 10) the box's centre offset and half-widths per body.
    bw, mw
        :func:`bound_workspace` and ``kernels.rnea_workspace`` (allocates nothing).
    """
    n = R.shape[0]
    sb = np.uint64(n) * _JOINT + np.uint64(_BODY_ROWS) * _C
    for t0 in range(0, q.shape[0], RNEA_CHUNK):
        nb = min(RNEA_CHUNK, q.shape[0] - t0)
        _forward_into(R, p, axis, gravity, q, qd, qdd, t0, nb, bw, mw)
        _bodies_into(bj, bR, bp, offset, half, n, nb, bw, mw)
        for t in range(nb):
            for m in range(n):
                out_shift[t0 + t, m] = bw[sb + np.uint64(m) * _C + np.uint64(t)]
                out_bound[t0 + t, m] = bw[sb + np.uint64(n + m) * _C + np.uint64(t)]


@njit_or_plain(cache=True, _nrt=False)
def box_bound_into(bx, q, qd, qdd, sign, nb, tau):
    """The largest |tau_i| over the box, in place: the first ``nb`` rows of ``tau`` (the nominal
    model's joint torques at the rows of q, qd, qdd, friction with the motion signs ``sign``)
    become |tau + Y pi_offset| + |Y| d + rho_f (|F_v| |qd| + f_c |sign|).

    ``bx`` is :attr:`RegressorBox.compiled` (the chain, the box, the friction half-widths and
    work arrays): the one formula of the robust torque bound, called by
    :meth:`RegressorBox.torque_bound`; :func:`box_bound_after_rnea` is the same bound reusing the
    RNEA's recursion (the compiled searches and the dense verification).
    """
    R, p, axis, gravity, bj, bR, bp, offset, half, dfv, dfc, bw, mw = bx
    n = R.shape[0]
    for t0 in range(0, nb, RNEA_CHUNK):
        nc = min(RNEA_CHUNK, nb - t0)
        _forward_into(R, p, axis, gravity, q, qd, qdd, t0, nc, bw, mw)
        _bodies_into(bj, bR, bp, offset, half, n, nc, bw, mw)
        _bound_of(bw, n, dfv, dfc, qd, sign, t0, nc, tau)


@njit_or_plain(cache=True, _nrt=False)
def box_bound_after_rnea(bx, work, qd, sign, nb, tau):
    """:func:`box_bound_into` right after ``kernels.rnea_batch_into`` computed ``tau`` for these
    ``nb`` <= ``kernels.RNEA_CHUNK`` rows (one chunk) with the box's robot's chain and ``work``.

    The joints' rotations and motion are read from the RNEA's work array
    (``kernels.rnea_motion_base``) instead of being computed again: the same quantities by the
    same formulas up to the order of a few additions (the frames of a coordinate axis are
    formed without Rodrigues' terms that are zero), so the bound agrees with
    :func:`box_bound_into` to round-off (tests/test_robust.py), at a fraction of its cost.
    """
    R, p, axis, gravity, bj, bR, bp, offset, half, dfv, dfc, bw, mw = bx
    n = R.shape[0]
    _frames_from_rnea(p, axis, work, nb, bw)
    _bodies_into(bj, bR, bp, offset, half, n, nb, bw, work)
    _bound_of(bw, n, dfv, dfc, qd, sign, 0, nb, tau)


@njit_or_plain(cache=True, _nrt=False)
def rnea_box_bound_batch(table, gravity, friction, bx, q, qd, qdd, sign, out, work, chunk):
    """The box's bound on |tau| at every row of (q, qd, qdd) into ``out`` (T, n): the RNEA of
    ``table`` (``kernels.rnea_batch_into`` with ``friction``, the C library's sine) chunk by
    chunk, each followed by :func:`box_bound_after_rnea`. ``chunk``: (5, RNEA_CHUNK, n), the rows
    copied in and the torques out; ``work``: ``kernels.rnea_workspace``."""
    cq, cqd, cqdd, cs, ctau = chunk[0], chunk[1], chunk[2], chunk[3], chunk[4]
    n_t = q.shape[0]
    nq = q.shape[1]
    step = cq.shape[0]
    for t0 in range(0, n_t, step):
        nb = min(step, n_t - t0)
        for t in range(nb):
            for m in range(nq):
                cq[t, m] = q[t0 + t, m]
                cqd[t, m] = qd[t0 + t, m]
                cqdd[t, m] = qdd[t0 + t, m]
                cs[t, m] = sign[t0 + t, m]
        rnea_batch_into(table, gravity, cq, cqd, cqdd, cs, friction, ctau, work, nb, SINCOS_LIBRARY)
        box_bound_after_rnea(bx, work, cqd, cs, nb, ctau)
        for t in range(nb):
            for m in range(nq):
                out[t0 + t, m] = ctau[t, m]


class RegressorBox:
    """A robot and a parameter box, ready to evaluate (chain arrays extracted once).

    Parameters
    ----------
    robot
        The nominal model (a serial chain of revolute joints).
    box
        :func:`~safestop.robot.uncertainty.parameter_box` of it.
    """

    def __init__(self, robot: RobotModel, box: ParameterBox) -> None:
        chain = SerialChain.from_robot(robot, friction=False)
        self.robot = robot
        self.box = box
        self._geom = (chain.R, chain.p, chain.axis)
        self.gravity = np.array(chain.gravity)
        # A body whose parameters are exactly the nominal ones (offset and half-width 0: the links
        # of a payload-only set) adds exact zeros to both sums: left out, the same doubles.
        active = np.any(box.offset != 0.0, axis=1) | np.any(box.half != 0.0, axis=1)
        self._body = (np.ascontiguousarray(box.joint[active]), np.ascontiguousarray(box.R[active]),
                      np.ascontiguousarray(box.p[active]), np.ascontiguousarray(box.offset[active]),
                      np.ascontiguousarray(box.half[active]))
        fr = robot.friction
        self.fv = np.array(fr.viscous) if fr.kind == "linear" else np.zeros(robot.nq)
        self.fc = np.array(fr.coulomb) if fr.kind == "linear" else np.zeros(robot.nq)
        #: rho_f |F_v| and rho_f f_c: the friction torque's half-widths per unit |qd| and |sign|.
        self.dfv = box.friction * np.abs(self.fv)
        self.dfc = box.friction * self.fc
        # The work arrays: the bound's rows, and the motion rows of the bound's own recursion (an
        # RNEA work array, where the RNEA leaves the motion); any number of states, chunk by chunk.
        self._bw = bound_workspace(robot.nq)
        self._mw = rnea_workspace(robot.nq)
        #: The arguments of :func:`box_bound_into` (the compiled searches take them as one tuple).
        self.compiled = (*self._geom, self.gravity, *self._body, self.dfv, self.dfc, self._bw, self._mw)
        # Work of chain_bound: the RNEA's, and one chunk of rows in and out.
        self._rnea_work = rnea_workspace(robot.nq)
        self._chunk = np.empty((5, RNEA_CHUNK, robot.nq))

    def evaluate(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, *, gravity: bool = True
                 ) -> tuple[np.ndarray, np.ndarray]:
        """(Y pi_offset, |Y| d) of the rigid bodies at each row of (q, qd, qdd), each (T, n)."""
        q, qd, qdd = (np.ascontiguousarray(np.atleast_2d(x), dtype=float) for x in (q, qd, qdd))
        shift = np.zeros_like(q)
        bound = np.zeros_like(q)
        g = self.gravity if gravity else np.zeros(3)
        regressor_box_batch(*self._geom, g, *self._body, q, qd, qdd, shift, bound, self._bw, self._mw)
        return shift, bound

    def friction_margin(self, qd: np.ndarray, coulomb_sign: np.ndarray) -> np.ndarray:
        """rho_f (|F_v qd| + f_c |sign|): the half-width of the friction torque, (T, n)."""
        return self.dfv * np.abs(qd) + self.dfc * np.abs(coulomb_sign)

    def torque_bound(self, tau_nominal: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                     coulomb_sign: np.ndarray) -> np.ndarray:
        """max over the set of |tau_i|: |tau_nominal + Y pi_offset| + |Y| d + friction, (T, n)
        (:func:`box_bound_into`, the kernel of the compiled search)."""
        q, qd, qdd, sign = (np.ascontiguousarray(np.atleast_2d(x), dtype=float) for x in (q, qd, qdd, coulomb_sign))
        tau = np.array(np.atleast_2d(tau_nominal), dtype=float, order="C")
        box_bound_into(self.compiled, q, qd, qdd, sign, tau.shape[0], tau)
        return tau

    def chain_bound(self, chain: SerialChain, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                    coulomb_sign: np.ndarray) -> np.ndarray:
        """:meth:`torque_bound` of ``chain``'s RNEA torques (its friction with the signs
        ``coulomb_sign``), both in one compiled pass (:func:`rnea_box_bound_batch`), (T, n).

        ``chain`` must be a compiled chain of this box's robot (``robot.chain.default_chain``),
        the one the dense verification uses; the RNEA's recursion is shared with the bound.
        """
        if chain.n != self.robot.nq:
            raise ValueError(f"chain has {chain.n} joints, the box's robot {self.robot.name!r} has {self.robot.nq}")
        q, qd, qdd, sign = (np.ascontiguousarray(np.atleast_2d(x), dtype=float) for x in (q, qd, qdd, coulomb_sign))
        out = np.empty_like(q)
        friction = FRICTION_OFF if chain.friction_kind == "none" else FRICTION_GIVEN_SIGN
        rnea_box_bound_batch(chain._table, chain.gravity, friction, self.compiled, q, qd, qdd, sign, out,
                             self._rnea_work, self._chunk)
        return out


_CACHE: dict[tuple[int, bytes], RegressorBox] = {}


def regressor_box(robot: RobotModel, box: ParameterBox) -> RegressorBox:
    """The :class:`RegressorBox` of (robot, box), built once per pair (kept while the robot lives)."""
    key = (id(robot), box.key)
    rb = _CACHE.get(key)
    if rb is None or rb.robot is not robot:
        rb = RegressorBox(robot, box)
        _CACHE[key] = rb
    return rb
