"""The online supervisor: one :meth:`Supervisor.update` per control cycle.

State in (time, measured robot state, human SSLs), command out (reference q, qd, qdd) plus
diagnostics. Every cycle at t0 while the robot moves it predicts the path state at
t* = t0 + t_r under the current timing law, solves (5)-(6) for t_s (warm-started with the
previous t_s), computes S_r, S_s, r_SZ and S_h and runs the intersection test. On danger
(or on bad human data: fail-safe) it keeps the current law until t*, then follows the
planned stop to rest, holds still, and resumes along the path once the same check passes
for the resume law.

States: ``moving`` (nominal law), ``reacting`` (t_r between detection and t*),
``stopping``, ``stopped``, ``resuming`` (the resume blend), ``done`` (gamma = 1 reached).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from safestop.geometry.distance_kernel import closest_pair
from safestop.paths.path_dynamics import PathDynamics
from safestop.robot.kinematics import frame_points
from safestop.separation.protective_distance import SeparationParameters
from safestop.stops.base import Stop
from safestop.stops.planners import StopPlanner, default_chain
from safestop.stops.solvers import ExactSolver, SQPSolver
from safestop.timing.laws import HoldLaw, NominalLaw, ResumeLaw, TimingLaw
from safestop.validation import check_finite_scalar


class State(str, Enum):
    MOVING = "moving"
    REACTING = "reacting"
    STOPPING = "stopping"
    STOPPED = "stopped"
    RESUMING = "resuming"
    DONE = "done"


STATE_CODES = {s: i for i, s in enumerate(State)}


@dataclass(frozen=True)
class SupervisorSettings:
    """Timing of the supervisor (DEFAULTS.md, "Supervisor").

    Parameters
    ----------
    period
        Control and safety-check period [s].
    separation
        t_r, v_h and xi.
    nominal_rate
        Nominal path rate 1 / t_n [1/s].
    resume_blend
        Duration of the resume ramp [s].
    max_data_age
        Human data older than this starts a stop [s].
    resume_hysteresis
        Extra margin the check must clear before resuming [m] (0: off).
    resume_dwell
        The resume check must pass on every cycle for this long before resuming [s] (0: off,
        resume on the first cycle it passes).
    """

    period: float = 1e-3
    separation: SeparationParameters = field(default_factory=SeparationParameters)
    nominal_rate: float = 0.1
    resume_blend: float = 0.5
    max_data_age: float = 0.02
    resume_hysteresis: float = 0.0
    resume_dwell: float = 0.0

    def __post_init__(self) -> None:
        check_finite_scalar("period", self.period, lo=0.0, lo_open=True)
        check_finite_scalar("nominal_rate", self.nominal_rate, lo=0.0, lo_open=True)
        check_finite_scalar("resume_blend", self.resume_blend, lo=0.0, lo_open=True)
        check_finite_scalar("max_data_age", self.max_data_age, lo=0.0)
        check_finite_scalar("resume_hysteresis", self.resume_hysteresis, lo=0.0)
        check_finite_scalar("resume_dwell", self.resume_dwell, lo=0.0)


@dataclass
class HumanObservation:
    """The tracked person at one instant: SSL axes (m, 3), radii (m,), and when measured."""

    a: np.ndarray
    b: np.ndarray
    radius: np.ndarray
    stamp: float


@dataclass
class Command:
    """Reference for the tracking controller at this cycle."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    gamma: float


@dataclass
class Diagnostics:
    """What the supervisor computed and decided at this cycle."""

    t: float
    state: State
    t_s: float
    r_sz: np.ndarray
    s_h: float
    margin: float
    distance: float
    pair: tuple[int, int]
    danger: bool
    reason: str
    solver_flagged: bool
    solve_seconds: float
    checked: bool


@dataclass
class SupervisorOutput:
    command: Command
    diagnostics: Diagnostics


@dataclass
class _Check:
    t_s: float
    stop: Stop
    r_sz: np.ndarray
    s_h: float
    margin: float
    distance: float
    pair: tuple[int, int]
    danger: bool
    flagged: bool
    seconds: float
    law: TimingLaw | None = None
    fault: str = ""


class Supervisor:
    """Speed and separation monitoring with optimally timed stops.

    Parameters
    ----------
    pd
        Path dynamics of the nominal path (tables computed once per path).
    planner
        The stop approach (:mod:`safestop.stops.planners`).
    solver
        Stop-time solver (:class:`ExactSolver` or :class:`SQPSolver`).
    settings
        Supervisor timing.
    t_prev0
        Initial t_s,prev (the upper bound by default).
    reference
        Optional planner (the time-optimal one) solved from the same state every
        ``reference_every`` checks; the ratios t_s / t_s,opt are kept in :attr:`ts_ratios`.
    t0
        Time of the first cycle, when the nominal law starts at gamma = 0.
    start_stopped
        Start at rest at gamma = 0 behind the resume check (the robot moves only once a check
        passes), instead of on the nominal law at ``t0`` (the paper's study). Use it for tasks
        that begin while a person may already be close.
    """

    def __init__(self, pd: PathDynamics, planner: StopPlanner, solver: ExactSolver | SQPSolver,
                 settings: SupervisorSettings | None = None, t_prev0: float | None = None,
                 reference: StopPlanner | None = None, reference_every: int = 10, t0: float = 0.0,
                 start_stopped: bool = False) -> None:
        self.pd = pd
        self.path = pd.path
        self.robot = pd.robot
        self.planner = planner
        self.solver = solver
        self.settings = settings or SupervisorSettings()
        self.t_prev = solver.settings.t_max if t_prev0 is None else float(t_prev0)
        self.state = State.MOVING
        self.law: TimingLaw = NominalLaw(float(t0), 0.0, self.settings.nominal_rate)
        self.stop: Stop | None = None
        self.reason = ""
        self.n_stops = 0
        self.n_flagged = 0
        self.stops: list[Stop] = []
        self.reference = reference
        self.reference_every = max(int(reference_every), 1)
        self.ts_ratios: list[float] = []
        self.n_fallbacks = 0
        self.n_solver_faults = 0
        self._n_checks = 0
        self._last_command_gamma = 0.0
        self._last_t: float | None = float(t0) - self.settings.period
        self._last_command_q: np.ndarray | None = None
        self._last: _Check | None = None
        self._rest_q: np.ndarray | None = None
        self._rest_gamma = 0.0
        self._clear_since = math.nan  # first cycle of the current run of passed resume checks
        if start_stopped:
            self.state = State.STOPPED
            self.law = HoldLaw(0.0)
            self._rest_q = np.array(self.path.q(0.0), dtype=float)
        self._data = self.robot.create_data()
        self._chain = default_chain(self.robot)
        self._zero_qd = np.zeros(self.robot.nq)
        self._fk_key: bytes | None = None
        # (time, t_s) of the last two successful solves, for the solver's warm start.
        self._history: tuple[float, float, float, float] = (math.nan,) * 4
        self._ssl_index = np.ascontiguousarray(self.robot.ssl_point_index, dtype=np.int64)
        self._fk_points: np.ndarray | None = None
        self._r_v = self.robot.ssl_radii
        self._eps = 1e-9

    # --- the per-cycle call -----------------------------------------------------------
    def update(self, t: float, human: HumanObservation | None,
               q_measured: np.ndarray | None = None) -> SupervisorOutput:
        """One control cycle at time ``t``: decide, and return the reference for ``t``.

        Never raises: a time that is not finite or goes backwards, a measured robot state that
        is not a finite (nq,) vector, and bad human data all start a stop (fail-safe) with
        the reason in :attr:`Diagnostics.reason`; so does a solver that raises or returns an
        unusable t_s (not finite, not in [0, t_max], or infeasible), which executes the stop
        planned one cycle earlier or, without one, the stop of duration t_max; and so does an
        unexpected internal error, after which the supervisor keeps the robot on the stop it
        was executing or holds it.
        """
        t, time_problem = self._checked_time(t)
        q_measured, robot_problem = self._checked_robot_state(q_measured)
        try:
            return self._update(t, human, q_measured, time_problem or robot_problem)
        except Exception as exc:  # noqa: BLE001 - the control loop must get a command
            return self._emergency(t, f"fail-safe: internal error {type(exc).__name__}: {exc}")

    def _checked_time(self, t) -> tuple[float, str]:
        try:
            t = float(t)
        except (TypeError, ValueError):
            t = math.nan
        last = self._last_t
        if not math.isfinite(t):
            return (last + self.settings.period if last is not None else 0.0), "fail-safe: time not finite"
        if last is not None and t < last - self._eps:
            return last + self.settings.period, f"fail-safe: time went backwards ({t:.6f} s after {last:.6f} s)"
        jump = max(10 * self.settings.period, self.settings.max_data_age)
        if last is not None and t - last > jump + self._eps:
            # Cycles were missed: the reference would jump. Plan from one period after the last.
            return last + self.settings.period, f"fail-safe: time jumped forward by {t - last:.6f} s"
        self._last_t = t
        return t, ""

    def _checked_robot_state(self, q) -> tuple[np.ndarray | None, str]:
        if q is None:
            return None, ""
        try:
            q = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            return None, "fail-safe: measured robot state malformed"
        if q.shape != (self.robot.nq,):
            return None, f"fail-safe: measured robot state has shape {q.shape}, expected ({self.robot.nq},)"
        if not math.isfinite(float(q.sum())):
            return None, "fail-safe: measured robot state not finite"
        return q, ""

    def _emergency(self, t: float, reason: str) -> SupervisorOutput:
        """After an internal error: keep executing a planned stop, or hold still."""
        self.reason = reason
        n = self.robot.nq
        try:
            if self.state in (State.REACTING, State.STOPPING) and self.stop is not None:
                self.state = State.STOPPING
                q, qd, qdd = self.stop.state_at(max(t, self.stop.t_start))
                cmd = Command(q, qd, qdd, math.nan)
            else:
                on_path = self.state in (State.MOVING, State.RESUMING) and self._last_command_q is not None
                self.state = State.STOPPED
                q = self._last_command_q if self._last_command_q is not None else self.path.q(0.0)
                self._rest_q = np.array(q, dtype=float)
                if on_path:
                    # Held at the last path reference: resume from that point of the path (not
                    # from the rest point of an earlier stop, which would make the reference jump).
                    self._rest_gamma = self._last_command_gamma
                    self.law = HoldLaw(self._rest_gamma)
                cmd = Command(self._rest_q.copy(), np.zeros(n), np.zeros(n), math.nan)
        except Exception:  # noqa: BLE001
            q = self._last_command_q if self._last_command_q is not None else np.zeros(n)
            cmd = Command(np.array(q, dtype=float), np.zeros(n), np.zeros(n), math.nan)
        diag = Diagnostics(t, self.state, math.nan, np.full(self.robot.n_ssl, math.nan), math.nan, math.nan,
                           math.nan, (-1, -1), True, reason, False, 0.0, False)
        return SupervisorOutput(cmd, diag)

    def _update(self, t: float, human: HumanObservation | None, q_measured: np.ndarray | None,
                input_problem: str) -> SupervisorOutput:
        eps = self._eps
        if self.state is State.REACTING and t >= self.stop.t_start - eps:
            self.state = State.STOPPING
        if self.state is State.STOPPING and t >= self.stop.t_end - eps:
            self._enter_stopped()
        if self.state is State.RESUMING and t >= self.law.t_start + self.law.blend - eps:
            self.state = State.MOVING

        checked = False
        if self.state in (State.MOVING, State.RESUMING):
            if self.law.state(t)[0] >= 1.0 - 1e-12:
                self._enter_done()
            else:
                bad = input_problem or self._human_problem(t, human)
                chk = self._check(t, self.law, human if not bad else None, q_measured)
                checked = True
                if bad or chk.danger:
                    self.reason = bad or chk.fault or (
                        f"danger: robot SSL {chk.pair[0] + 1} / human SSL {chk.pair[1] + 1}, "
                        f"margin {chk.margin:.3f} m")
                    self.state = State.REACTING
                    self.stop = chk.stop
                    self.stops.append(chk.stop)
                    self.n_stops += 1
        elif self.state is State.STOPPED:
            if self._rest_gamma >= 1.0 - 1e-12:
                self._enter_done()
            else:
                law = ResumeLaw(t, self._rest_gamma, self.settings.nominal_rate, self.settings.resume_blend)
                bad = input_problem or self._human_problem(t, human)
                if bad:
                    self.reason = bad
                    self._clear_since = math.nan
                else:
                    chk = self._check(t, law, human, q_measured)
                    checked = True
                    clear = not chk.danger and chk.margin >= self.settings.resume_hysteresis
                    if clear and not self._clear_since <= t:  # NaN: the first passed check
                        self._clear_since = t
                    if clear and t - self._clear_since >= self.settings.resume_dwell - eps:
                        self.state = State.RESUMING
                        self.law = law
                        self.reason = ""
                        self._clear_since = math.nan
                    elif not clear:
                        self._clear_since = math.nan
                        if chk.fault:
                            self.reason = chk.fault
        elif input_problem:
            self.reason = input_problem
        cmd = self._command(t)
        self._last_command_q = cmd.q
        self._last_command_gamma = cmd.gamma
        return SupervisorOutput(cmd, self._diagnostics(t, checked))

    # --- pieces -----------------------------------------------------------------------
    def _human_problem(self, t: float, human: HumanObservation | None) -> str:
        """Why the human data cannot be trusted this cycle ('' if it can)."""
        if human is None:
            return "fail-safe: human data missing"
        try:
            a, b, r = human.a, human.b, human.radius
            if not (type(a) is np.ndarray and a.dtype == np.float64):
                a = np.asarray(a, dtype=float)
            if not (type(b) is np.ndarray and b.dtype == np.float64):
                b = np.asarray(b, dtype=float)
            if not (type(r) is np.ndarray and r.dtype == np.float64):
                r = np.asarray(r, dtype=float)
            stamp = float(human.stamp)
        except (TypeError, ValueError, AttributeError):
            return "fail-safe: human data malformed"
        if a.ndim != 2 or a.shape[1] != 3 or b.shape != a.shape or r.shape != (a.shape[0],) or a.shape[0] == 0:
            return f"fail-safe: human data malformed (shapes {a.shape}, {b.shape}, {r.shape})"
        # A sum of finite numbers is finite (huge values that overflow are rejected too).
        if not (math.isfinite(float(a.sum()) + float(b.sum()) + float(r.sum())) and math.isfinite(stamp)):
            return "fail-safe: human data not finite"
        if r.min() < 0:
            return "fail-safe: negative human radius"
        age = t - stamp
        if age > self.settings.max_data_age + self._eps:
            return f"fail-safe: human data stale ({age * 1e3:.1f} ms old)"
        if age < -self._eps:
            return f"fail-safe: human data from the future ({-age * 1e3:.1f} ms ahead)"
        return ""

    def robot_points(self, q: np.ndarray) -> np.ndarray:
        """World positions of the robot's point frames at ``q``, (n_points, 3).

        The last result is kept: a simulation that measures the true clearance at the
        configuration the supervisor has just checked gets it without a second forward
        kinematics.
        """
        q = np.ascontiguousarray(q, dtype=float)
        key = q.tobytes()
        if key == self._fk_key:
            return self._fk_points
        if self._chain is not None:
            pts = self._chain.point_kinematics(q, self._zero_qd)[0]
        else:
            pts = frame_points(self.robot, self._data, q)
        self._fk_key, self._fk_points = key, pts
        return pts

    def _check(self, t: float, law: TimingLaw, human: HumanObservation | None,
               q_measured: np.ndarray | None) -> _Check:
        """One safety check of the motion under ``law`` from ``t``."""
        sep = self.settings.separation
        t_star = t + sep.reaction_time
        g0 = law.state(t)[0]
        g, gd, gdd = law.state(t_star)
        if g >= 1.0:
            # The robot reaches the end of its path before t*: it will be at rest there.
            g, gd, gdd = 1.0, 0.0, 0.0
        t_solve = time.perf_counter()
        problem = self.planner.problem(t_star, g, gd, gdd)
        t_s, flagged, fault = self._solve(problem, self._hint(t))
        # Building the problem is part of the solve (approach 3 integrates its stop there).
        solve_seconds = time.perf_counter() - t_solve
        if fault:
            self.n_solver_faults += 1
            prev = self._last
            if (prev is not None and prev.law is law and not prev.danger and not prev.fault
                    and prev.stop.t_start >= t - self._eps):
                # The stop planned one cycle ago under the same law passed its check: executing it
                # is what a detection one cycle earlier would have done.
                chk = _Check(prev.t_s, prev.stop, prev.r_sz, prev.s_h, -math.inf, math.nan, (-1, -1), True, True,
                             solve_seconds, law, fault)
                self._last = chk
                return chk
            # Otherwise the upper bound, the fail-safe choice of DEFAULTS.md.
            t_s, flagged = self.solver.settings.t_max, True
        else:
            self.t_prev = t_s
            self._history = (self._history[2], self._history[3], t, t_s) if not flagged else (math.nan,) * 4
            if flagged:
                self.n_flagged += 1
        if getattr(problem, "fallback", None) is not None:
            self.n_fallbacks += 1
        self._n_checks += 1
        if self.reference is not None and self._n_checks % self.reference_every == 0 and gd > 0.0:
            ref = self.reference.problem(t_star, g, gd, gdd)
            t_opt = ref.t_opt
            # Only where the bound t_min does not decide the approach's t_s.
            if t_opt > 0.0 and t_s > self.solver.settings.t_min * (1 + 1e-9) and not flagged:
                self.ts_ratios.append(t_s / t_opt)
        stop = problem.stop(t_s)
        s_r = self.pd.swept_distance(g0, g)
        s_s = stop.stopping_distance()
        r_sz = sep.safety_zone_radii(self._r_v, s_r, s_s)
        # S_h covers the stop that will run (approach 3's braking law sets its own duration),
        # and the age of the data: the person may have walked v_h (t - stamp) since it was taken.
        s_h = sep.human_distance(stop.t_s)
        if human is not None:
            s_h += sep.human_speed * max(t - float(human.stamp), 0.0)
        if human is None or fault:
            margin, dist, pair, danger = -math.inf, math.nan, (-1, -1), True
        else:
            q = q_measured  # finite (nq,) when given: _checked_robot_state
            if q is None:
                q = self.path.state(g0)[0]
            # The SSM test of danger_test, fused with the segment distances in one compiled call.
            margin, k, j, dist = closest_pair(self.robot_points(q), self._ssl_index,
                                              np.ascontiguousarray(human.a, dtype=float),
                                              np.ascontiguousarray(human.b, dtype=float), r_sz,
                                              np.asarray(human.radius, float) + s_h)
            pair, danger = (k, j), margin < 0.0
        chk = _Check(t_s, stop, r_sz, s_h, margin, dist, pair, danger, flagged, solve_seconds, law, fault)
        self._last = chk
        return chk

    def _hint(self, t: float) -> float:
        """A guess of this cycle's t_s for the solver's warm start.

        After two solves on the two cycles before this one, the linear extrapolation of t_s
        (typically within 1e-5 s of the new t_s while t_s itself moves by 1e-4 s per cycle);
        otherwise t_s,prev. The guess only decides where the refinement starts.
        """
        t2, ts2, t1, ts1 = self._history
        dt = self.settings.period
        if abs(t - t1 - dt) < 1e-3 * dt and abs(t1 - t2 - dt) < 1e-3 * dt:
            return 2.0 * ts1 - ts2
        return self.t_prev

    def _solve(self, problem, hint: float) -> tuple[float, bool, str]:
        """The solver's ``(t_s, flagged)`` checked, plus ``''`` or why it cannot be used.

        A solver that raises, or returns a t_s that is not finite, not positive or above
        t_max, or an unflagged t_s that breaks the constraints (re-checked here, one
        feasibility test), is a fault: :meth:`_check` then plans a fail-safe stop.
        """
        try:
            res = self.solver.solve(problem, self.t_prev, hint=hint)
            t_s, flagged = float(res.t_s), bool(res.flagged)
        except Exception as exc:  # noqa: BLE001 - any solver failure is a fault, not a crash
            return math.nan, True, f"fail-safe: solver error {type(exc).__name__}: {exc}"
        t_max = self.solver.settings.t_max
        # t_s = 0 is the time-optimal braking of a robot already at rest.
        if not 0.0 <= t_s <= t_max * (1 + 1e-9):  # NaN fails too
            return t_s, True, f"fail-safe: solver returned an out-of-range t_s = {t_s!r} s (allowed: [0, {t_max}] s)"
        if not flagged and not problem.is_feasible(t_s):
            return t_s, True, f"fail-safe: solver returned an infeasible t_s = {t_s:.4f} s"
        return t_s, flagged, ""

    def _enter_stopped(self) -> None:
        self.state = State.STOPPED
        self._rest_q = self.stop.final_configuration
        self._rest_gamma = self.stop.resume_gamma
        self.law = HoldLaw(self._rest_gamma)

    def _enter_done(self) -> None:
        self.state = State.DONE
        self.law = HoldLaw(1.0)
        self._rest_q = self.path.q(1.0)
        self._rest_gamma = 1.0

    def _command(self, t: float) -> Command:
        if self.state is State.STOPPING:
            q, qd, qdd = self.stop.state_at(t)
            return Command(q, qd, qdd, self.stop.path_gamma(t))
        if self.state in (State.STOPPED, State.DONE):
            n = self.robot.nq
            return Command(self._rest_q.copy(), np.zeros(n), np.zeros(n), self._rest_gamma)
        g, gd, gdd = self.law.state(t)
        return Command(*self.path.joint_reference(g, gd, gdd), g)

    def _diagnostics(self, t: float, checked: bool) -> Diagnostics:
        c = self._last
        if c is None:
            n = self.robot.n_ssl
            return Diagnostics(t, self.state, math.nan, np.full(n, math.nan), math.nan, math.nan,
                               math.nan, (-1, -1), False, self.reason, False, 0.0, checked)
        if self.state in (State.REACTING, State.STOPPING) and self.stop is not None:
            t_s = self.stop.t_s
        else:
            t_s = c.t_s
        return Diagnostics(t, self.state, t_s, c.r_sz, c.s_h, c.margin, c.distance, c.pair, c.danger,
                           self.reason, c.flagged and checked, c.seconds if checked else 0.0, checked)
