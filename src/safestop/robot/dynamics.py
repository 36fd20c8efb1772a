"""Rigid-body dynamics with the joint friction of eq. (7), on Pinocchio.

tau = M(q) qdd + C(q, qd) qd + F_v qd + f_c sign(qd) + g(q)

One algorithm, one function, named as the literature names it: :func:`rnea` (inverse
dynamics), :func:`aba` (forward dynamics), :func:`crba` (mass matrix), :func:`gravity`.
Each takes the model and a Pinocchio ``Data`` workspace so that hot loops allocate nothing.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from safestop.robot.model import RobotModel


def rnea(robot: RobotModel, data: pin.Data, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
         *, friction: bool = True, coulomb_sign: np.ndarray | None = None) -> np.ndarray:
    """Joint torques of eq. (7) by the recursive Newton-Euler algorithm.

    Parameters
    ----------
    robot, data
        Model and workspace.
    q, qd, qdd
        Joint positions, velocities, accelerations, shape (nq,).
    friction
        Include the friction torque.
    coulomb_sign
        Override of sign(qd) in the Coulomb term (see :meth:`FrictionModel.torque`).
    """
    tau = pin.rnea(robot.pin_model, data, q, qd, qdd).copy()
    if friction:
        tau += robot.friction.torque(qd, coulomb_sign)
    return tau


def aba(robot: RobotModel, data: pin.Data, q: np.ndarray, qd: np.ndarray, tau: np.ndarray,
        *, friction: bool = True) -> np.ndarray:
    """Joint accelerations under torque ``tau`` by the articulated-body algorithm."""
    if friction:
        tau = tau - robot.friction.torque(qd)
    return pin.aba(robot.pin_model, data, q, qd, tau).copy()


def crba(robot: RobotModel, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """The joint-space mass matrix M(q), symmetric, by the composite-rigid-body algorithm."""
    m = pin.crba(robot.pin_model, data, q)
    return np.triu(m) + np.triu(m, 1).T


def gravity(robot: RobotModel, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """The gravity torque g(q)."""
    return pin.computeGeneralizedGravity(robot.pin_model, data, q).copy()


def nonlinear_effects(robot: RobotModel, data: pin.Data, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """C(q, qd) qd + g(q)."""
    return pin.nonLinearEffects(robot.pin_model, data, q, qd).copy()


def rnea_many(robot: RobotModel, data: pin.Data, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
              *, friction: bool = True, coulomb_sign: np.ndarray | None = None) -> np.ndarray:
    """:func:`rnea` over arrays of states of shape (T, nq); returns (T, nq)."""
    model = robot.pin_model
    out = np.empty_like(q)
    for k in range(q.shape[0]):
        out[k] = pin.rnea(model, data, q[k], qd[k], qdd[k])
    if friction:
        out += robot.friction.torque(qd, coulomb_sign)
    return out
