"""A stop-time solver that fails now and then: it raises, or returns garbage.

:class:`FaultySolver` wraps a real solver (:class:`~safestop.stops.solvers.ExactSolver`)
and, on a deterministic schedule of its calls, replaces the answer:

- ``"raise"``: raises :class:`InjectedSolverError`;
- ``"nan"``: t_s = NaN;
- ``"negative"``: t_s = -(the true t_s);
- ``"infeasible"``: a t_s inside the bounds that breaks the constraints (half the true
  one, or t_min), reported as feasible and not flagged -- a solver that lies. When every
  t_s in the bounds is feasible (the robot is slow) there is no such value and the fault
  waits, armed, for the next call that allows one.

The supervisor must turn each of these into a fail-safe stop with the reason recorded.
"""

from __future__ import annotations

import math
from dataclasses import replace

from safestop.stops.base import StopProblem
from safestop.stops.solvers import SolveResult

MODES = ("raise", "nan", "negative", "infeasible")


class InjectedSolverError(RuntimeError):
    """The exception a ``"raise"`` fault throws."""


class FaultySolver:
    """Wraps ``inner``; calls ``first``, ``first + every``, ... (and ``burst - 1`` after each) fail.

    Parameters
    ----------
    inner
        The real solver (its ``settings`` and ``name`` are passed through).
    mode
        One of :data:`MODES`.
    every
        Calls between the starts of two bursts of faults.
    burst
        Consecutive faulty calls per burst.
    first
        The first faulty call (1-based).

    Attributes
    ----------
    calls
        Calls so far.
    injected
        Faulty answers given so far.
    """

    def __init__(self, inner, mode: str, every: int = 1500, burst: int = 1, first: int | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f"FaultySolver.mode must be one of {MODES}, got {mode!r}")
        if every < 1 or burst < 1 or burst > every:
            raise ValueError(f"FaultySolver: need 1 <= burst <= every, got burst={burst}, every={every}")
        self.inner = inner
        self.mode = mode
        self.every = int(every)
        self.burst = int(burst)
        self.first = int(first) if first is not None else self.every
        self.calls = 0
        self.injected = 0
        self._armed = False

    @property
    def settings(self):
        return self.inner.settings

    @property
    def name(self) -> str:
        return self.inner.name

    def _due(self) -> bool:
        k = self.calls - self.first
        return k >= 0 and k % self.every < self.burst

    def solve(self, problem: StopProblem, t_prev: float, hint: float | None = None) -> SolveResult:
        self.calls += 1
        due = self._due()
        if due and self.mode == "raise":
            self.injected += 1
            raise InjectedSolverError(f"injected solver fault at call {self.calls}")
        res = self.inner.solve(problem, t_prev, hint=hint)
        if self.mode == "infeasible":
            self._armed = self._armed or due
            if self._armed:
                bad = self._infeasible(problem, res)
                if bad is not None:
                    self._armed = False
                    self.injected += 1
                    return bad
            return res
        if not due:
            return res
        self.injected += 1
        t_s = math.nan if self.mode == "nan" else -res.t_s
        return replace(res, t_s=t_s, raw_t_s=t_s)

    def _infeasible(self, problem: StopProblem, res: SolveResult) -> SolveResult | None:
        t_min = self.settings.t_min
        for t in (max(0.5 * res.t_s, t_min), t_min):
            if problem.violation(t) > 0.0:
                return replace(res, t_s=t, raw_t_s=t, feasible=True, flagged=False, violation=0.0)
        return None
