"""The simulated robot: forward dynamics with friction under a computed-torque controller.

The controller commands tau = M(q) (qdd_ref + Kp e + Kd e_dot) + C(q, qd) qd + g(q) + tau_f(qd),
saturated at tau_max, so a stop that the model cannot follow shows up as saturation and
tracking error instead of being hidden. The plant integrates qdd = ABA(q, qd, tau - tau_f)
with semi-implicit Euler sub-steps, the torque held over the control period (zero-order
hold, as a real drive). The plant may be a different model from the controller's (mass
mismatch). In the Coulomb term the plant and controller use sign regularised over
``coulomb_smoothing`` rad/s, because an exact sign at rest makes an explicit integrator chatter.

Both objects compute with the compiled kernels of :mod:`safestop.robot.forward_dynamics`
when Numba is available and the robot is a serial revolute chain with linear (or no)
friction, else with Pinocchio (the reference; ``kernel=False`` forces it). Their ``chain``
attribute is the :class:`~safestop.robot.chain.SerialChain` the kernels use (None on the
Pinocchio path), so that a compiled loop can call the same ``njit`` functions directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from safestop.numba_support import optional_njit
from safestop.robot import forward_dynamics as _fd
from safestop.robot.chain import SerialChain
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


def _kernel_chain(robot: RobotModel, kernel: bool | None) -> SerialChain | None:
    """The chain for the compiled kernels, or None for Pinocchio.

    ``kernel=None`` takes the kernels when they are compiled and the robot fits them (a
    serial revolute chain, friction ``"linear"`` or ``"none"``); True insists (also on
    the slow plain-Python kernels without Numba); False is Pinocchio.
    """
    if kernel is False:
        return None
    if kernel is None and (not _fd.NUMBA_ENABLED or robot.friction.kind not in ("linear", "none")):
        return None
    try:
        return SerialChain.from_robot(robot)
    except (ValueError, NotImplementedError):
        if kernel:
            raise
        return None


class ComputedTorqueController:
    """Model feed-forward plus PD, with torque saturation.

    Parameters
    ----------
    robot
        The controller's model.
    gains
        PD gains (default :class:`ControllerGains`).
    coulomb_smoothing
        Speed [rad/s] over which the Coulomb sign is regularised.
    tau_max
        (n,) torque limits; default the robot's. The attribute may be reassigned (a drive
        fault) and is read at every call.
    kernel
        None: the compiled kernel when available (see the module docstring); True: the
        kernel always; False: Pinocchio.

    Attributes
    ----------
    chain
        The :class:`~safestop.robot.chain.SerialChain` of the kernel path (its ``_table``
        and ``gravity`` are the arguments of :func:`~safestop.robot.forward_dynamics.computed_torque`),
        None on the Pinocchio path.
    """

    def __init__(self, robot: RobotModel, gains: ControllerGains | None = None,
                 coulomb_smoothing: float = 1e-3, tau_max: np.ndarray | None = None,
                 kernel: bool | None = None) -> None:
        self.robot = robot
        self.gains = gains or ControllerGains()
        self.smoothing = coulomb_smoothing
        self.tau_max = robot.limits.tau_max if tau_max is None else np.asarray(tau_max, float)
        self._data = robot.create_data()
        self.chain = _kernel_chain(robot, kernel)
        if self.chain is not None:
            self._work = _fd.aba_workspace(self.chain.n)

    def _limits(self) -> np.ndarray:
        """``tau_max`` as the (n,) float64 array the kernel takes (usually itself)."""
        lim = self.tau_max
        n = self.chain.n
        if type(lim) is np.ndarray and lim.dtype == np.float64 and lim.shape == (n,):
            return lim
        # A scalar or list, as NumPy broadcasting accepts on the Pinocchio path.
        return np.ascontiguousarray(np.broadcast_to(np.asarray(lim, dtype=float), (n,)))

    def torque(self, q: np.ndarray, qd: np.ndarray, q_ref: np.ndarray, qd_ref: np.ndarray,
               qdd_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Commanded torque and the mask of saturated joints."""
        g = self.gains
        chain = self.chain
        if chain is not None:
            n = chain.n
            tau = np.empty(n)
            sat = np.empty(n, dtype=np.bool_)
            _fd.computed_torque(chain._table, chain.gravity, q, qd, q_ref, qd_ref, qdd_ref,
                                float(g.kp), float(g.kd), self._limits(), 1.0 / self.smoothing,
                                self._work, tau, sat)
            return tau, sat
        a = qdd_ref + g.kp * (q_ref - q) + g.kd * (qd_ref - qd)
        tau = pin.rnea(self.robot.pin_model, self._data, q, qd, a) + _friction(self.robot, qd, self.smoothing)
        sat = np.abs(tau) > self.tau_max
        if sat.any():
            tau = np.clip(tau, -self.tau_max, self.tau_max)
        return tau, sat


class Plant:
    """The robot's motion from its forward dynamics.

    Parameters
    ----------
    robot
        The plant's model (may differ from the controller's).
    q0
        Initial joint positions, at rest.
    substeps
        Semi-implicit Euler sub-steps per :meth:`step`.
    coulomb_smoothing
        Speed [rad/s] over which the Coulomb sign is regularised.
    kernel
        None: the compiled kernel when available (see the module docstring); True: the
        kernel always; False: Pinocchio.

    Attributes
    ----------
    chain
        The :class:`~safestop.robot.chain.SerialChain` of the kernel path (the table and
        gravity of :func:`~safestop.robot.forward_dynamics.plant_step`), None on the
        Pinocchio path.
    """

    def __init__(self, robot: RobotModel, q0: np.ndarray, substeps: int = 2,
                 coulomb_smoothing: float = 1e-3, kernel: bool | None = None) -> None:
        self.robot = robot
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros_like(self.q)
        self.qdd = np.zeros_like(self.q)
        self.substeps = int(substeps)
        self.smoothing = coulomb_smoothing
        self._data = robot.create_data()
        self.chain = _kernel_chain(robot, kernel)
        if self.chain is not None:
            self._work = _fd.aba_workspace(self.chain.n)

    def step(self, tau: np.ndarray, dt: float) -> None:
        """Advance by ``dt`` with ``tau`` held constant."""
        chain = self.chain
        if chain is not None and self.substeps >= 1:
            n = chain.n
            # New arrays (never in place): callers may hold the previous state.
            q = np.empty(n)
            qd = np.empty(n)
            qdd = np.empty(n)
            _fd.plant_step(chain._table, chain.gravity, self.q, self.qd, tau,
                           1.0 / self.smoothing, float(dt), self.substeps, self._work, q, qd, qdd)
            self.q, self.qd, self.qdd = q, qd, qdd
            return
        h = dt / self.substeps
        model = self.robot.pin_model
        q, qd = self.q, self.qd
        for _ in range(self.substeps):
            qdd = pin.aba(model, self._data, q, qd, tau - _friction(self.robot, qd, self.smoothing))
            # New arrays each sub-step (never in place): callers may hold the previous state.
            qd = qd + h * qdd
            q = q + h * qd
        self.q, self.qd, self.qdd = q, qd, qdd.copy()
