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

from safestop.numba_support import optional_njit
from safestop.robot.model import RobotModel


@dataclass(frozen=True)
class ControllerGains:
    """PD gains of the computed-torque controller [1/s^2], [1/s]."""

    kp: float = 1600.0
    kd: float = 80.0


_njit = optional_njit()
_linear_friction = None
if _njit is not None:

    @_njit(cache=True)
    def _linear_friction(viscous, coulomb, qd, inv_smoothing):  # noqa: F811
        out = np.empty(qd.shape[0])
        for i in range(qd.shape[0]):
            s = min(max(qd[i] * inv_smoothing, -1.0), 1.0)
            out[i] = viscous[i] * qd[i] + coulomb[i] * s
        return out


def _linear_friction_numpy(viscous: np.ndarray, coulomb: np.ndarray, qd: np.ndarray,
                           inv_smoothing: float) -> np.ndarray:
    """NumPy reference of the compiled ``_linear_friction``."""
    sign = qd * inv_smoothing
    np.minimum(sign, 1.0, out=sign)
    np.maximum(sign, -1.0, out=sign)
    return viscous * qd + coulomb * sign


def _friction(robot: RobotModel, qd: np.ndarray, smoothing: float) -> np.ndarray:
    """F_v qd + f_c sat(qd / smoothing): the Coulomb sign regularised (see the module docstring)."""
    f = robot.friction
    if f.kind != "linear":
        return f.torque(qd, np.clip(qd / smoothing, -1.0, 1.0))
    kernel = _linear_friction if _linear_friction is not None else _linear_friction_numpy
    return kernel(f.viscous, f.coulomb, qd, 1.0 / smoothing)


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
        if sat.any():
            tau = np.clip(tau, -self.tau_max, self.tau_max)
        return tau, sat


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
        q, qd = self.q, self.qd
        for _ in range(self.substeps):
            qdd = pin.aba(model, self._data, q, qd, tau - _friction(self.robot, qd, self.smoothing))
            # New arrays each sub-step (never in place): callers may hold the previous state.
            qd = qd + h * qdd
            q = q + h * qd
        self.q, self.qd, self.qdd = q, qd, qdd.copy()
