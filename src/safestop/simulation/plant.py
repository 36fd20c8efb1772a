"""The simulated robot: forward dynamics with friction under a computed-torque controller.

The controller commands tau = M(q) (qdd_ref + Kp e + Kd e_dot) + C(q, qd) qd + g(q) + tau_f(qd),
saturated at tau_max, so a stop that the model cannot follow shows up as saturation and
tracking error instead of being hidden. The plant integrates qdd = ABA(q, qd, tau - tau_f)
with semi-implicit Euler sub-steps, the torque held over the control period (zero-order
hold, as a real drive). The plant may be a different model from the controller's (mass
mismatch). In the Coulomb term the plant and controller use sign regularised over
``coulomb_smoothing`` rad/s, because an exact sign at rest makes an explicit integrator chatter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from safestop.robot.model import RobotModel


@dataclass(frozen=True)
class ControllerGains:
    """PD gains of the computed-torque controller [1/s^2], [1/s]."""

    kp: float = 1600.0
    kd: float = 80.0


def _friction(robot: RobotModel, qd: np.ndarray, smoothing: float) -> np.ndarray:
    f = robot.friction
    if f.kind != "linear":
        return f.torque(qd, np.clip(qd / smoothing, -1.0, 1.0))
    sign = qd * (1.0 / smoothing)
    np.minimum(sign, 1.0, out=sign)
    np.maximum(sign, -1.0, out=sign)
    return f.viscous * qd + f.coulomb * sign


class ComputedTorqueController:
    """Model feed-forward plus PD, with torque saturation."""

    def __init__(self, robot: RobotModel, gains: ControllerGains | None = None,
                 coulomb_smoothing: float = 1e-3, tau_max: np.ndarray | None = None) -> None:
        self.robot = robot
        self.gains = gains or ControllerGains()
        self.smoothing = coulomb_smoothing
        self.tau_max = robot.limits.tau_max if tau_max is None else np.asarray(tau_max, float)
        self._data = robot.create_data()

    def torque(self, q: np.ndarray, qd: np.ndarray, q_ref: np.ndarray, qd_ref: np.ndarray,
               qdd_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Commanded torque and the mask of saturated joints."""
        g = self.gains
        a = qdd_ref + g.kp * (q_ref - q) + g.kd * (qd_ref - qd)
        tau = pin.rnea(self.robot.pin_model, self._data, q, qd, a) + _friction(self.robot, qd, self.smoothing)
        sat = np.abs(tau) > self.tau_max
        return np.clip(tau, -self.tau_max, self.tau_max), sat


class Plant:
    """The robot's motion from its forward dynamics."""

    def __init__(self, robot: RobotModel, q0: np.ndarray, substeps: int = 2,
                 coulomb_smoothing: float = 1e-3) -> None:
        self.robot = robot
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros_like(self.q)
        self.qdd = np.zeros_like(self.q)
        self.substeps = int(substeps)
        self.smoothing = coulomb_smoothing
        self._data = robot.create_data()

    def step(self, tau: np.ndarray, dt: float) -> None:
        """Advance by ``dt`` with ``tau`` held constant."""
        h = dt / self.substeps
        model = self.robot.pin_model
        for _ in range(self.substeps):
            tau_net = tau - _friction(self.robot, self.qd, self.smoothing)
            self.qdd = pin.aba(model, self._data, self.q, self.qd, tau_net).copy()
            self.qd = self.qd + h * self.qdd
            self.q = self.q + h * self.qd
