"""Approach (2): the joint-space quintic stop of the earlier method (Scalera et al. [14]).

From (q_s,i, qd_s,i, qdd_s,i) at t* to (q_s,i, 0, 0) at t* + t_s, joint by joint:

    q(tau) = q_i + v0 tau + a0 tau^2 / 2 + c3 tau^3 + c4 tau^4 + c5 tau^5
    c3 = -6 v0 / T^2 - 3 a0 / (2T),  c4 = 8 v0 / T^3 + 3 a0 / (2 T^2),
    c5 = -3 v0 / T^4 - a0 / (2 T^3),  T = t_s

The robot brakes, overshoots and comes back to where the stop began, leaving the path in
between. Torques need the full inverse dynamics at every checked instant: there is no path
to tabulate along. With Numba, a fused batch RNEA (:mod:`safestop.robot.chain`) evaluates all
instants in one call; without it, Pinocchio's ``rnea`` is called per instant.
"""

from __future__ import annotations

import numpy as np

from safestop.robot.dynamics import rnea_many
from safestop.robot.kinematics import end_cap_speed, frame_points_and_velocities
from safestop.robot.model import RobotModel
from safestop.stops.base import Stop, StopProblem
from safestop.stops.constraints import ConstraintSet


def quintic_coefficients(qd0: np.ndarray, qdd0: np.ndarray, t_s: float) -> np.ndarray:
    """(c3, c4, c5) of the return-to-start quintic, shape (3, nq)."""
    T = t_s
    return np.array([
        -6.0 * qd0 / T**2 - 1.5 * qdd0 / T,
        8.0 * qd0 / T**3 + 1.5 * qdd0 / T**2,
        -3.0 * qd0 / T**4 - 0.5 * qdd0 / T**3,
    ])


def _final_sign(qd0: np.ndarray, qdd0: np.ndarray, coeffs: np.ndarray, T: float) -> np.ndarray:
    """Sign of each joint's speed just before rest, from the first non-zero derivative.

    At T: qd = qdd = 0, so qd(T - e) ~ qddd(T) e^2 / 2 - qdddd(T) e^3 / 6 + q5 e^4 / 24.
    """
    c3, c4, c5 = coeffs
    jerk = 6 * c3 + 24 * c4 * T + 60 * c5 * T**2
    snap = 24 * c4 + 120 * c5 * T
    out = np.sign(jerk)
    out = np.where(out == 0, -np.sign(snap), out)
    return np.where(out == 0, np.sign(c5), out)


class QuinticStop(Stop):
    """The joint-space quintic stop of approach (2)."""

    approach = "quintic"

    def __init__(self, robot: RobotModel, t_start: float, q0: np.ndarray, qd0: np.ndarray,
                 qdd0: np.ndarray, t_s: float, gamma_at_start: float, *, n_distance: int = 41) -> None:
        self.robot = robot
        self.t_start = float(t_start)
        self.t_s = float(t_s)
        self.q0, self.qd0, self.qdd0 = q0, qd0, qdd0
        self.coeffs = quintic_coefficients(qd0, qdd0, self.t_s)
        self.gamma_at_start = float(gamma_at_start)
        self.n_distance = n_distance | 1  # odd: composite Simpson
        self._final_sign = _final_sign(qd0, qdd0, self.coeffs, self.t_s)

    def joint_state(self, t):
        tau = np.clip(np.atleast_1d(np.asarray(t, dtype=float)) - self.t_start, 0.0, self.t_s)[:, None]
        c3, c4, c5 = self.coeffs
        v0, a0 = self.qd0, self.qdd0
        q = self.q0 + tau * (v0 + tau * (a0 / 2 + tau * (c3 + tau * (c4 + tau * c5))))
        qd = v0 + tau * (a0 + tau * (3 * c3 + tau * (4 * c4 + tau * 5 * c5)))
        qdd = a0 + tau * (6 * c3 + tau * (12 * c4 + tau * 20 * c5))
        return q, qd, qdd

    def coulomb_sign(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        _, qd, _ = self.joint_state(t)
        return np.where((t >= self.t_end)[:, None], self._final_sign, np.sign(qd))

    def stopping_distance(self) -> np.ndarray:
        t = self.t_start + np.linspace(0.0, self.t_s, self.n_distance)
        q, qd, _ = self.joint_state(t)
        speeds = np.empty((t.size, self.robot.n_ssl))
        data = self.robot.create_data()
        for k in range(t.size):
            pos, vel = frame_points_and_velocities(self.robot, data, q[k], qd[k])
            speeds[k] = end_cap_speed(self.robot, pos, vel)
        return simpson(speeds, self.t_s)

    @property
    def final_configuration(self) -> np.ndarray:
        return self.q0.copy()

    @property
    def resume_gamma(self) -> float:
        return self.gamma_at_start


def simpson(values: np.ndarray, length: float) -> np.ndarray:
    """Composite Simpson integral over [0, length] of samples at an odd number of even nodes."""
    n = values.shape[0]
    if n % 2 == 0 or n < 3:
        raise ValueError(f"simpson needs an odd number >= 3 of samples, got {n}")
    w = np.ones(n)
    w[1:-1:2] = 4.0
    w[2:-1:2] = 2.0
    return (length / (n - 1) / 3.0) * np.tensordot(w, values, axes=1)


class QuinticStopProblem(StopProblem):
    """Problem (5)-(6) for approach (2) from the joint state at t*."""

    def __init__(self, robot: RobotModel, constraints: ConstraintSet, t_start: float,
                 q0: np.ndarray, qd0: np.ndarray, qdd0: np.ndarray, gamma_at_start: float,
                 *, chain=None, data=None) -> None:
        self.robot = robot
        self.constraints = constraints
        self.t_start = float(t_start)
        self.q0, self.qd0, self.qdd0 = (np.asarray(x, dtype=float) for x in (q0, qd0, qdd0))
        self.gamma_at_start = float(gamma_at_start)
        self.chain = chain
        self._data = data if data is not None else robot.create_data()
        self._u = np.linspace(0.0, 1.0, constraints.n_instants)

    def stop(self, t_s: float) -> QuinticStop:
        return QuinticStop(self.robot, self.t_start, self.q0, self.qd0, self.qdd0, t_s, self.gamma_at_start)

    def ratios(self, t_s: float) -> np.ndarray:
        st = self.stop(t_s)
        t = self.t_start + self._u * t_s
        q, qd, qdd = st.joint_state(t)
        sign = np.sign(qd)
        sign[-1] = st._final_sign
        if self.chain is not None:
            tau = self.chain.rnea(q, qd, qdd, sign)
        else:
            tau = rnea_many(self.robot, self._data, q, qd, qdd, coulomb_sign=sign)
        r = np.abs(tau) / self.constraints.tau_max
        if self.constraints.acceleration is not None:
            r = np.concatenate([r, np.abs(qdd) / self.constraints.qdd_max], axis=1)
        return r
