"""Timing laws gamma(t): how the robot moves along its path in time.

One concept with several kinds, all answering :meth:`TimingLaw.evaluate` with
(gamma, gamma_dot, gamma_ddot) at absolute times:

- :class:`NominalLaw`: constant path rate, gamma(t) = gamma_0 + (t - t_0) / t_n.
- :class:`CubicStopLaw`: the stop of Section 3, a cubic gamma_s(t) on [t*, t* + t_s] with
  gamma_s(t*) = gamma(t*), gamma_s_dot(t*) = gamma_dot(t*), gamma_s_ddot(t*) = gamma_ddot(t*)
  and gamma_s_dot(t* + t_s) = 0; gamma_s(t* + t_s) is free. It then holds still.
- :class:`ResumeLaw`: from rest, the path rate ramps from 0 to the nominal rate with a
  quintic blend whose acceleration is zero at both ends, then continues at the nominal rate.
- :class:`HoldLaw`: at rest at one gamma.

The per-time formulas (:func:`nominal_state`, :func:`resume_state`, :func:`cubic_k`,
:func:`cubic_gamma_end`, :func:`cubic_state`, :func:`cubic_reversal_gamma`) are
:func:`~safestop.numba_support.formula` functions: the laws' :meth:`~TimingLaw.state` call
their Python form, the compiled cycle (:mod:`safestop.simulation.compiled_cycle`) their compiled
form, so both compute the same doubles from one source.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from safestop.numba_support import formula, plain
from safestop.validation import check_finite_scalar


# --- the formulas (one source for the Python laws and the compiled cycle) ----------------------
@formula
def nominal_state(t0, gamma0, rate, t):
    """(gamma, gamma_dot, gamma_ddot) at ``t`` of :class:`NominalLaw`."""
    return gamma0 + rate * (t - t0), rate, 0.0


@formula
def resume_state(t_start, gamma0, rate, blend, t):
    """(gamma, gamma_dot, gamma_ddot) at ``t`` of :class:`ResumeLaw`."""
    tb = blend
    if t > t_start + tb:
        return gamma0 + rate * (tb / 2 + (t - t_start - tb)), rate, 0.0
    u = min(max((t - t_start) / tb, 0.0), 1.0)
    # Float exponents: Python's ``u ** 4.0`` is C's pow(), and so is Numba's (an integer
    # exponent would be repeated multiplication in Numba, a different rounding). Squares are
    # products: LLVM makes ``x ** 2.0`` x * x, which this libm's pow() rounds otherwise at times.
    w = 1.0 - u
    return (gamma0 + rate * tb * u ** 4.0 * (2.5 + u * (-3.0 + u)),
            rate * u ** 3.0 * (10.0 + u * (-15.0 + 6.0 * u)),
            rate / tb * 30.0 * u * u * (w * w))


@formula
def cubic_k(gamma_dot0, gamma_ddot0, t_s):
    """k = -(gamma_dot_0 + gamma_ddot_0 t_s) / t_s^2 of :class:`CubicStopLaw`."""
    return -(gamma_dot0 + gamma_ddot0 * t_s) / (t_s * t_s)  # (a product: see resume_state)


@formula
def cubic_gamma_end(gamma0, gamma_dot0, gamma_ddot0, t_s, k):
    """gamma_s(t* + t_s) of :class:`CubicStopLaw` (``k``: :func:`cubic_k`)."""
    return gamma0 + gamma_dot0 * t_s + gamma_ddot0 * (t_s * t_s) / 2 + k * t_s ** 3.0 / 3


@formula
def cubic_state(t_start, gamma0, gamma_dot0, gamma_ddot0, t_s, k, t):
    """(gamma, gamma_dot, gamma_ddot) at ``t`` of :class:`CubicStopLaw` (``k``: :func:`cubic_k`)."""
    tau = min(max(t - t_start, 0.0), t_s)
    g = gamma0 + tau * (gamma_dot0 + tau * (gamma_ddot0 / 2 + tau * k / 3))
    if t >= t_start + t_s:
        return g, 0.0, ((gamma_ddot0 + 2.0 * k * tau) if t == t_start + t_s else 0.0)
    return g, gamma_dot0 + tau * (gamma_ddot0 + tau * k), gamma_ddot0 + 2.0 * k * tau


@formula
def cubic_reversal_gamma(t_start, gamma0, gamma_dot0, gamma_ddot0, t_s, k):
    """gamma where gamma_dot of :class:`CubicStopLaw` changes sign inside the stop; NaN if it does not.

    gamma_dot(tau) = gamma_dot_0 + gamma_ddot_0 tau + k tau^2 has the root tau = t_s; the other
    root is gamma_dot_0 / (k t_s).
    """
    if k != 0.0 and gamma_dot0 != 0.0:
        other = gamma_dot0 / (k * t_s)
        if 0.0 < other < t_s:
            tau = min(max((t_start + other) - t_start, 0.0), t_s)
            return gamma0 + tau * (gamma_dot0 + tau * (gamma_ddot0 / 2 + tau * k / 3))
    return math.nan


_nominal_state, _resume_state = plain(nominal_state), plain(resume_state)
_cubic_k, _cubic_gamma_end, _cubic_state = plain(cubic_k), plain(cubic_gamma_end), plain(cubic_state)


class TimingLaw(ABC):
    """gamma(t) and its first two time derivatives."""

    @abstractmethod
    def evaluate(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(gamma, gamma_dot, gamma_ddot) at absolute time(s) ``t``."""

    def state(self, t: float) -> tuple[float, float, float]:
        """:meth:`evaluate` at one time, as Python floats."""
        g, gd, gdd = self.evaluate(float(t))
        return float(g), float(gd), float(gdd)

    def shifted(self, dt: float) -> TimingLaw:
        """The same law ``dt`` seconds later: ``shifted(dt).state(t) == state(t - dt)``.

        The supervisor re-bases its law with it when the caller's clock jumps, so that the
        reference continues from the last command instead of jumping, and places its resume law
        and its schedule's law in time with it at every cycle: the copy is not validated again
        (this law was, and only its start moves), which costs less than the check.
        """
        new = object.__new__(type(self))
        object.__setattr__(new, "__dict__", dict(self.__dict__))
        object.__setattr__(new, self._time_field, float(getattr(self, self._time_field) + dt))
        return new

    #: The field that places the law in time (``shifted`` moves it).
    _time_field = "t_start"


@dataclass(frozen=True)
class NominalLaw(TimingLaw):
    """gamma(t) = gamma_0 + rate (t - t_0)."""

    t0: float
    gamma0: float
    rate: float

    _time_field = "t0"

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        return (self.gamma0 + self.rate * (t - self.t0), np.full_like(t, self.rate), np.zeros_like(t))

    def state(self, t: float) -> tuple[float, float, float]:
        return _nominal_state(self.t0, self.gamma0, self.rate, t)


@dataclass(frozen=True)
class HoldLaw(TimingLaw):
    """At rest at ``gamma``."""

    gamma: float

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        return np.full_like(t, self.gamma), np.zeros_like(t), np.zeros_like(t)

    def state(self, t: float) -> tuple[float, float, float]:
        return self.gamma, 0.0, 0.0

    def shifted(self, dt: float) -> HoldLaw:
        return self  # the same at every time


@dataclass(frozen=True)
class CubicStopLaw(TimingLaw):
    """The path-consistent stop of Section 3.

    With tau = t - t_start in [0, t_s] and k = -(gamma_dot_0 + gamma_ddot_0 t_s) / t_s^2,

        gamma_s(tau)      = gamma_0 + gamma_dot_0 tau + gamma_ddot_0 tau^2 / 2 + k tau^3 / 3
        gamma_s_dot(tau)  = gamma_dot_0 + gamma_ddot_0 tau + k tau^2
        gamma_s_ddot(tau) = gamma_ddot_0 + 2 k tau

    so gamma_s_dot(t_s) = 0, and the four boundary conditions of the paper hold.
    """

    t_start: float
    gamma0: float
    gamma_dot0: float
    gamma_ddot0: float
    t_s: float

    def __post_init__(self) -> None:
        # One cheap test on the hot path (a law is built every cycle); details only on failure.
        total = self.t_start + self.gamma0 + self.gamma_dot0 + self.gamma_ddot0 + self.t_s
        if not (self.t_s > 0.0 and math.isfinite(total)):
            check_finite_scalar("CubicStopLaw.t_s", self.t_s, lo=0.0, lo_open=True)
            for name in ("t_start", "gamma0", "gamma_dot0", "gamma_ddot0"):
                check_finite_scalar(f"CubicStopLaw.{name}", getattr(self, name))

    @property
    def k(self) -> float:
        return _cubic_k(self.gamma_dot0, self.gamma_ddot0, self.t_s)

    @property
    def t_end(self) -> float:
        return self.t_start + self.t_s

    @property
    def gamma_end(self) -> float:
        """Where the stop comes to rest: gamma_s(t* + t_s)."""
        return _cubic_gamma_end(self.gamma0, self.gamma_dot0, self.gamma_ddot0, self.t_s, self.k)

    def gamma_dddot(self) -> float:
        """The constant jerk of the cubic, 2 k."""
        return 2.0 * self.k

    def final_motion_sign(self) -> float:
        """Sign of gamma_dot just before rest (the limit from inside the stop).

        gamma_dot(t_s - e) ~ -gamma_ddot(t_s) e + k e^2, so the sign is that of
        -gamma_ddot(t_s), or of k when gamma_ddot(t_s) = 0.
        """
        gdd_end = self.gamma_ddot0 + 2.0 * self.k * self.t_s
        if gdd_end != 0.0:
            return float(-np.sign(gdd_end))
        return float(np.sign(self.k))

    def state(self, t: float) -> tuple[float, float, float]:
        return _cubic_state(self.t_start, self.gamma0, self.gamma_dot0, self.gamma_ddot0, self.t_s, self.k, t)

    def evaluate(self, t):
        tau = np.clip(np.asarray(t, dtype=float) - self.t_start, 0.0, self.t_s)
        k = self.k
        g = self.gamma0 + tau * (self.gamma_dot0 + tau * (self.gamma_ddot0 / 2 + tau * k / 3))
        gd = self.gamma_dot0 + tau * (self.gamma_ddot0 + tau * k)
        gdd = self.gamma_ddot0 + 2.0 * k * tau
        t = np.asarray(t, dtype=float)
        # At t = t* + t_s itself the speed is zero and the acceleration is the limit from
        # inside the stop (the cubic's acceleration jumps to zero only after the end).
        gd = np.where(t >= self.t_end, 0.0, gd)
        gdd = np.where(t > self.t_end, 0.0, gdd)
        return g, gd, gdd


@dataclass(frozen=True)
class ResumeLaw(TimingLaw):
    """Restart from rest: a quintic ramp of the path rate over ``blend`` seconds, then nominal.

    With u = (t - t_start) / T_b in [0, 1], s(u) = 10u^3 - 15u^4 + 6u^5:
    gamma_dot = rate s(u), gamma_ddot = rate s'(u) / T_b (zero at both ends),
    gamma = gamma_0 + rate T_b (2.5 u^4 - 3 u^5 + u^6).
    """

    t_start: float
    gamma0: float
    rate: float
    blend: float = 0.5

    def __post_init__(self) -> None:
        check_finite_scalar("ResumeLaw.blend", self.blend, lo=0.0, lo_open=True)
        check_finite_scalar("ResumeLaw.rate", self.rate, lo=0.0)

    def state(self, t: float) -> tuple[float, float, float]:
        return _resume_state(self.t_start, self.gamma0, self.rate, self.blend, t)

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        tb = self.blend
        u = np.clip((t - self.t_start) / tb, 0.0, 1.0)
        g_blend = self.gamma0 + self.rate * tb * u**4 * (2.5 + u * (-3.0 + u))
        gd_blend = self.rate * u**3 * (10.0 + u * (-15.0 + 6.0 * u))
        gdd_blend = self.rate / tb * 30.0 * u * u * (1.0 - u) ** 2
        after = t > self.t_start + tb
        g = np.where(after, self.gamma0 + self.rate * (tb / 2 + (t - self.t_start - tb)), g_blend)
        gd = np.where(after, self.rate, gd_blend)
        gdd = np.where(after, 0.0, gdd_blend)
        return g, gd, gdd
