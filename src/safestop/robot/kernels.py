"""Fused Numba kernels: inverse dynamics and point kinematics of a serial chain, batched.

The stop-time optimiser evaluates eq. (7) at some 20 instants for many candidate stop times
in every control cycle. From Python one ``pinocchio.rnea`` call costs about a microsecond
of call overhead, so these kernels evaluate a whole batch of states in one call.

The chain arrives as the flat tables built by :class:`safestop.robot.chain.SerialChain`
(one row per joint, columns below), so that a call passes few arguments: Numba's
dispatcher costs some 60 ns per array argument, comparable with the work per state.

Numba is optional. Without it the same functions are plain (slow) Python, correct but
meant only as a fallback for tests; :data:`NUMBA_AVAILABLE` tells callers whether to use
them or Pinocchio.
"""

from __future__ import annotations

import math

import numpy as np

# Imported first for its side effect: it clears Numba's cache of the package when a compiled
# module's source changed (numba_support.refresh_kernel_cache).
import safestop.numba_support  # noqa: F401
from safestop.robot.trig import REDUCTION_LIMIT, sincos

try:
    from numba import njit as _njit

    NUMBA_AVAILABLE = True
except ImportError:  # pragma: no cover - exercised in a subprocess by the tests
    _njit = None
    NUMBA_AVAILABLE = False

__all__ = [
    "AXIS_GENERAL", "AXIS_X", "AXIS_Y", "AXIS_Z", "FRICTION_GIVEN_SIGN", "FRICTION_OFF",
    "FRICTION_SIGN_QD", "NUMBA_AVAILABLE", "NCOL", "RNEA_CHUNK", "SINCOS_LIBRARY", "SINCOS_VECTOR",
    "point_kinematics_batch", "point_kinematics_batch_into", "point_kinematics_workspace", "rnea_batch",
    "rnea_batch_into", "rnea_motion_base", "rnea_workspace", "rnea_workspace_size", "warmup",
]

# --- joint table columns (one row per joint) -----------------------------------------
C_R = 0  #: joint placement rotation, row-major 3x3, in the parent joint frame
C_P = 9  #: joint placement translation (3)
C_AXIS = 12  #: unit rotation axis in the joint frame (3)
C_KIND = 15  #: axis kind: AXIS_X / AXIS_Y / AXIS_Z / AXIS_GENERAL, stored as a float
C_MASS = 16
C_COM = 17  #: centre of mass in the joint frame (3)
C_INERTIA = 20  #: rotational inertia about the COM in the joint frame, row-major 3x3
C_ARMATURE = 29
C_FV = 30  #: viscous friction coefficient
C_FC = 31  #: Coulomb friction coefficient
# R Rot(axis, q) = cos(q) P + sin(q) Q + U (Rodrigues), used for AXIS_GENERAL:
C_RP = 32  #: P = R (I - a a^T), row-major 3x3
C_RQ = 41  #: Q = R [a]x
C_RU = 50  #: U = R a a^T
NCOL = 59

AXIS_X, AXIS_Y, AXIS_Z, AXIS_GENERAL = 0, 1, 2, 3

#: ``friction`` argument of :func:`rnea_batch`. NumPy integers, not Python ones: Numba types a
#: global Python int passed to a jitted function as a literal and compiles a copy of the callee
#: for each value (seconds of first-run compilation each); an ``int64`` shares one.
FRICTION_OFF, FRICTION_GIVEN_SIGN, FRICTION_SIGN_QD = np.int64(0), np.int64(1), np.int64(2)

#: ``trig`` argument of the kernels: the C library's sine and cosine (``math.sin`` /
#: ``math.cos``), or :func:`trig.sincos`, which a loop over the states vectorises (within 1 ulp of
#: the C library's; 1.7x faster RNEA and 1.8x faster point kinematics for a batch of 10). Every
#: number the package computes uses the C library's: with the vectorised one in approach (2)'s
#: search, rounding differences that the plant's friction band makes grow changed rows of the
#: fault campaign's table (docs/performance.md, "The sine and cosine, vectorised"). The search
#: only screens with it, and takes every value it keeps from the C library's
#: (``stops._quintic_kernel._violation_probed``).
SINCOS_LIBRARY, SINCOS_VECTOR = np.bool_(False), np.bool_(True)

# Point table (one row per point frame): column 0 the parent joint index (-1 = universe)
# stored as a float, columns 1:4 the frame origin in that joint's frame.

# Layout. Both kernels loop over joints outside and over the states of the batch inside, in
# chunks of _CHUNK states. Every per-state quantity is one row of _CHUNK doubles in a flat
# work array, and every joint has a block of such rows (the universe and, for the RNEA, a tip
# below the last joint have blocks too): a joint reads its parent's (or child's) rows at a
# fixed distance from its own. With the row stride a compile-time constant and the indices
# unsigned (no negative-index wrap-around), LLVM can prove that the rows of one state do not
# overlap those of another and vectorises the loops over the states (AVX2: four states per
# instruction), without runtime alias checks. Each state still sees the same IEEE operations
# in the same order as in a scalar loop (no fast-math, no contraction), so the results are bit
# for bit those of the plain-Python function (``.py_func``, tested). Every table entry is
# loaded once per joint and chunk, not once per state.

#: States per chunk of the batch. Of 8, 12, 16, 20 and 32, 12 was the fastest for a batch of 10
#: (a block of the stop-time search) and within 7 % of the fastest for 20 and 41 (a whole test,
#: the swept distance's instants), on AVX2 (a one-off measurement on the project's VM).
_CHUNK = 12
_U0 = np.uint64(0)
_U1 = np.uint64(1)
_STRIDE = np.uint64(_CHUNK)


def _rows(count: int) -> tuple:
    """The offsets of ``count`` rows of one block, as unsigned integers."""
    return tuple(np.uint64(k * _CHUNK) for k in range(count))


# RNEA block rows: the joint's rotation from its parent (9); angular velocity, angular
# acceleration and origin acceleration (9, forward pass); force and moment of its own body
# (6); qd, qdd; the Coulomb sign, then the torque; the force and moment it transmits to its
# parent, in the parent's frame (6, backward pass).
(_R0, _R1, _R2, _R3, _R4, _R5, _R6, _R7, _R8, _W0, _W1, _W2, _D0, _D1, _D2, _A0, _A1, _A2,
 _F0, _F1, _F2, _N0, _N1, _N2, _QD, _QDD, _TAU, _T0, _T1, _T2, _T3, _T4, _T5) = _rows(33)
_RNEA_BLOCK = np.uint64(33 * _CHUNK)

# Point-kinematics block rows: the joint's rotation from its parent (9); its world rotation
# (9), origin (3), angular velocity (3), origin velocity (3); qd.
(_J0, _J1, _J2, _J3, _J4, _J5, _J6, _J7, _J8, _G0, _G1, _G2, _G3, _G4, _G5, _G6, _G7, _G8,
 _P0, _P1, _P2, _V0, _V1, _V2, _L0, _L1, _L2, _KQD) = _rows(28)
_FK_BLOCK = np.uint64(28 * _CHUNK)


def _jit(fn=None, **options):
    """``njit`` with the project's options and ``options``, or the plain function without Numba.

    ``@_jit`` for a kernel; ``@_jit(_nrt=False)`` for one that allocates nothing and only
    indexes the arrays it is given, compiled without reference counting (``_nrt`` is one of
    Numba's compiler options, ``numba.core.options``, rather than a documented ``njit``
    argument); ``@_jit(inline="always")`` for a helper that Numba inlines into its callers.
    """
    if fn is None:
        return lambda f: _jit(f, **options)
    if _njit is None:
        return fn
    # nogil: the kernels touch no Python objects, so threaded callers can run them in parallel.
    return _njit(cache=True, fastmath=False, nogil=True, **options)(fn)


@_jit(_nrt=False)
def rnea_workspace_size(n: int) -> int:
    """The length of the work array of :func:`rnea_batch_into` for ``n`` joints, any batch."""
    return (n + 2) * 33 * _CHUNK + _trig_size(n)


@_jit
def rnea_workspace(n: int) -> np.ndarray:
    """The work array :func:`rnea_batch_into` needs for a chain of ``n`` joints.

    Any batch size: the kernel works through a batch in chunks. An ``njit`` function too, so
    that compiled callers can make their own. Contents between calls are meaningless.
    """
    return np.empty(rnea_workspace_size(n))


#: Lanes of the widest vectors (AVX-512: 8 doubles); :func:`_chunk_sincos` pads to a multiple.
_LANES = 8


@_jit(_nrt=False)
def _trig_size(n: int) -> int:
    """Length of the sines-and-cosines part of a work array for ``n`` joints (two regions)."""
    return 2 * (n * _CHUNK + _LANES)


@_jit(inline="always")
def _trig_rows(base: int, n: int) -> tuple:
    """Offsets of the sines and the cosines in a work array whose trig part starts at ``base``."""
    o_s = np.uint64(base)
    return o_s, o_s + np.uint64(n * _CHUNK + _LANES)


@_jit(inline="always")
def _chunk_sincos(q: np.ndarray, t0: int, nb: int, work: np.ndarray, o_s: np.uint64, o_c: np.uint64,
                  vector: bool) -> None:
    """sin and cos of every joint angle q[t0 + t, i] of a chunk, at o_s + i nb + t and o_c + i nb + t.

    Without ``vector``, the C library's for every angle. With it, :func:`trig.sincos` in one flat
    loop over the chunk's nb n angles, padded to whole vectors, which LLVM vectorises (a loop per
    joint over only nb states left most of them in the scalar remainder), then, rarely, the C
    library for the angles the vectorised reduction does not take.
    """
    n = q.shape[1]
    m = np.uint64(nb * n)
    k = _U0
    if not vector:
        for i in range(n):
            for t in range(nb):
                x = q[t0 + t, i]
                work[o_s + k] = math.sin(x)
                work[o_c + k] = math.cos(x)
                k += _U1
        return
    for i in range(n):
        for t in range(nb):
            work[o_s + k] = q[t0 + t, i]
            k += _U1
    m_pad = (m + np.uint64(_LANES - 1)) // np.uint64(_LANES) * np.uint64(_LANES)
    for k in range(m, m_pad):
        work[o_s + k] = 0.0
    for k in range(_U0, m_pad):
        s, c = sincos(work[o_s + k])
        work[o_s + k] = s
        work[o_c + k] = c
    k = _U0
    for i in range(n):
        for t in range(nb):
            qi = q[t0 + t, i]
            if not abs(qi) <= REDUCTION_LIMIT:  # also NaN and infinities
                work[o_s + k] = math.sin(qi)
                work[o_c + k] = math.cos(qi)
            k += _U1


@_jit(inline="always")
def _joint_rotations(table: np.ndarray, i: int, nb: int, work: np.ndarray, o: np.uint64,
                     o_s: np.uint64, o_c: np.uint64) -> None:
    """Write R_placement Rot(axis_i, q_i) of joint ``i`` into rows ``o`` .. ``o + 8``.

    Row-major 3x3, one row of ``work`` per entry, one column per state t < nb of the chunk;
    sin q_i and cos q_i of state t at o_s + i nb + t and o_c + i nb + t (:func:`_chunk_sincos`).
    For a coordinate axis k only the two other columns of the placement mix (12
    multiplications); a general axis takes the Rodrigues form.
    """
    ui = np.uint64(i)
    unb = np.uint64(nb)
    kind = int(table[i, C_KIND])
    if kind != AXIS_GENERAL:
        k0 = kind
        k1 = (kind + 1) % 3
        k2 = (kind + 2) % 3
        a0 = table[i, C_R + k0]
        a1 = table[i, C_R + 3 + k0]
        a2 = table[i, C_R + 6 + k0]
        b0 = table[i, C_R + k1]
        b1 = table[i, C_R + 3 + k1]
        b2 = table[i, C_R + 6 + k1]
        d0 = table[i, C_R + k2]
        d1 = table[i, C_R + 3 + k2]
        d2 = table[i, C_R + 6 + k2]
        s0 = np.uint64(k0) * _STRIDE
        s1 = np.uint64(k1) * _STRIDE
        s2 = np.uint64(k2) * _STRIDE
        for t in range(nb):
            ot = o + np.uint64(t)
            c = work[o_c + ui * unb + np.uint64(t)]
            s = work[o_s + ui * unb + np.uint64(t)]
            work[ot + s0] = a0
            work[ot + _R3 + s0] = a1
            work[ot + _R6 + s0] = a2
            work[ot + s1] = c * b0 + s * d0
            work[ot + _R3 + s1] = c * b1 + s * d1
            work[ot + _R6 + s1] = c * b2 + s * d2
            work[ot + s2] = c * d0 - s * b0
            work[ot + _R3 + s2] = c * d1 - s * b1
            work[ot + _R6 + s2] = c * d2 - s * b2
    else:
        for t in range(nb):
            ot = o + np.uint64(t)
            c = work[o_c + ui * unb + np.uint64(t)]
            s = work[o_s + ui * unb + np.uint64(t)]
            for k in range(9):
                work[ot + np.uint64(k) * _STRIDE] = (c * table[i, C_RP + k] + s * table[i, C_RQ + k]
                                                     + table[i, C_RU + k])


@_jit
def rnea_batch(table: np.ndarray, gravity: np.ndarray, q: np.ndarray, qd: np.ndarray,
               qdd: np.ndarray, coulomb_sign: np.ndarray, friction: int, out: np.ndarray,
               trig: bool) -> None:
    """Joint torques of eq. (7) for a batch of states, written into ``out``.

    Recursive Newton-Euler in the joint (link) frames (Luh, Walker and Paul), with gravity
    as an upward acceleration of the base; plus armature * qdd and the linear friction.

    Parameters
    ----------
    table
        (n, NCOL) joint table of :class:`~safestop.robot.chain.SerialChain`.
    gravity
        (3,) gravity acceleration in the world frame.
    q, qd, qdd
        (T, n) joint positions, velocities, accelerations.
    coulomb_sign
        (T, n) the sign in the Coulomb term, read only for ``friction == FRICTION_GIVEN_SIGN``
        (pass any (T, n) array otherwise).
    friction
        FRICTION_OFF, FRICTION_GIVEN_SIGN, or FRICTION_SIGN_QD (use sign(qd), 0 at rest).
    out
        (T, n) output torques.
    trig
        SINCOS_LIBRARY or SINCOS_VECTOR: which sine and cosine.
    """
    rnea_batch_into(table, gravity, q, qd, qdd, coulomb_sign, friction, out,
                    rnea_workspace(table.shape[0]), q.shape[0], trig)


@_jit(_nrt=False)
def rnea_batch_into(table: np.ndarray, gravity: np.ndarray, q: np.ndarray, qd: np.ndarray,
                    qdd: np.ndarray, coulomb_sign: np.ndarray, friction: int, out: np.ndarray,
                    work: np.ndarray, n_t: int, trig: bool) -> None:
    """:func:`rnea_batch` for the first ``n_t`` rows, with the caller's work array.

    For callers in a compiled loop that must not allocate on every call: ``work`` comes from
    :func:`rnea_workspace`, and the row count replaces slices of the inputs (every slice is a
    new array view, reference-counted on creation and release). Compiled without reference
    counting (Numba's ``_nrt=False``): it allocates nothing and only reads and writes the
    arrays its caller holds, so the increments and decrements of its array arguments at entry
    and exit were pure overhead, a few per cent of approach (2)'s cycle.
    """
    n = table.shape[0]
    g0 = -gravity[0]
    g1 = -gravity[1]
    g2 = -gravity[2]
    # Block 0 is the universe, block i + 1 joint i, block n + 1 a tip below the last joint.
    tip = np.uint64(n + 1) * _RNEA_BLOCK
    # After the blocks, the chunk's sines and cosines.
    trig_s, trig_c = _trig_rows((n + 2) * 33 * _CHUNK, n)
    for t0 in range(0, n_t, _CHUNK):
        nb = min(_CHUNK, n_t - t0)
        unb = np.uint64(nb)
        for t in range(_U0, unb):
            # The universe at rest, accelerating upward at -gravity: gravity for free.
            work[t + _W0] = 0.0
            work[t + _W1] = 0.0
            work[t + _W2] = 0.0
            work[t + _D0] = 0.0
            work[t + _D1] = 0.0
            work[t + _D2] = 0.0
            work[t + _A0] = g0
            work[t + _A1] = g1
            work[t + _A2] = g2
            # Nothing below the last joint.
            work[tip + t + _T0] = 0.0
            work[tip + t + _T1] = 0.0
            work[tip + t + _T2] = 0.0
            work[tip + t + _T3] = 0.0
            work[tip + t + _T4] = 0.0
            work[tip + t + _T5] = 0.0
        _chunk_sincos(q, t0, nb, work, trig_s, trig_c, trig)
        for i in range(n):
            o = np.uint64(i + 1) * _RNEA_BLOCK
            _joint_rotations(table, i, nb, work, o, trig_s, trig_c)
            for t in range(nb):
                work[o + np.uint64(t) + _QD] = qd[t0 + t, i]
                work[o + np.uint64(t) + _QDD] = qdd[t0 + t, i]
            px = table[i, C_P]
            py = table[i, C_P + 1]
            pz = table[i, C_P + 2]
            ex = table[i, C_AXIS]
            ey = table[i, C_AXIS + 1]
            ez = table[i, C_AXIS + 2]
            mass = table[i, C_MASS]
            gx = table[i, C_COM]
            gy = table[i, C_COM + 1]
            gz = table[i, C_COM + 2]
            i00 = table[i, C_INERTIA]
            i01 = table[i, C_INERTIA + 1]
            i02 = table[i, C_INERTIA + 2]
            i10 = table[i, C_INERTIA + 3]
            i11 = table[i, C_INERTIA + 4]
            i12 = table[i, C_INERTIA + 5]
            i20 = table[i, C_INERTIA + 6]
            i21 = table[i, C_INERTIA + 7]
            i22 = table[i, C_INERTIA + 8]
            p = o - _RNEA_BLOCK
            for t in range(_U0, unb):
                ot = o + t
                pt = p + t
                r00 = work[ot + _R0]
                r01 = work[ot + _R1]
                r02 = work[ot + _R2]
                r10 = work[ot + _R3]
                r11 = work[ot + _R4]
                r12 = work[ot + _R5]
                r20 = work[ot + _R6]
                r21 = work[ot + _R7]
                r22 = work[ot + _R8]
                wx = work[pt + _W0]
                wy = work[pt + _W1]
                wz = work[pt + _W2]
                dwx = work[pt + _D0]
                dwy = work[pt + _D1]
                dwz = work[pt + _D2]
                ax = work[pt + _A0]
                ay = work[pt + _A1]
                az = work[pt + _A2]
                # Acceleration of this joint's origin, in the parent frame.
                cx = wy * pz - wz * py
                cy = wz * px - wx * pz
                cz = wx * py - wy * px
                ux = ax + dwy * pz - dwz * py + wy * cz - wz * cy
                uy = ay + dwz * px - dwx * pz + wz * cx - wx * cz
                uz = az + dwx * py - dwy * px + wx * cy - wy * cx
                # Into this joint's frame: x_i = R^T x_parent.
                ax = r00 * ux + r10 * uy + r20 * uz
                ay = r01 * ux + r11 * uy + r21 * uz
                az = r02 * ux + r12 * uy + r22 * uz
                vx = r00 * wx + r10 * wy + r20 * wz
                vy = r01 * wx + r11 * wy + r21 * wz
                vz = r02 * wx + r12 * wy + r22 * wz
                ddx = r00 * dwx + r10 * dwy + r20 * dwz
                ddy = r01 * dwx + r11 * dwy + r21 * dwz
                ddz = r02 * dwx + r12 * dwy + r22 * dwz
                sv = work[ot + _QD]
                sa = work[ot + _QDD]
                # w = R^T w_p + e qd;  dw = R^T dw_p + e qdd + (R^T w_p) x e qd
                wx = vx + ex * sv
                wy = vy + ey * sv
                wz = vz + ez * sv
                dwx = ddx + ex * sa + (vy * ez - vz * ey) * sv
                dwy = ddy + ey * sa + (vz * ex - vx * ez) * sv
                dwz = ddz + ez * sa + (vx * ey - vy * ex) * sv
                # Newton: F = m (a + dw x c + w x (w x c)) at the centre of mass c.
                cx = wy * gz - wz * gy
                cy = wz * gx - wx * gz
                cz = wx * gy - wy * gx
                fx = mass * (ax + dwy * gz - dwz * gy + wy * cz - wz * cy)
                fy = mass * (ay + dwz * gx - dwx * gz + wz * cx - wx * cz)
                fz = mass * (az + dwx * gy - dwy * gx + wx * cy - wy * cx)
                # Euler: N = I dw + w x (I w); stored as the moment about the origin N + c x F.
                hx = i00 * wx + i01 * wy + i02 * wz
                hy = i10 * wx + i11 * wy + i12 * wz
                hz = i20 * wx + i21 * wy + i22 * wz
                work[ot + _F0] = fx
                work[ot + _F1] = fy
                work[ot + _F2] = fz
                work[ot + _N0] = (i00 * dwx + i01 * dwy + i02 * dwz + wy * hz - wz * hy
                                  + gy * fz - gz * fy)
                work[ot + _N1] = (i10 * dwx + i11 * dwy + i12 * dwz + wz * hx - wx * hz
                                  + gz * fx - gx * fz)
                work[ot + _N2] = (i20 * dwx + i21 * dwy + i22 * dwz + wx * hy - wy * hx
                                  + gx * fy - gy * fx)
                work[ot + _W0] = wx
                work[ot + _W1] = wy
                work[ot + _W2] = wz
                work[ot + _D0] = dwx
                work[ot + _D1] = dwy
                work[ot + _D2] = dwz
                work[ot + _A0] = ax
                work[ot + _A1] = ay
                work[ot + _A2] = az
        for i in range(n - 1, -1, -1):
            o = np.uint64(i + 1) * _RNEA_BLOCK
            c = o + _RNEA_BLOCK  # the child's block
            px = table[i, C_P]
            py = table[i, C_P + 1]
            pz = table[i, C_P + 2]
            ex = table[i, C_AXIS]
            ey = table[i, C_AXIS + 1]
            ez = table[i, C_AXIS + 2]
            arm = table[i, C_ARMATURE]
            fv = table[i, C_FV]
            fc = table[i, C_FC]
            if friction == FRICTION_GIVEN_SIGN:
                for t in range(nb):
                    work[o + np.uint64(t) + _TAU] = coulomb_sign[t0 + t, i]
            for t in range(_U0, unb):
                ot = o + t
                ct = c + t
                fx = work[ot + _F0] + work[ct + _T0]
                fy = work[ot + _F1] + work[ct + _T1]
                fz = work[ot + _F2] + work[ct + _T2]
                nx = work[ot + _N0] + work[ct + _T3]
                ny = work[ot + _N1] + work[ct + _T4]
                nz = work[ot + _N2] + work[ct + _T5]
                tau = ex * nx + ey * ny + ez * nz + arm * work[ot + _QDD]
                if friction != FRICTION_OFF:
                    sv = work[ot + _QD]
                    if friction == FRICTION_GIVEN_SIGN:
                        sg = work[ot + _TAU]
                    elif sv > 0.0:
                        sg = 1.0
                    elif sv < 0.0:
                        sg = -1.0
                    else:
                        sg = 0.0
                    tau += fv * sv + fc * sg
                work[ot + _TAU] = tau
                # Force and moment on the parent, in the parent frame: R f, R n + p x (R f).
                r00 = work[ot + _R0]
                r01 = work[ot + _R1]
                r02 = work[ot + _R2]
                r10 = work[ot + _R3]
                r11 = work[ot + _R4]
                r12 = work[ot + _R5]
                r20 = work[ot + _R6]
                r21 = work[ot + _R7]
                r22 = work[ot + _R8]
                gx = r00 * fx + r01 * fy + r02 * fz
                gy = r10 * fx + r11 * fy + r12 * fz
                gz = r20 * fx + r21 * fy + r22 * fz
                work[ot + _T0] = gx
                work[ot + _T1] = gy
                work[ot + _T2] = gz
                work[ot + _T3] = r00 * nx + r01 * ny + r02 * nz + py * gz - pz * gy
                work[ot + _T4] = r10 * nx + r11 * ny + r12 * nz + pz * gx - px * gz
                work[ot + _T5] = r20 * nx + r21 * ny + r22 * nz + px * gy - py * gx
            for t in range(nb):
                out[t0 + t, i] = work[o + np.uint64(t) + _TAU]


#: States per chunk of :func:`rnea_batch_into`: its work array holds the last chunk's motion.
RNEA_CHUNK = _CHUNK


@_jit(_nrt=False, inline="always")
def rnea_motion_base(i: int) -> np.uint64:
    """Where joint ``i``'s motion is in a work array after :func:`rnea_batch_into`.

    For the states of the call's last chunk (at most :data:`RNEA_CHUNK`), row k = 0 .. 17 of
    the joint starts at this offset + k :data:`RNEA_CHUNK`, and state t of the chunk is at + t:
    its rotation from its parent (rows 0-8, row-major 3x3: placement times the joint's
    rotation), then its angular velocity (9-11), angular acceleration (12-14) and origin
    acceleration (15-17, gravity as an upward acceleration of the base), in its own frame. The
    regressor's bound reads them in loops over the states, as the RNEA wrote them, instead of
    computing the same recursion again (``robot.regressor``).
    """
    return np.uint64(i + 1) * _RNEA_BLOCK + _R0


@_jit
def point_kinematics_workspace(n: int) -> np.ndarray:
    """The work array :func:`point_kinematics_batch_into` needs for a chain of ``n`` joints (any
    batch size). Contents between calls are meaningless."""
    return np.empty((n + 1) * 28 * _CHUNK + _trig_size(n))


@_jit
def point_kinematics_batch(table: np.ndarray, points: np.ndarray, q: np.ndarray,
                           qd: np.ndarray, pos_out: np.ndarray, vel_out: np.ndarray,
                           trig: bool) -> None:
    """World positions and linear velocities of point-frame origins for a batch of states.

    Parameters
    ----------
    table
        (n, NCOL) joint table of :class:`~safestop.robot.chain.SerialChain`.
    points
        (m, 4) point table: parent joint index (-1 for the universe) and the origin in
        that joint's frame.
    q, qd
        (T, n) joint positions and velocities.
    pos_out, vel_out
        (T, m, 3) outputs, world frame.
    trig
        SINCOS_LIBRARY or SINCOS_VECTOR: which sine and cosine.
    """
    point_kinematics_batch_into(table, points, q, qd, pos_out, vel_out, trig,
                                point_kinematics_workspace(table.shape[0]))


# Without reference counting, since it allocates nothing. Compiled callers without reference
# counting must call this one: a callee that sets no ``_nrt`` of its own inherits the caller's
# when it is first compiled from it, and an allocating kernel then fails to compile (in a fresh
# kernel cache, when nothing compiled it before).
@_jit(_nrt=False)
def point_kinematics_batch_into(table: np.ndarray, points: np.ndarray, q: np.ndarray,
                                qd: np.ndarray, pos_out: np.ndarray, vel_out: np.ndarray,
                                trig: bool, work: np.ndarray) -> None:
    """:func:`point_kinematics_batch` with the caller's work array (from
    :func:`point_kinematics_workspace`): for compiled loops that must not allocate."""
    n_t = q.shape[0]
    n = table.shape[0]
    m = points.shape[0]
    # Block 0 is the universe (the world frame, at rest), block i + 1 joint i.
    trig_s, trig_c = _trig_rows((n + 1) * 28 * _CHUNK, n)
    for t0 in range(0, n_t, _CHUNK):
        nb = min(_CHUNK, n_t - t0)
        unb = np.uint64(nb)
        for t in range(_U0, unb):
            for k in range(9, 27):
                work[np.uint64(k) * _STRIDE + t] = 0.0
            work[_G0 + t] = 1.0
            work[_G4 + t] = 1.0
            work[_G8 + t] = 1.0
        _chunk_sincos(q, t0, nb, work, trig_s, trig_c, trig)
        for i in range(n):
            o = np.uint64(i + 1) * _FK_BLOCK  # this joint's block
            b = o - _FK_BLOCK  # the parent's
            _joint_rotations(table, i, nb, work, o, trig_s, trig_c)
            for t in range(nb):
                work[o + np.uint64(t) + _KQD] = qd[t0 + t, i]
            px = table[i, C_P]
            py = table[i, C_P + 1]
            pz = table[i, C_P + 2]
            ex = table[i, C_AXIS]
            ey = table[i, C_AXIS + 1]
            ez = table[i, C_AXIS + 2]
            for t in range(_U0, unb):
                ot = o + t
                bt = b + t
                r00 = work[bt + _G0]
                r01 = work[bt + _G1]
                r02 = work[bt + _G2]
                r10 = work[bt + _G3]
                r11 = work[bt + _G4]
                r12 = work[bt + _G5]
                r20 = work[bt + _G6]
                r21 = work[bt + _G7]
                r22 = work[bt + _G8]
                wx = work[bt + _V0]
                wy = work[bt + _V1]
                wz = work[bt + _V2]
                # Lever from the parent origin to this origin, in world axes.
                lx = r00 * px + r01 * py + r02 * pz
                ly = r10 * px + r11 * py + r12 * pz
                lz = r20 * px + r21 * py + r22 * pz
                work[ot + _P0] = work[bt + _P0] + lx
                work[ot + _P1] = work[bt + _P1] + ly
                work[ot + _P2] = work[bt + _P2] + lz
                work[ot + _L0] = work[bt + _L0] + wy * lz - wz * ly
                work[ot + _L1] = work[bt + _L1] + wz * lx - wx * lz
                work[ot + _L2] = work[bt + _L2] + wx * ly - wy * lx
                c0 = work[ot + _J0]
                c1 = work[ot + _J1]
                c2 = work[ot + _J2]
                c3 = work[ot + _J3]
                c4 = work[ot + _J4]
                c5 = work[ot + _J5]
                c6 = work[ot + _J6]
                c7 = work[ot + _J7]
                c8 = work[ot + _J8]
                n00 = r00 * c0 + r01 * c3 + r02 * c6
                n01 = r00 * c1 + r01 * c4 + r02 * c7
                n02 = r00 * c2 + r01 * c5 + r02 * c8
                n10 = r10 * c0 + r11 * c3 + r12 * c6
                n11 = r10 * c1 + r11 * c4 + r12 * c7
                n12 = r10 * c2 + r11 * c5 + r12 * c8
                n20 = r20 * c0 + r21 * c3 + r22 * c6
                n21 = r20 * c1 + r21 * c4 + r22 * c7
                n22 = r20 * c2 + r21 * c5 + r22 * c8
                work[ot + _G0] = n00
                work[ot + _G1] = n01
                work[ot + _G2] = n02
                work[ot + _G3] = n10
                work[ot + _G4] = n11
                work[ot + _G5] = n12
                work[ot + _G6] = n20
                work[ot + _G7] = n21
                work[ot + _G8] = n22
                sv = work[ot + _KQD]
                work[ot + _V0] = wx + (n00 * ex + n01 * ey + n02 * ez) * sv
                work[ot + _V1] = wy + (n10 * ex + n11 * ey + n12 * ez) * sv
                work[ot + _V2] = wz + (n20 * ex + n21 * ey + n22 * ez) * sv
        for k in range(m):
            j = int(points[k, 0])
            bx = points[k, 1]
            by = points[k, 2]
            bz = points[k, 3]
            if j < 0:
                # Fixed to the universe (the world frame): the offset is the position.
                for t in range(nb):
                    pos_out[t0 + t, k, 0] = bx
                    pos_out[t0 + t, k, 1] = by
                    pos_out[t0 + t, k, 2] = bz
                    vel_out[t0 + t, k, 0] = 0.0
                    vel_out[t0 + t, k, 1] = 0.0
                    vel_out[t0 + t, k, 2] = 0.0
                continue
            o = np.uint64(j + 1) * _FK_BLOCK
            for t in range(nb):
                ot = o + np.uint64(t)
                lx = work[ot + _G0] * bx + work[ot + _G1] * by + work[ot + _G2] * bz
                ly = work[ot + _G3] * bx + work[ot + _G4] * by + work[ot + _G5] * bz
                lz = work[ot + _G6] * bx + work[ot + _G7] * by + work[ot + _G8] * bz
                wx = work[ot + _V0]
                wy = work[ot + _V1]
                wz = work[ot + _V2]
                pos_out[t0 + t, k, 0] = work[ot + _P0] + lx
                pos_out[t0 + t, k, 1] = work[ot + _P1] + ly
                pos_out[t0 + t, k, 2] = work[ot + _P2] + lz
                vel_out[t0 + t, k, 0] = work[ot + _L0] + wy * lz - wz * ly
                vel_out[t0 + t, k, 1] = work[ot + _L1] + wz * lx - wx * lz
                vel_out[t0 + t, k, 2] = work[ot + _L2] + wx * ly - wy * lx


def warmup() -> None:
    """Compile (or load from Numba's cache) both kernels for C-contiguous float64 input.

    Optional: the kernels also compile lazily on first call; this moves that cost (a few
    seconds the first time, well under a second from Numba's on-disk cache) out of a
    control loop.
    """
    table = np.zeros((1, NCOL))
    table[0, C_R] = table[0, C_R + 4] = table[0, C_R + 8] = 1.0
    table[0, C_AXIS + 2] = 1.0
    table[0, C_KIND] = AXIS_Z
    x = np.zeros((1, 1))
    # ``trig`` is a run-time flag: one call compiles both sines and cosines.
    rnea_batch(table, np.zeros(3), x, x, x, x, FRICTION_OFF, np.empty((1, 1)), SINCOS_LIBRARY)
    points = np.zeros((1, 4))
    point_kinematics_batch(table, points, x, x, np.empty((1, 1, 3)), np.empty((1, 1, 3)), SINCOS_LIBRARY)
