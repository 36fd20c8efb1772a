"""Forward kinematics of the SSL end points and their velocities.

The end points a_k, b_k of robot SSL k are frame origins. Eq. (8) of the paper uses the
end caps a_e = a - r_v u and b_e = b + r_v u, u = (b - a)/|b - a|: the two extreme points of
the capsule along its axis. Their velocities follow from v_a, v_b and
du/dt = (I - u u^T)(v_b - v_a)/|b - a|.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from safestop.robot.model import RobotModel

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def frame_points(robot: RobotModel, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """World positions of :attr:`RobotModel.point_frames` origins, shape (n_points, 3)."""
    model = robot.pin_model
    pin.forwardKinematics(model, data, q)
    out = np.empty((len(robot.point_frame_ids), 3))
    for k, fid in enumerate(robot.point_frame_ids):
        out[k] = pin.updateFramePlacement(model, data, int(fid)).translation
    return out


def frame_points_and_velocities(robot: RobotModel, data: pin.Data, q: np.ndarray,
                                qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions and linear velocities of the point-frame origins, each (n_points, 3)."""
    model = robot.pin_model
    pin.forwardKinematics(model, data, q, qd)
    pos = np.empty((len(robot.point_frame_ids), 3))
    vel = np.empty_like(pos)
    for k, fid in enumerate(robot.point_frame_ids):
        fid = int(fid)
        pos[k] = pin.updateFramePlacement(model, data, fid).translation
        vel[k] = pin.getFrameVelocity(model, data, fid, _LWA).linear
    return pos, vel


def ssl_segments(robot: RobotModel, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """SSL axis end points (a, b), each (n_ssl, 3), from point-frame positions."""
    idx = robot.ssl_point_index
    return points[..., idx[:, 0], :], points[..., idx[:, 1], :]


def axis_rate(a: np.ndarray, b: np.ndarray, va: np.ndarray, vb: np.ndarray) -> np.ndarray:
    """du/dt = (I - u u^T)(v_b - v_a) / |b - a| of the unit axis u = (b - a) / |b - a|.

    Shapes (..., n_ssl, 3). A zero-length SSL has no axis direction: 0.
    """
    d = b - a
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    safe = np.where(length > 1e-12, length, 1.0)
    u = d / safe
    dv = vb - va
    du = (dv - u * np.sum(u * dv, axis=-1, keepdims=True)) / safe
    return np.where(length > 1e-12, du, 0.0)


def end_cap_velocities(a: np.ndarray, b: np.ndarray, va: np.ndarray, vb: np.ndarray,
                       radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocities of the end caps a_e = a - r u and b_e = b + r u of eq. (8).

    All arrays have shape (..., n_ssl, 3) except ``radius`` (n_ssl,). A zero-length SSL has
    no axis direction; its caps move with the point.
    """
    du = axis_rate(a, b, va, vb)
    r = radius[:, None]
    return va - r * du, vb + r * du


def end_cap_speed(robot: RobotModel, points: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """v_s,k for every SSL, shape (..., n_ssl): eq. (8), max(|a_e_dot|, |b_e_dot|), or with
    ``robot.cap_speed == "capsule"`` the bound max(|a_dot|, |b_dot|) + |omega| r_v of every
    point of the capsule (:func:`capsule_speed_bound`)."""
    a, b = ssl_segments(robot, points)
    va, vb = ssl_segments(robot, velocities)
    if robot.cap_speed == "capsule":
        return capsule_speed_bound(a, b, va, vb, robot.ssl_radii)
    vae, vbe = end_cap_velocities(a, b, va, vb, robot.ssl_radii)
    return np.maximum(np.linalg.norm(vae, axis=-1), np.linalg.norm(vbe, axis=-1))


def capsule_speed_bound(a: np.ndarray, b: np.ndarray, va: np.ndarray, vb: np.ndarray,
                        radius: np.ndarray) -> np.ndarray:
    """max(|a_dot|, |b_dot|) + |omega_perp| r_v: no point of the capsule moves faster.

    A point of the capsule is p = a + s (b - a) + r_v n with s in [0, 1] (or beyond, on the
    caps) and |n| <= 1. Its axis point moves at most max(|a_dot|, |b_dot|) (the speed is convex
    along the segment), and the offset r_v n turns with the axis, at most |omega_perp| r_v,
    omega_perp = |d(u)/dt| the rate at which the axis direction u turns (its spin about u
    leaves the capsule where it is). Shapes as :func:`end_cap_velocities`; returns (..., n_ssl).
    """
    du = axis_rate(a, b, va, vb)
    return (np.maximum(np.linalg.norm(va, axis=-1), np.linalg.norm(vb, axis=-1))
            + np.linalg.norm(du, axis=-1) * radius)
