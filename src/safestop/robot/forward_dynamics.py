"""Compiled forward dynamics and computed-torque control of a serial chain, one state at a time.

The simulated robot of :mod:`safestop.simulation.plant` integrates ``pinocchio.aba`` under a
computed-torque controller built on ``pinocchio.rnea``. From Python each Pinocchio call
costs about a microsecond of call overhead, and a compiled simulation loop cannot call
Pinocchio at all. The functions here compute the same quantities from the flat joint table
of :class:`~safestop.robot.chain.SerialChain` (``chain._table``, ``chain.gravity``):

- :func:`aba`: Featherstone's articulated-body algorithm, qdd = FD(q, qd, tau), with the
  rotor armature on the joint-space diagonal as Pinocchio adds it;
- :func:`computed_torque`: the controller's RNEA feed-forward plus PD, friction and
  saturation (:meth:`ComputedTorqueController.torque`);
- :func:`plant_step`: the plant's semi-implicit Euler sub-steps (:meth:`Plant.step`).

They are ``njit`` functions (callable from other ``njit`` code); the caller passes a work array
from :func:`aba_workspace` and the outputs, and none of them allocates. :func:`computed_torque`
takes its inverse dynamics from ``kernels.rnea_batch_into``. With Numba missing or disabled
(``SAFESTOP_NO_NUMBA=1``) they are the same code as plain, slow Python.

Frames and spatial vectors follow Featherstone, in each joint's (link's) frame: motion
(w, v) and force (n, f), angular part first, referred to the joint origin.
"""

from __future__ import annotations

import math

import numpy as np

from safestop.numba_support import ONE, optional_njit
from safestop.robot.kernels import (
    AXIS_GENERAL,
    C_ARMATURE,
    C_AXIS,
    C_COM,
    C_FC,
    C_FV,
    C_INERTIA,
    C_KIND,
    C_MASS,
    C_P,
    C_R,
    C_RP,
    C_RQ,
    C_RU,
    FRICTION_OFF,
    SINCOS_LIBRARY,
    rnea_batch_into,
    rnea_workspace_size,
)

__all__ = ["NUMBA_ENABLED", "aba", "aba_workspace", "computed_torque", "plant_step", "warmup"]

_njit = optional_njit()

#: True when the functions of this module are compiled (Numba present and not disabled).
NUMBA_ENABLED = _njit is not None


def _jit(fn=None, **options):
    """``njit`` with the project's options and ``options``, or the plain function without Numba
    (``@_jit(_nrt=False)``: no reference counting, for a kernel that allocates nothing; see
    :func:`safestop.robot.kernels._jit`)."""
    if fn is None:
        return lambda f: _jit(f, **options)
    if _njit is None:
        return fn
    # nogil: no Python objects are touched, so threaded callers can run in parallel.
    return _njit(cache=True, fastmath=False, nogil=True, **options)(fn)


# --- work array layout: LW entries per joint, then scratch -------------------------------
_W_R = 0  #: R_placement Rot(axis, q): child axes in parent axes, row-major 3x3
_W_V = 9  #: spatial velocity (6)
_W_C = 15  #: velocity-product acceleration v x S qd (6)
_W_IA = 21  #: articulated-body inertia, row-major 6x6
_W_PA = 57  #: articulated bias force (6)
_W_U = 63  #: IA S (6)
_W_D = 69  #: S^T IA S + armature
_W_UU = 70  #: tau - S^T pA
_W_A = 71  #: spatial acceleration, gravity included (6)
_LW = 77
_SCRATCH = 54  #: the inertia transform: the rotated blocks A, B, C at 0, 9, 18, and B' at 36


@_jit
def aba_workspace(n: int) -> np.ndarray:
    """The work array that :func:`aba`, :func:`computed_torque` and :func:`plant_step` need.

    Parameters
    ----------
    n
        Number of joints.

    Returns
    -------
    numpy.ndarray
        float64 zeros, long enough for the ABA (77 per joint and 54 of scratch) and for
        :func:`computed_torque` (n and the RNEA's work array); its contents between calls
        are meaningless. An ``njit`` function too, so that a compiled loop can make its own.
    """
    return np.zeros(max(n * _LW + _SCRATCH, n + rnea_workspace_size(n)))


@_jit(_nrt=False, inline="always")
def _rotation(table: np.ndarray, i: int, qi: float, work: np.ndarray, o: int) -> None:
    """Write R_placement Rot(axis_i, qi) of joint ``i`` into ``work[o:o + 9]`` (row-major).

    The same arithmetic as ``kernels._joint_rotations`` for one state: for a coordinate
    axis only the two other columns of the placement mix, a general axis takes Rodrigues.
    The sine and cosine are the C library's: the plant is the simulated world, one state per
    call, where the batched kernels' vectorisable ``trig.sincos`` (within 1 ulp) gains little.
    """
    kind = int(table[i, C_KIND])
    c = math.cos(qi)
    s = math.sin(qi)
    if kind != AXIS_GENERAL:
        k0 = kind
        k1 = (kind + 1) % 3
        k2 = (kind + 2) % 3
        for r in range(3):
            b = table[i, C_R + 3 * r + k1]
            d = table[i, C_R + 3 * r + k2]
            work[o + 3 * r + k0] = table[i, C_R + 3 * r + k0]
            work[o + 3 * r + k1] = c * b + s * d
            work[o + 3 * r + k2] = c * d - s * b
    else:
        for k in range(9):
            work[o + k] = c * table[i, C_RP + k] + s * table[i, C_RQ + k] + table[i, C_RU + k]


@_jit(_nrt=False, inline="always")
def _load6(work: np.ndarray, o: int) -> tuple:
    """The six entries of the spatial vector at ``work[o]``."""
    return work[o], work[o + 1], work[o + 2], work[o + 3], work[o + 4], work[o + 5]


@_jit(_nrt=False, inline="always")
def _load3x3(work: np.ndarray, o: int, stride: int) -> tuple:
    """The nine entries of the 3x3 block at ``work[o]`` whose rows are ``stride`` apart, row by row."""
    o1 = o + stride
    o2 = o1 + stride
    return (work[o], work[o + 1], work[o + 2], work[o1], work[o1 + 1], work[o1 + 2], work[o2], work[o2 + 1],
            work[o2 + 2])


@_jit(_nrt=False, inline="always")
def _rotate_block(work: np.ndarray, r: int, src: int, src_stride: int, dst: int) -> None:
    """``work[dst]`` (3x3, row-major) = R M R^T for the 3x3 block M at ``work[src]``.

    M's rows are ``src_stride`` apart (a block of a row-major 6x6 has stride 6); R is the
    row-major 3x3 at ``work[r]``. R, M and R M live in locals, which no store into ``work``
    can alias, so LLVM keeps them in registers: 10 % off an ABA. Each entry is the sum over k
    in order from 0.0, as a loop ``acc = 0.0; acc += ...`` makes it: the same bits.
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _load3x3(work, r, 3)
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = _load3x3(work, src, src_stride)
    # T = R M, each entry summed over k in order from 0.0, as the loop did.
    t00 = 0.0 + r00 * m00 + r01 * m10 + r02 * m20
    t01 = 0.0 + r00 * m01 + r01 * m11 + r02 * m21
    t02 = 0.0 + r00 * m02 + r01 * m12 + r02 * m22
    t10 = 0.0 + r10 * m00 + r11 * m10 + r12 * m20
    t11 = 0.0 + r10 * m01 + r11 * m11 + r12 * m21
    t12 = 0.0 + r10 * m02 + r11 * m12 + r12 * m22
    t20 = 0.0 + r20 * m00 + r21 * m10 + r22 * m20
    t21 = 0.0 + r20 * m01 + r21 * m11 + r22 * m21
    t22 = 0.0 + r20 * m02 + r21 * m12 + r22 * m22
    work[dst] = 0.0 + t00 * r00 + t01 * r01 + t02 * r02
    work[dst + 1] = 0.0 + t00 * r10 + t01 * r11 + t02 * r12
    work[dst + 2] = 0.0 + t00 * r20 + t01 * r21 + t02 * r22
    work[dst + 3] = 0.0 + t10 * r00 + t11 * r01 + t12 * r02
    work[dst + 4] = 0.0 + t10 * r10 + t11 * r11 + t12 * r12
    work[dst + 5] = 0.0 + t10 * r20 + t11 * r21 + t12 * r22
    work[dst + 6] = 0.0 + t20 * r00 + t21 * r01 + t22 * r02
    work[dst + 7] = 0.0 + t20 * r10 + t21 * r11 + t22 * r12
    work[dst + 8] = 0.0 + t20 * r20 + t21 * r21 + t22 * r22


@_jit(_nrt=False)
def aba(table: np.ndarray, gravity: np.ndarray, q: np.ndarray, qd: np.ndarray,
        tau: np.ndarray, work: np.ndarray, qdd_out: np.ndarray) -> None:
    """Joint accelerations of the chain under joint torques ``tau``, written into ``qdd_out``.

    Featherstone's articulated-body algorithm, as ``pinocchio.aba``: no friction, the
    armature added to each joint's S^T IA S, gravity as an upward acceleration of the base.

    Parameters
    ----------
    table
        (n, NCOL) joint table of :class:`~safestop.robot.chain.SerialChain` (``_table``).
    gravity
        (3,) gravity acceleration in the world frame (``SerialChain.gravity``).
    q, qd, tau
        (n,) joint positions, velocities and torques.
    work
        Work array from :func:`aba_workspace` (overwritten).
    qdd_out
        (n,) output accelerations. It may be ``tau`` itself (every torque is read before the
        first acceleration is written), not ``q`` or ``qd``.
    """
    n = table.shape[0]
    s0 = n * _LW  # scratch
    # Pass 1, root to tip: velocities, velocity products, rigid-body inertias and bias forces.
    wpx = 0.0
    wpy = 0.0
    wpz = 0.0
    vpx = 0.0
    vpy = 0.0
    vpz = 0.0
    for i in range(n):
        b = i * _LW
        _rotation(table, i, q[i], work, b + _W_R)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _load3x3(work, b, 3)
        px = table[i, C_P]
        py = table[i, C_P + 1]
        pz = table[i, C_P + 2]
        ex = table[i, C_AXIS]
        ey = table[i, C_AXIS + 1]
        ez = table[i, C_AXIS + 2]
        sv = qd[i]
        # v_i = X_i v_parent + S qd: the parent's motion at this origin, into this frame.
        ux = vpx + wpy * pz - wpz * py
        uy = vpy + wpz * px - wpx * pz
        uz = vpz + wpx * py - wpy * px
        vx = r00 * ux + r10 * uy + r20 * uz
        vy = r01 * ux + r11 * uy + r21 * uz
        vz = r02 * ux + r12 * uy + r22 * uz
        tx = r00 * wpx + r10 * wpy + r20 * wpz
        ty = r01 * wpx + r11 * wpy + r21 * wpz
        tz = r02 * wpx + r12 * wpy + r22 * wpz
        wx = tx + ex * sv
        wy = ty + ey * sv
        wz = tz + ez * sv
        work[b + _W_V] = wx
        work[b + _W_V + 1] = wy
        work[b + _W_V + 2] = wz
        work[b + _W_V + 3] = vx
        work[b + _W_V + 4] = vy
        work[b + _W_V + 5] = vz
        # c = v x (S qd) = (w x e qd, v x e qd).
        work[b + _W_C] = (wy * ez - wz * ey) * sv
        work[b + _W_C + 1] = (wz * ex - wx * ez) * sv
        work[b + _W_C + 2] = (wx * ey - wy * ex) * sv
        work[b + _W_C + 3] = (vy * ez - vz * ey) * sv
        work[b + _W_C + 4] = (vz * ex - vx * ez) * sv
        work[b + _W_C + 5] = (vx * ey - vy * ex) * sv
        # Rigid-body inertia at the origin: [[Ic + m gx gx^T, m gx], [m gx^T, m 1]].
        m = table[i, C_MASS]
        gx = table[i, C_COM]
        gy = table[i, C_COM + 1]
        gz = table[i, C_COM + 2]
        ia = b + _W_IA
        # m gx gx^T = m (|g|^2 1 - g g^T)
        g2 = gx * gx + gy * gy + gz * gz
        gg = (gx, gy, gz)
        for r in range(3):
            for k in range(3):
                val = table[i, C_INERTIA + 3 * r + k] - m * gg[r] * gg[k]
                if r == k:
                    val += m * g2
                work[ia + 6 * r + k] = val
                work[ia + 6 * (r + 3) + 3 + k] = m if r == k else 0.0
        # m gx (upper right) and its transpose m gx^T (lower left).
        work[ia + 3] = 0.0
        work[ia + 4] = -m * gz
        work[ia + 5] = m * gy
        work[ia + 6 + 3] = m * gz
        work[ia + 6 + 4] = 0.0
        work[ia + 6 + 5] = -m * gx
        work[ia + 12 + 3] = -m * gy
        work[ia + 12 + 4] = m * gx
        work[ia + 12 + 5] = 0.0
        for r in range(3):
            for k in range(3):
                work[ia + 6 * (r + 3) + k] = work[ia + 6 * k + 3 + r]
        # Bias force pA = v x* (Y v): momentum h = (Ic w + g x l, l), l = m (v + w x g).
        lx = m * (vx + wy * gz - wz * gy)
        ly = m * (vy + wz * gx - wx * gz)
        lz = m * (vz + wx * gy - wy * gx)
        i00 = table[i, C_INERTIA]
        i01 = table[i, C_INERTIA + 1]
        i02 = table[i, C_INERTIA + 2]
        i10 = table[i, C_INERTIA + 3]
        i11 = table[i, C_INERTIA + 4]
        i12 = table[i, C_INERTIA + 5]
        i20 = table[i, C_INERTIA + 6]
        i21 = table[i, C_INERTIA + 7]
        i22 = table[i, C_INERTIA + 8]
        hx = i00 * wx + i01 * wy + i02 * wz + gy * lz - gz * ly
        hy = i10 * wx + i11 * wy + i12 * wz + gz * lx - gx * lz
        hz = i20 * wx + i21 * wy + i22 * wz + gx * ly - gy * lx
        pa = b + _W_PA
        work[pa] = wy * hz - wz * hy + vy * lz - vz * ly
        work[pa + 1] = wz * hx - wx * hz + vz * lx - vx * lz
        work[pa + 2] = wx * hy - wy * hx + vx * ly - vy * lx
        work[pa + 3] = wy * lz - wz * ly
        work[pa + 4] = wz * lx - wx * lz
        work[pa + 5] = wx * ly - wy * lx
        wpx = wx
        wpy = wy
        wpz = wz
        vpx = vx
        vpy = vy
        vpz = vz
    # Pass 2, tip to root: articulated inertias and bias forces, handed to the parent.
    for i in range(n - 1, -1, -1):
        b = i * _LW
        ia = b + _W_IA
        pa = b + _W_PA
        ex = table[i, C_AXIS]
        ey = table[i, C_AXIS + 1]
        ez = table[i, C_AXIS + 2]
        for r in range(6):
            work[b + _W_U + r] = (work[ia + 6 * r] * ex + work[ia + 6 * r + 1] * ey
                                  + work[ia + 6 * r + 2] * ez)
        d = (ex * work[b + _W_U] + ey * work[b + _W_U + 1] + ez * work[b + _W_U + 2]
             + table[i, C_ARMATURE])
        u = tau[i] - (ex * work[pa] + ey * work[pa + 1] + ez * work[pa + 2])
        work[b + _W_D] = d
        work[b + _W_UU] = u
        if i == 0:
            break
        # Ia = IA - U U^T / D and pa = pA + Ia c + U u / D, in place.
        inv_d = 1.0 / d
        # U and c in locals: the stores into Ia cannot alias them, so LLVM keeps them in
        # registers (the same operations in the same order).
        u0, u1, u2, u3, u4, u5 = _load6(work, b + _W_U)
        c0, c1, c2, c3, c4, c5 = _load6(work, b + _W_C)
        uu = (u0, u1, u2, u3, u4, u5)
        for r in range(6):
            ur = uu[r] * inv_d
            o = ia + 6 * r
            work[o] -= ur * u0
            work[o + 1] -= ur * u1
            work[o + 2] -= ur * u2
            work[o + 3] -= ur * u3
            work[o + 4] -= ur * u4
            work[o + 5] -= ur * u5
        for r in range(6):
            o = ia + 6 * r
            acc = uu[r] * (u * inv_d)
            acc += work[o] * c0
            acc += work[o + 1] * c1
            acc += work[o + 2] * c2
            acc += work[o + 3] * c3
            acc += work[o + 4] * c4
            acc += work[o + 5] * c5
            work[pa + r] += acc
        # Into the parent frame: rotate the blocks A, B, C of Ia = [[A, B], [B^T, C]] by R,
        # then move the reference point from this origin to the parent's (lever p):
        # A' = A + px B^T - B' px, B' = B + px C, C' = C.
        ra = s0
        rb = s0 + 9
        rc = s0 + 18
        _rotate_block(work, b + _W_R, ia, 6, ra)
        _rotate_block(work, b + _W_R, ia + 3, 6, rb)
        _rotate_block(work, b + _W_R, ia + 21, 6, rc)
        px = table[i, C_P]
        py = table[i, C_P + 1]
        pz = table[i, C_P + 2]
        # rows of [p]x
        sk = (0.0, -pz, py, pz, 0.0, -px, -py, px, 0.0)
        bp = s0 + 36  # B'
        for r in range(3):
            for k in range(3):
                acc = work[rb + 3 * r + k]
                for j in range(3):
                    acc += sk[3 * r + j] * work[rc + 3 * j + k]
                work[bp + 3 * r + k] = acc
        pb = (i - 1) * _LW
        pia = pb + _W_IA
        for r in range(3):
            for k in range(3):
                acc = work[ra + 3 * r + k]
                for j in range(3):
                    # px B^T: sk[r, j] B[k, j];  B' px: B'[r, j] sk[j, k]
                    acc += sk[3 * r + j] * work[rb + 3 * k + j] - work[bp + 3 * r + j] * sk[3 * j + k]
                work[pia + 6 * r + k] += acc
                work[pia + 6 * r + 3 + k] += work[bp + 3 * r + k]
                work[pia + 6 * (k + 3) + r] += work[bp + 3 * r + k]
                work[pia + 6 * (r + 3) + 3 + k] += work[rc + 3 * r + k]
        # Force into the parent frame: f' = R f, n' = R n + p x f'.
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _load3x3(work, b, 3)
        nx, ny, nz, fx, fy, fz = _load6(work, pa)
        gx = r00 * fx + r01 * fy + r02 * fz
        gy = r10 * fx + r11 * fy + r12 * fz
        gz = r20 * fx + r21 * fy + r22 * fz
        ppa = pb + _W_PA
        work[ppa] += r00 * nx + r01 * ny + r02 * nz + py * gz - pz * gy
        work[ppa + 1] += r10 * nx + r11 * ny + r12 * nz + pz * gx - px * gz
        work[ppa + 2] += r20 * nx + r21 * ny + r22 * nz + px * gy - py * gx
        work[ppa + 3] += gx
        work[ppa + 4] += gy
        work[ppa + 5] += gz
    # Pass 3, root to tip: accelerations, the base accelerating upward at -gravity.
    awx = 0.0
    awy = 0.0
    awz = 0.0
    avx = -gravity[0]
    avy = -gravity[1]
    avz = -gravity[2]
    for i in range(n):
        b = i * _LW
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _load3x3(work, b, 3)
        px = table[i, C_P]
        py = table[i, C_P + 1]
        pz = table[i, C_P + 2]
        ux = avx + awy * pz - awz * py
        uy = avy + awz * px - awx * pz
        uz = avz + awx * py - awy * px
        cb = b + _W_C
        a0 = r00 * awx + r10 * awy + r20 * awz + work[cb]
        a1 = r01 * awx + r11 * awy + r21 * awz + work[cb + 1]
        a2 = r02 * awx + r12 * awy + r22 * awz + work[cb + 2]
        a3 = r00 * ux + r10 * uy + r20 * uz + work[cb + 3]
        a4 = r01 * ux + r11 * uy + r21 * uz + work[cb + 4]
        a5 = r02 * ux + r12 * uy + r22 * uz + work[cb + 5]
        ub = b + _W_U
        ua = (work[ub] * a0 + work[ub + 1] * a1 + work[ub + 2] * a2 + work[ub + 3] * a3
              + work[ub + 4] * a4 + work[ub + 5] * a5)
        qdd = (work[b + _W_UU] - ua) / work[b + _W_D]
        qdd_out[i] = qdd
        awx = a0 + table[i, C_AXIS] * qdd
        awy = a1 + table[i, C_AXIS + 1] * qdd
        awz = a2 + table[i, C_AXIS + 2] * qdd
        avx = a3
        avy = a4
        avz = a5
        work[b + _W_A] = awx
        work[b + _W_A + 1] = awy
        work[b + _W_A + 2] = awz
        work[b + _W_A + 3] = avx
        work[b + _W_A + 4] = avy
        work[b + _W_A + 5] = avz


@_jit(_nrt=False)
def computed_torque(table: np.ndarray, gravity: np.ndarray, q: np.ndarray, qd: np.ndarray,
                    q_ref: np.ndarray, qd_ref: np.ndarray, qdd_ref: np.ndarray, kp: float,
                    kd: float, tau_max: np.ndarray, inv_smoothing: float, work: np.ndarray,
                    tau_out: np.ndarray, sat_out: np.ndarray) -> int:
    """The computed-torque command, as :meth:`ComputedTorqueController.torque`.

    tau = RNEA(q, qd, qdd_ref + kp (q_ref - q) + kd (qd_ref - qd)) + fv qd
    + fc clip(qd inv_smoothing, -1, 1), then clipped to [-tau_max, tau_max].

    Parameters
    ----------
    table, gravity
        The controller's chain (``SerialChain._table``, ``SerialChain.gravity``); its
        friction columns C_FV, C_FC give the friction (zeros for a frictionless chain).
    q, qd
        (n,) measured state.
    q_ref, qd_ref, qdd_ref
        (n,) reference.
    kp, kd
        PD gains [1/s^2], [1/s].
    tau_max
        (n,) torque limits.
    inv_smoothing
        1 / the Coulomb smoothing speed [s/rad].
    work
        Work array from :func:`aba_workspace`.
    tau_out
        (n,) output: the saturated torque (not one of the inputs).
    sat_out
        (n,) boolean output: |unsaturated torque| > tau_max.

    Returns
    -------
    int
        The number of saturated joints.
    """
    n = table.shape[0]
    # The reference acceleration, in the NumPy controller's order ((qdd_ref + kp e) + kd e_dot),
    # then kernels.rnea_batch's RNEA without friction; both in the work array (free between calls).
    acc = work[:n]
    for i in range(n):
        acc[i] = qdd_ref[i] + kp * (q_ref[i] - q[i]) + kd * (qd_ref[i] - qd[i])
    rnea_batch_into(table, gravity, q.reshape(1, n), qd.reshape(1, n), acc.reshape(1, n), acc.reshape(1, n),
                    FRICTION_OFF, tau_out.reshape(1, n), work[n:n + rnea_workspace_size(n)], ONE, SINCOS_LIBRARY)
    n_sat = 0
    for i in range(n):
        sv = qd[i]
        s = min(max(sv * inv_smoothing, -1.0), 1.0)
        t = tau_out[i] + (table[i, C_FV] * sv + table[i, C_FC] * s)
        lim = tau_max[i]
        if abs(t) > lim:
            sat_out[i] = True
            n_sat += 1
            t = lim if t > 0.0 else -lim
        else:
            sat_out[i] = False
        tau_out[i] = t
    return n_sat


@_jit(_nrt=False)
def plant_step(table: np.ndarray, gravity: np.ndarray, q: np.ndarray, qd: np.ndarray,
               tau: np.ndarray, inv_smoothing: float, dt: float, substeps: int,
               work: np.ndarray, q_out: np.ndarray, qd_out: np.ndarray,
               qdd_out: np.ndarray) -> None:
    """Advance the plant by ``dt`` with ``tau`` held, as :meth:`Plant.step`.

    ``substeps`` semi-implicit Euler sub-steps of h = dt / substeps, each
    qdd = ABA(q, qd, tau - fv qd - fc clip(qd inv_smoothing, -1, 1)), qd += h qdd, q += h qd.

    Parameters
    ----------
    table, gravity
        The plant's chain (its friction in C_FV, C_FC).
    q, qd
        (n,) state at the start; not modified (unless they are also ``q_out``/``qd_out``).
    tau
        (n,) torque held over the step.
    inv_smoothing
        1 / the Coulomb smoothing speed [s/rad].
    dt
        Step length [s].
    substeps
        Number of sub-steps (at least 1).
    work
        Work array from :func:`aba_workspace`.
    q_out, qd_out, qdd_out
        (n,) outputs: state at the end, and the last sub-step's acceleration. ``q_out``
        and ``qd_out`` may be ``q`` and ``qd`` (an in-place step); none may be ``tau``.
    """
    n = table.shape[0]
    h = dt / substeps
    for i in range(n):
        q_out[i] = q[i]
        qd_out[i] = qd[i]
    for _ in range(substeps):
        for i in range(n):
            sv = qd_out[i]
            s = min(max(sv * inv_smoothing, -1.0), 1.0)
            qdd_out[i] = tau[i] - (table[i, C_FV] * sv + table[i, C_FC] * s)
        # aba reads tau only in its backward pass, before it writes qdd: one array serves.
        aba(table, gravity, q_out, qd_out, qdd_out, work, qdd_out)
        for i in range(n):
            qd_out[i] = qd_out[i] + h * qdd_out[i]
        for i in range(n):
            q_out[i] = q_out[i] + h * qd_out[i]


def warmup() -> None:
    """Compile (or load from Numba's cache) the three functions for float64 C arrays."""
    from safestop.robot.kernels import AXIS_Z, NCOL

    table = np.zeros((1, NCOL))
    table[0, C_R] = table[0, C_R + 4] = table[0, C_R + 8] = 1.0
    table[0, C_AXIS + 2] = 1.0
    table[0, C_KIND] = AXIS_Z
    table[0, C_MASS] = 1.0
    table[0, C_INERTIA] = table[0, C_INERTIA + 4] = table[0, C_INERTIA + 8] = 1.0
    x = np.zeros(1)
    work = aba_workspace(1)
    aba(table, np.zeros(3), x, x, x, work, np.empty(1))
    computed_torque(table, np.zeros(3), x, x, x, x, x, 1.0, 1.0, np.ones(1), 1.0, work,
                    np.empty(1), np.empty(1, dtype=np.bool_))
    plant_step(table, np.zeros(3), x, x, x, 1.0, 1e-3, 2, work, np.empty(1), np.empty(1),
               np.empty(1))
