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

from safestop.numba_support import ZERO

try:
    from numba import njit as _njit

    NUMBA_AVAILABLE = True
except ImportError:  # pragma: no cover - exercised in a subprocess by the tests
    _njit = None
    NUMBA_AVAILABLE = False

__all__ = [
    "AXIS_GENERAL", "AXIS_X", "AXIS_Y", "AXIS_Z", "FRICTION_GIVEN_SIGN", "FRICTION_OFF",
    "FRICTION_SIGN_QD", "NUMBA_AVAILABLE", "NCOL", "point_kinematics_batch", "rnea_batch",
    "warmup",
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

# Point table (one row per point frame): column 0 the parent joint index (-1 = universe)
# stored as a float, columns 1:4 the frame origin in that joint's frame.

# Layout. Both kernels loop over joints outside and over the states of the batch inside,
# keeping per-state quantities in the rows of one (rows, T) workspace: the states are
# independent, so the CPU overlaps them, and every table entry is loaded once per joint
# rather than once per state (about 20% faster than one state after the other). Numba does
# not vectorise these loops (aliasing between the work rows): this is scalar code, and the
# gain over Pinocchio is the saved Python call overhead, not faster arithmetic.


def _jit(fn):
    """``njit`` with the project's options, or the plain function without Numba."""
    if _njit is None:
        return fn
    # nogil: the kernels touch no Python objects, so threaded callers can run them in parallel.
    return _njit(cache=True, fastmath=False, nogil=True)(fn)


@_jit
def _joint_rotations(table: np.ndarray, i: int, q: np.ndarray, work: np.ndarray, o: int) -> None:
    """Write R_placement Rot(axis_i, q[t, i]) of joint ``i`` into ``work[o:o + 9, t]``.

    Row-major, one column per state t. For a coordinate axis k only the two other columns
    of the placement mix (12 multiplications); a general axis takes the Rodrigues form.
    """
    n_t = q.shape[0]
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
        for t in range(n_t):
            qi = q[t, i]
            c = math.cos(qi)
            s = math.sin(qi)
            work[o + k0, t] = a0
            work[o + 3 + k0, t] = a1
            work[o + 6 + k0, t] = a2
            work[o + k1, t] = c * b0 + s * d0
            work[o + 3 + k1, t] = c * b1 + s * d1
            work[o + 6 + k1, t] = c * b2 + s * d2
            work[o + k2, t] = c * d0 - s * b0
            work[o + 3 + k2, t] = c * d1 - s * b1
            work[o + 6 + k2, t] = c * d2 - s * b2
    else:
        for t in range(n_t):
            qi = q[t, i]
            c = math.cos(qi)
            s = math.sin(qi)
            for k in range(9):
                work[o + k, t] = (c * table[i, C_RP + k] + s * table[i, C_RQ + k]
                                  + table[i, C_RU + k])


@_jit
def rnea_batch(table: np.ndarray, gravity: np.ndarray, q: np.ndarray, qd: np.ndarray,
               qdd: np.ndarray, coulomb_sign: np.ndarray, friction: int, out: np.ndarray) -> None:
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
    """
    work = np.empty((15 + 15 * table.shape[0], q.shape[0]))
    rnea_batch_into(table, gravity, q, qd, qdd, coulomb_sign, friction, out, work)


@_jit
def rnea_batch_into(table: np.ndarray, gravity: np.ndarray, q: np.ndarray, qd: np.ndarray,
                    qdd: np.ndarray, coulomb_sign: np.ndarray, friction: int, out: np.ndarray,
                    work: np.ndarray) -> None:
    """:func:`rnea_batch` with the caller's work array, at least (15 + 15 n, T) (contents free).

    For callers in a compiled loop that must not allocate on every call.
    """
    n_t = q.shape[0]
    n = table.shape[0]
    # Rows 0-8: angular velocity, angular acceleration and origin acceleration of the
    # current joint's parent (forward pass); rows 9-14: force and moment that the subtree
    # below exerts on the current joint (backward pass); 15 rows per joint from row 15:
    # its rotation from the parent (9), and the force (3) and moment about its origin (3)
    # of its own body.
    for t in range(n_t):
        for k in range(6):
            work[k, t] = 0.0
        # The universe at rest, accelerating upward at -gravity: gravity for free.
        work[6, t] = -gravity[0]
        work[7, t] = -gravity[1]
        work[8, t] = -gravity[2]
        for k in range(9, 15):
            work[k, t] = 0.0
    for i in range(n):
        o = 15 + 15 * i
        _joint_rotations(table, i, q, work, o)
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
        for t in range(n_t):
            r00 = work[o, t]
            r01 = work[o + 1, t]
            r02 = work[o + 2, t]
            r10 = work[o + 3, t]
            r11 = work[o + 4, t]
            r12 = work[o + 5, t]
            r20 = work[o + 6, t]
            r21 = work[o + 7, t]
            r22 = work[o + 8, t]
            wx = work[0, t]
            wy = work[1, t]
            wz = work[2, t]
            dwx = work[3, t]
            dwy = work[4, t]
            dwz = work[5, t]
            ax = work[6, t]
            ay = work[7, t]
            az = work[8, t]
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
            sv = qd[t, i]
            sa = qdd[t, i]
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
            work[o + 9, t] = fx
            work[o + 10, t] = fy
            work[o + 11, t] = fz
            work[o + 12, t] = (i00 * dwx + i01 * dwy + i02 * dwz + wy * hz - wz * hy
                               + gy * fz - gz * fy)
            work[o + 13, t] = (i10 * dwx + i11 * dwy + i12 * dwz + wz * hx - wx * hz
                               + gz * fx - gx * fz)
            work[o + 14, t] = (i20 * dwx + i21 * dwy + i22 * dwz + wx * hy - wy * hx
                               + gx * fy - gy * fx)
            work[0, t] = wx
            work[1, t] = wy
            work[2, t] = wz
            work[3, t] = dwx
            work[4, t] = dwy
            work[5, t] = dwz
            work[6, t] = ax
            work[7, t] = ay
            work[8, t] = az
    for i in range(n - 1, -1, -1):
        o = 15 + 15 * i
        px = table[i, C_P]
        py = table[i, C_P + 1]
        pz = table[i, C_P + 2]
        ex = table[i, C_AXIS]
        ey = table[i, C_AXIS + 1]
        ez = table[i, C_AXIS + 2]
        arm = table[i, C_ARMATURE]
        fv = table[i, C_FV]
        fc = table[i, C_FC]
        for t in range(n_t):
            fx = work[o + 9, t] + work[9, t]
            fy = work[o + 10, t] + work[10, t]
            fz = work[o + 11, t] + work[11, t]
            nx = work[o + 12, t] + work[12, t]
            ny = work[o + 13, t] + work[13, t]
            nz = work[o + 14, t] + work[14, t]
            tau = ex * nx + ey * ny + ez * nz + arm * qdd[t, i]
            if friction != FRICTION_OFF:
                sv = qd[t, i]
                if friction == FRICTION_GIVEN_SIGN:
                    sg = coulomb_sign[t, i]
                elif sv > 0.0:
                    sg = 1.0
                elif sv < 0.0:
                    sg = -1.0
                else:
                    sg = 0.0
                tau += fv * sv + fc * sg
            out[t, i] = tau
            # Force and moment on the parent, in the parent frame: R f, R n + p x (R f).
            r00 = work[o, t]
            r01 = work[o + 1, t]
            r02 = work[o + 2, t]
            r10 = work[o + 3, t]
            r11 = work[o + 4, t]
            r12 = work[o + 5, t]
            r20 = work[o + 6, t]
            r21 = work[o + 7, t]
            r22 = work[o + 8, t]
            gx = r00 * fx + r01 * fy + r02 * fz
            gy = r10 * fx + r11 * fy + r12 * fz
            gz = r20 * fx + r21 * fy + r22 * fz
            work[9, t] = gx
            work[10, t] = gy
            work[11, t] = gz
            work[12, t] = r00 * nx + r01 * ny + r02 * nz + py * gz - pz * gy
            work[13, t] = r10 * nx + r11 * ny + r12 * nz + pz * gx - px * gz
            work[14, t] = r20 * nx + r21 * ny + r22 * nz + px * gy - py * gx


@_jit
def point_kinematics_batch(table: np.ndarray, points: np.ndarray, q: np.ndarray,
                           qd: np.ndarray, pos_out: np.ndarray, vel_out: np.ndarray) -> None:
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
    """
    n_t = q.shape[0]
    n = table.shape[0]
    m = points.shape[0]
    # Rows 0-8: the rotation of the current joint from its parent; then 18 rows for the
    # universe and for every joint, in the world frame: rotation (9), origin (3), angular
    # velocity (3), origin velocity (3).
    work = np.empty((9 + 18 * (n + 1), n_t))
    for t in range(n_t):
        for k in range(9, 27):
            work[k, t] = 0.0
        work[9, t] = 1.0
        work[13, t] = 1.0
        work[17, t] = 1.0
    for i in range(n):
        _joint_rotations(table, i, q, work, ZERO)
        b = 9 + 18 * i  # the parent's rows
        o = b + 18  # this joint's rows
        px = table[i, C_P]
        py = table[i, C_P + 1]
        pz = table[i, C_P + 2]
        ex = table[i, C_AXIS]
        ey = table[i, C_AXIS + 1]
        ez = table[i, C_AXIS + 2]
        for t in range(n_t):
            r00 = work[b, t]
            r01 = work[b + 1, t]
            r02 = work[b + 2, t]
            r10 = work[b + 3, t]
            r11 = work[b + 4, t]
            r12 = work[b + 5, t]
            r20 = work[b + 6, t]
            r21 = work[b + 7, t]
            r22 = work[b + 8, t]
            wx = work[b + 12, t]
            wy = work[b + 13, t]
            wz = work[b + 14, t]
            # Lever from the parent origin to this origin, in world axes.
            lx = r00 * px + r01 * py + r02 * pz
            ly = r10 * px + r11 * py + r12 * pz
            lz = r20 * px + r21 * py + r22 * pz
            work[o + 9, t] = work[b + 9, t] + lx
            work[o + 10, t] = work[b + 10, t] + ly
            work[o + 11, t] = work[b + 11, t] + lz
            work[o + 15, t] = work[b + 15, t] + wy * lz - wz * ly
            work[o + 16, t] = work[b + 16, t] + wz * lx - wx * lz
            work[o + 17, t] = work[b + 17, t] + wx * ly - wy * lx
            c0 = work[0, t]
            c1 = work[1, t]
            c2 = work[2, t]
            c3 = work[3, t]
            c4 = work[4, t]
            c5 = work[5, t]
            c6 = work[6, t]
            c7 = work[7, t]
            c8 = work[8, t]
            n00 = r00 * c0 + r01 * c3 + r02 * c6
            n01 = r00 * c1 + r01 * c4 + r02 * c7
            n02 = r00 * c2 + r01 * c5 + r02 * c8
            n10 = r10 * c0 + r11 * c3 + r12 * c6
            n11 = r10 * c1 + r11 * c4 + r12 * c7
            n12 = r10 * c2 + r11 * c5 + r12 * c8
            n20 = r20 * c0 + r21 * c3 + r22 * c6
            n21 = r20 * c1 + r21 * c4 + r22 * c7
            n22 = r20 * c2 + r21 * c5 + r22 * c8
            work[o, t] = n00
            work[o + 1, t] = n01
            work[o + 2, t] = n02
            work[o + 3, t] = n10
            work[o + 4, t] = n11
            work[o + 5, t] = n12
            work[o + 6, t] = n20
            work[o + 7, t] = n21
            work[o + 8, t] = n22
            sv = qd[t, i]
            work[o + 12, t] = wx + (n00 * ex + n01 * ey + n02 * ez) * sv
            work[o + 13, t] = wy + (n10 * ex + n11 * ey + n12 * ez) * sv
            work[o + 14, t] = wz + (n20 * ex + n21 * ey + n22 * ez) * sv
    for k in range(m):
        j = int(points[k, 0])
        bx = points[k, 1]
        by = points[k, 2]
        bz = points[k, 3]
        if j < 0:
            # Fixed to the universe (the world frame): the offset is the position.
            for t in range(n_t):
                pos_out[t, k, 0] = bx
                pos_out[t, k, 1] = by
                pos_out[t, k, 2] = bz
                vel_out[t, k, 0] = 0.0
                vel_out[t, k, 1] = 0.0
                vel_out[t, k, 2] = 0.0
            continue
        o = 9 + 18 * (j + 1)
        for t in range(n_t):
            lx = work[o, t] * bx + work[o + 1, t] * by + work[o + 2, t] * bz
            ly = work[o + 3, t] * bx + work[o + 4, t] * by + work[o + 5, t] * bz
            lz = work[o + 6, t] * bx + work[o + 7, t] * by + work[o + 8, t] * bz
            wx = work[o + 12, t]
            wy = work[o + 13, t]
            wz = work[o + 14, t]
            pos_out[t, k, 0] = work[o + 9, t] + lx
            pos_out[t, k, 1] = work[o + 10, t] + ly
            pos_out[t, k, 2] = work[o + 11, t] + lz
            vel_out[t, k, 0] = work[o + 15, t] + wy * lz - wz * ly
            vel_out[t, k, 1] = work[o + 16, t] + wz * lx - wx * lz
            vel_out[t, k, 2] = work[o + 17, t] + wx * ly - wy * lx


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
    rnea_batch(table, np.zeros(3), x, x, x, x, FRICTION_OFF, np.empty((1, 1)))
    points = np.zeros((1, 4))
    point_kinematics_batch(table, points, x, x, np.empty((1, 1, 3)), np.empty((1, 1, 3)))
