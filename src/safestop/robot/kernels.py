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
NCOL = 32

AXIS_X, AXIS_Y, AXIS_Z, AXIS_GENERAL = 0, 1, 2, 3

#: ``friction`` argument of :func:`rnea_batch`.
FRICTION_OFF, FRICTION_GIVEN_SIGN, FRICTION_SIGN_QD = 0, 1, 2

# Point table (one row per point frame): column 0 the parent joint index (-1 = universe)
# stored as a float, columns 1:4 the frame origin in that joint's frame.


def _jit(fn):
    """``njit`` with the project's options, or the plain function without Numba."""
    if _njit is None:
        return fn
    # nogil: the kernels touch no Python objects, so threaded callers can run them in parallel.
    return _njit(cache=True, fastmath=False, nogil=True)(fn)


@_jit
def _joint_rotation(row: np.ndarray, c: float, s: float, out: np.ndarray) -> None:
    """Write R_placement @ Rot(axis, q) (row-major, 9 values) into ``out``.

    ``c``, ``s`` are cos(q), sin(q). For a coordinate axis k the rotation mixes only the
    two other columns of the placement, 12 multiplications instead of 27 plus Rodrigues.
    """
    kind = int(row[C_KIND])
    if kind != AXIS_GENERAL:
        k = kind
        ki = (k + 1) % 3
        kj = (k + 2) % 3
        for r in range(3):
            ri = row[C_R + 3 * r + ki]
            rj = row[C_R + 3 * r + kj]
            out[3 * r + k] = row[C_R + 3 * r + k]
            out[3 * r + ki] = c * ri + s * rj
            out[3 * r + kj] = c * rj - s * ri
        return
    ax = row[C_AXIS]
    ay = row[C_AXIS + 1]
    az = row[C_AXIS + 2]
    t = 1.0 - c
    # Rodrigues: Rot = c I + s [a]x + (1 - c) a a^T
    m00 = c + t * ax * ax
    m01 = t * ax * ay - s * az
    m02 = t * ax * az + s * ay
    m10 = t * ay * ax + s * az
    m11 = c + t * ay * ay
    m12 = t * ay * az - s * ax
    m20 = t * az * ax - s * ay
    m21 = t * az * ay + s * ax
    m22 = c + t * az * az
    for r in range(3):
        p0 = row[C_R + 3 * r]
        p1 = row[C_R + 3 * r + 1]
        p2 = row[C_R + 3 * r + 2]
        out[3 * r] = p0 * m00 + p1 * m10 + p2 * m20
        out[3 * r + 1] = p0 * m01 + p1 * m11 + p2 * m21
        out[3 * r + 2] = p0 * m02 + p1 * m12 + p2 * m22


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
    n_t = q.shape[0]
    n = table.shape[0]
    # Per joint: the rotation parent -> joint (9), the force (3) and the moment about the
    # joint origin (3) of the joint's own body; allocated once per call, not per state.
    work = np.empty((n, 15))
    for t in range(n_t):
        # Parent (universe) state: at rest, accelerating upward at -gravity.
        wx = 0.0
        wy = 0.0
        wz = 0.0
        dwx = 0.0
        dwy = 0.0
        dwz = 0.0
        ax = -gravity[0]
        ay = -gravity[1]
        az = -gravity[2]
        for i in range(n):
            row = table[i]
            wk = work[i]
            qi = q[t, i]
            _joint_rotation(row, math.cos(qi), math.sin(qi), wk)
            px = row[C_P]
            py = row[C_P + 1]
            pz = row[C_P + 2]
            # Acceleration of this joint's origin, in the parent frame.
            cx = wy * pz - wz * py
            cy = wz * px - wx * pz
            cz = wx * py - wy * px
            ux = ax + dwy * pz - dwz * py + wy * cz - wz * cy
            uy = ay + dwz * px - dwx * pz + wz * cx - wx * cz
            uz = az + dwx * py - dwy * px + wx * cy - wy * cx
            r00 = wk[0]
            r01 = wk[1]
            r02 = wk[2]
            r10 = wk[3]
            r11 = wk[4]
            r12 = wk[5]
            r20 = wk[6]
            r21 = wk[7]
            r22 = wk[8]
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
            ex = row[C_AXIS]
            ey = row[C_AXIS + 1]
            ez = row[C_AXIS + 2]
            sv = qd[t, i]
            sa = qdd[t, i]
            # w = R^T w_p + e qd;  dw = R^T dw_p + e qdd + (R^T w_p) x e qd
            wx = vx + ex * sv
            wy = vy + ey * sv
            wz = vz + ez * sv
            dwx = ddx + ex * sa + (vy * ez - vz * ey) * sv
            dwy = ddy + ey * sa + (vz * ex - vx * ez) * sv
            dwz = ddz + ez * sa + (vx * ey - vy * ex) * sv
            # Acceleration of the centre of mass.
            mass = row[C_MASS]
            gx = row[C_COM]
            gy = row[C_COM + 1]
            gz = row[C_COM + 2]
            cx = wy * gz - wz * gy
            cy = wz * gx - wx * gz
            cz = wx * gy - wy * gx
            fx = mass * (ax + dwy * gz - dwz * gy + wy * cz - wz * cy)
            fy = mass * (ay + dwz * gx - dwx * gz + wz * cx - wx * cz)
            fz = mass * (az + dwx * gy - dwy * gx + wx * cy - wy * cx)
            # Euler: N = I dw + w x (I w), then the moment about the joint origin N + c x F.
            i00 = row[C_INERTIA]
            i01 = row[C_INERTIA + 1]
            i02 = row[C_INERTIA + 2]
            i10 = row[C_INERTIA + 3]
            i11 = row[C_INERTIA + 4]
            i12 = row[C_INERTIA + 5]
            i20 = row[C_INERTIA + 6]
            i21 = row[C_INERTIA + 7]
            i22 = row[C_INERTIA + 8]
            hx = i00 * wx + i01 * wy + i02 * wz
            hy = i10 * wx + i11 * wy + i12 * wz
            hz = i20 * wx + i21 * wy + i22 * wz
            wk[9] = fx
            wk[10] = fy
            wk[11] = fz
            wk[12] = i00 * dwx + i01 * dwy + i02 * dwz + wy * hz - wz * hy + gy * fz - gz * fy
            wk[13] = i10 * dwx + i11 * dwy + i12 * dwz + wz * hx - wx * hz + gz * fx - gx * fz
            wk[14] = i20 * dwx + i21 * dwy + i22 * dwz + wx * hy - wy * hx + gx * fy - gy * fx
        # Backward pass; (gx, gy, gz), (hx, hy, hz): force and moment that the child exerts,
        # already in this joint's frame.
        gx = 0.0
        gy = 0.0
        gz = 0.0
        hx = 0.0
        hy = 0.0
        hz = 0.0
        for i in range(n - 1, -1, -1):
            row = table[i]
            wk = work[i]
            fx = wk[9] + gx
            fy = wk[10] + gy
            fz = wk[11] + gz
            nx = wk[12] + hx
            ny = wk[13] + hy
            nz = wk[14] + hz
            sa = qdd[t, i]
            tau = row[C_AXIS] * nx + row[C_AXIS + 1] * ny + row[C_AXIS + 2] * nz
            tau += row[C_ARMATURE] * sa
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
                tau += row[C_FV] * sv + row[C_FC] * sg
            out[t, i] = tau
            # Force and moment on the parent, in the parent frame: R f, R n + p x (R f).
            px = row[C_P]
            py = row[C_P + 1]
            pz = row[C_P + 2]
            gx = wk[0] * fx + wk[1] * fy + wk[2] * fz
            gy = wk[3] * fx + wk[4] * fy + wk[5] * fz
            gz = wk[6] * fx + wk[7] * fy + wk[8] * fz
            hx = wk[0] * nx + wk[1] * ny + wk[2] * nz + py * gz - pz * gy
            hy = wk[3] * nx + wk[4] * ny + wk[5] * nz + pz * gx - px * gz
            hz = wk[6] * nx + wk[7] * ny + wk[8] * nz + px * gy - py * gx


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
    # Per joint, in the world frame: rotation (9), origin (3), angular velocity (3),
    # origin velocity (3). rc holds the parent -> joint rotation.
    work = np.empty((n, 18))
    rc = np.empty(9)
    for t in range(n_t):
        # Parent (universe) state.
        r00 = 1.0
        r01 = 0.0
        r02 = 0.0
        r10 = 0.0
        r11 = 1.0
        r12 = 0.0
        r20 = 0.0
        r21 = 0.0
        r22 = 1.0
        ox = 0.0
        oy = 0.0
        oz = 0.0
        wx = 0.0
        wy = 0.0
        wz = 0.0
        vx = 0.0
        vy = 0.0
        vz = 0.0
        for i in range(n):
            row = table[i]
            wk = work[i]
            qi = q[t, i]
            _joint_rotation(row, math.cos(qi), math.sin(qi), rc)
            # Lever from the parent origin to this origin, in world axes.
            px = row[C_P]
            py = row[C_P + 1]
            pz = row[C_P + 2]
            lx = r00 * px + r01 * py + r02 * pz
            ly = r10 * px + r11 * py + r12 * pz
            lz = r20 * px + r21 * py + r22 * pz
            vx += wy * lz - wz * ly
            vy += wz * lx - wx * lz
            vz += wx * ly - wy * lx
            ox += lx
            oy += ly
            oz += lz
            n00 = r00 * rc[0] + r01 * rc[3] + r02 * rc[6]
            n01 = r00 * rc[1] + r01 * rc[4] + r02 * rc[7]
            n02 = r00 * rc[2] + r01 * rc[5] + r02 * rc[8]
            n10 = r10 * rc[0] + r11 * rc[3] + r12 * rc[6]
            n11 = r10 * rc[1] + r11 * rc[4] + r12 * rc[7]
            n12 = r10 * rc[2] + r11 * rc[5] + r12 * rc[8]
            n20 = r20 * rc[0] + r21 * rc[3] + r22 * rc[6]
            n21 = r20 * rc[1] + r21 * rc[4] + r22 * rc[7]
            n22 = r20 * rc[2] + r21 * rc[5] + r22 * rc[8]
            r00 = n00
            r01 = n01
            r02 = n02
            r10 = n10
            r11 = n11
            r12 = n12
            r20 = n20
            r21 = n21
            r22 = n22
            ex = row[C_AXIS]
            ey = row[C_AXIS + 1]
            ez = row[C_AXIS + 2]
            sv = qd[t, i]
            wx += (r00 * ex + r01 * ey + r02 * ez) * sv
            wy += (r10 * ex + r11 * ey + r12 * ez) * sv
            wz += (r20 * ex + r21 * ey + r22 * ez) * sv
            wk[0] = r00
            wk[1] = r01
            wk[2] = r02
            wk[3] = r10
            wk[4] = r11
            wk[5] = r12
            wk[6] = r20
            wk[7] = r21
            wk[8] = r22
            wk[9] = ox
            wk[10] = oy
            wk[11] = oz
            wk[12] = wx
            wk[13] = wy
            wk[14] = wz
            wk[15] = vx
            wk[16] = vy
            wk[17] = vz
        for k in range(m):
            j = int(points[k, 0])
            bx = points[k, 1]
            by = points[k, 2]
            bz = points[k, 3]
            if j < 0:
                # Fixed to the universe (the world frame): the offset is the position.
                pos_out[t, k, 0] = bx
                pos_out[t, k, 1] = by
                pos_out[t, k, 2] = bz
                vel_out[t, k, 0] = 0.0
                vel_out[t, k, 1] = 0.0
                vel_out[t, k, 2] = 0.0
                continue
            wk = work[j]
            lx = wk[0] * bx + wk[1] * by + wk[2] * bz
            ly = wk[3] * bx + wk[4] * by + wk[5] * bz
            lz = wk[6] * bx + wk[7] * by + wk[8] * bz
            pos_out[t, k, 0] = wk[9] + lx
            pos_out[t, k, 1] = wk[10] + ly
            pos_out[t, k, 2] = wk[11] + lz
            vel_out[t, k, 0] = wk[15] + wk[13] * lz - wk[14] * ly
            vel_out[t, k, 1] = wk[16] + wk[14] * lx - wk[12] * lz
            vel_out[t, k, 2] = wk[17] + wk[12] * ly - wk[13] * lx


def warmup() -> None:
    """Compile (or load from Numba's cache) both kernels for C-contiguous float64 input.

    Optional: the kernels also compile lazily on first call; this moves that cost (about a
    second the first time, milliseconds from the cache) out of a control loop.
    """
    table = np.zeros((1, NCOL))
    table[0, C_R] = table[0, C_R + 4] = table[0, C_R + 8] = 1.0
    table[0, C_AXIS + 2] = 1.0
    table[0, C_KIND] = AXIS_Z
    x = np.zeros((1, 1))
    rnea_batch(table, np.zeros(3), x, x, x, x, FRICTION_OFF, np.empty((1, 1)))
    points = np.zeros((1, 4))
    point_kinematics_batch(table, points, x, x, np.empty((1, 1, 3)), np.empty((1, 1, 3)))
