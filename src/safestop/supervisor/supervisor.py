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

The library's supervisor (the default :class:`SupervisorSettings`) also watches the assumptions
that faults break (:mod:`safestop.supervisor.monitors`), plans a fallback that meets the limits
when no t_s does (:mod:`safestop.stops.fallback`) and verifies every executed stop densely;
:meth:`SupervisorSettings.paper` is the paper's behaviour, which the study configuration sets.
"""

from __future__ import annotations

import math
import time
import weakref
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np

from safestop.geometry.distance_kernel import closest_pair
from safestop.numba_support import plain
from safestop.paths.path_dynamics import PathDynamics
from safestop.robot.kinematics import frame_points
from safestop.separation.protective_distance import human_separation
from safestop.stops.base import ShiftedStop, Stop
from safestop.stops.fallback import Fallback
from safestop.stops.planners import StopPlanner, default_chain, make_planner
from safestop.stops.solvers import ExactSolver, SQPSolver
from safestop.stops.time_optimal import TimeOptimalStopProblem
from safestop.supervisor import cycle
from safestop.supervisor import fast_cycle as fc
from safestop.supervisor.causes import NO_REASON, StopCause, StopReason
from safestop.supervisor.fast_cycle import ORDINARY, FastCycle
from safestop.supervisor.fast_cycle import refusal as fast_refusal
from safestop.supervisor.monitors import HumanSpeedMonitor, RestMonitor, TrackingMonitor
from safestop.supervisor.people import Crowd, HumanObservation, MonitorSettings, People, PersonSpeed
from safestop.supervisor.planning import PlannedStop, StopPlanning
from safestop.supervisor.settings import SupervisorSettings
from safestop.supervisor.speed_pool import NOTES
from safestop.supervisor.stop_schedule import AheadPlanner, AheadStops, ScheduledStop, law_start
from safestop.supervisor.workers import PlanningWorker, make_worker
from safestop.timing.laws import HoldLaw, NominalLaw, ResumeLaw, TimingLaw


class State(str, Enum):
    MOVING = "moving"
    REACTING = "reacting"
    STOPPING = "stopping"
    STOPPED = "stopped"
    RESUMING = "resuming"
    DONE = "done"


STATE_CODES = {s: i for i, s in enumerate(State)}
_STATES = tuple(State)
# The Python forms of the shared formulas (safestop.numba_support.formula).
_top_of_cycle, _warm_start_hint = plain(cycle.top_of_cycle), plain(cycle.warm_start_hint)
_is_danger, _resume_clear = plain(cycle.is_danger), plain(cycle.resume_clear)
_human_separation = plain(human_separation)
_path_done, _data_age, _above_v_h = plain(cycle.path_done), plain(cycle.data_age), plain(cycle.above_v_h)
_F64 = np.dtype(np.float64)
_MOVING, _RESUMING, _NO_CAUSE = State.MOVING, State.RESUMING, StopCause.NONE
_REACTING, _STOPPING, _STOPPED = State.REACTING, State.STOPPING, State.STOPPED
#: Below this margin [m] an ordinary cycle makes its planned stop ready for a decision (a stop
#: from the planning process is decoded when first read: 40-80 us in the cycle that decides).
#: The margin shrinks by a few millimetres per cycle at the people's speeds, so a decision is
#: tens of cycles away; above it most planned stops are never read.
PREPARE_MARGIN = 0.1
#: Within this many cycles of the path's end at the nominal rate, an ordinary cycle reads its
#: planned stop too: the cycle that reaches the end (a Python one) reports the last check, with
#: its stop, and would otherwise decode it.
PREPARE_END_CYCLES = 20


def _record_speed(o: list, mon: HumanSpeedMonitor, solo: PersonSpeed, stamp: float) -> None:
    """Record the speed window's step that a compiled cycle took (``o``: its ``out``), as
    ``HumanSpeedMonitor.update`` and ``PersonSpeed.observe`` do."""
    if stamp > mon._last_stamp:
        mon._last_stamp = stamp
        event = o[fc.EVENT]
        if event == 1.0:
            mon.outliers += 1
        elif event == 2.0:
            mon.restarts += 1
    mon._speed, mon._noise = o[fc.SPEED], o[fc.NOISE]
    solo.estimate, solo.v_used, solo.noise_margin = o[fc.ESTIMATE], o[fc.V], o[fc.NOISE_MARGIN]
    solo.note, solo._peak, solo._peak_t = NOTES[int(o[fc.NOTE])], o[fc.PEAK], o[fc.PEAK_T]
_CHANGING = (State.REACTING, State.STOPPING, State.RESUMING)


def rest_in_period(qd: np.ndarray, qdd: np.ndarray, t: float, t_end: float, period: float) -> np.ndarray:
    """The acceleration a stopping cycle at ``t`` commands: the stop's ``qdd``, or, when the stop
    comes to rest before the next cycle (``t_end`` < t + ``period``), the mean acceleration over
    the period, -qd / period (a new array), which a plant or drive that holds the command for the
    period follows to rest (``SupervisorSettings.rest_in_period``; docs/method.md)."""
    if t_end < t + period:
        return qd * (-1.0 / period)
    return qdd


@dataclass
class Command:
    """Reference for the tracking controller at this cycle."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    gamma: float


@dataclass
class Diagnostics:
    """What the supervisor computed and decided at this cycle.

    ``cause`` and ``detail`` say why the robot stops, holds or is latched
    (:mod:`safestop.supervisor.causes`; :attr:`StopCause.NONE` while it follows its law);
    :attr:`reason` is the readable text made of both. ``fault`` is the latched fault's
    readable reason ('' for none).
    """

    t: float
    state: State
    t_s: float
    r_sz: np.ndarray
    s_h: float
    margin: float
    distance: float
    pair: tuple[int, int]
    danger: bool
    solver_flagged: bool
    solve_seconds: float
    checked: bool
    human_speed: float = math.nan
    fallback: str = ""
    fault: str = ""
    cause: StopCause = StopCause.NONE
    detail: str = ""

    @property
    def reason(self) -> str:
        """The readable reason: ``"fail-safe: <label>: <detail>"``, ``"danger: <detail>"`` or ''."""
        return StopReason(self.cause, self.detail).text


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
    fault: StopReason = NO_REASON
    problem: object | None = None
    fallback: Fallback | None = None
    t_solver: float = math.nan
    s_r: np.ndarray | None = None
    speed: float = math.nan
    age: float = 0.0
    noise: float = 0.0
    speed_note: str = ""
    #: Whether ``stop`` passed the dense check (verified supervisor), and how much the
    #: refinement added to the solver's t_s [s].
    verified: bool = False
    verify_added: float = 0.0
    #: Planning ahead: whether the stop is the kept time-optimal braking (None: see ``problem``).
    kept_braking: bool | None = None


@dataclass(frozen=True)
class CheckRecord:
    """A passed safety check run outside the supervisor (by the compiled cycle), as
    :meth:`Supervisor.resume_cycle_state` takes it back: the check of the cycle at ``t`` under the
    current law (or, at rest, under the resume law that would start at ``t``).

    Attributes
    ----------
    t
        Time of the cycle [s].
    t_star, gamma, gamma_dot, gamma_ddot
        t* = t + t_r and the law's path state there.
    t_s
        The stop time found (that of the stop which would run).
    s_h, margin, distance, pair
        S_h [m], the SSM test's smallest margin [m], its pair's axis distance [m] and the pair
        (robot SSL, human SSL).
    age
        Age of the person's data [s].
    r_sz
        r_SZ of each robot SSL [m], (n_ssl,).
    """

    t: float
    t_star: float
    gamma: float
    gamma_dot: float
    gamma_ddot: float
    t_s: float
    s_h: float
    margin: float
    distance: float
    pair: tuple[int, int]
    age: float
    r_sz: np.ndarray


@dataclass(frozen=True)
class CycleState:
    """What a loop that runs the supervisor's no-decision cycles needs of it
    (:meth:`Supervisor.cycle_state`); read only: the loop hands back what it changed as a
    :class:`CycleProgress`.

    Attributes
    ----------
    state, law, stop
        The state machine's state, the timing law, the stop planned or executed (or None).
    t_prev
        t_s,prev of the solver.
    history
        (t, t_s) of the last two successful solves, ``(t2, ts2, t1, ts1)``, for the warm start.
    n_checks
        Safety checks so far (the time-optimal reference runs every ``reference_every``-th).
    rest_gamma, rest_q
        Where the robot rests (or last rested): gamma and the joint configuration (None before
        a first rest).
    last_t_s, last_s_h, last_margin, last_distance, last_r_sz
        The last check's figures (NaN and None before a first check).
    human_speed_used
        The speed S_h uses [m/s] (v_h with the human-speed monitor off).
    noise_margin
        What S_h adds for the tracking noise [m] (0 with the monitor off).
    fault
        The latched fault ('' for none).
    braking_kept
        The braking fallback is kept until the next rest (a check then plans differently).
    time_tolerance
        How early [s] a transition at an instant may happen (a rounded time stamp).
    """

    state: State
    law: TimingLaw
    stop: Stop | None
    t_prev: float
    history: tuple[float, float, float, float]
    n_checks: int
    rest_gamma: float
    rest_q: np.ndarray | None
    last_t_s: float
    last_s_h: float
    last_margin: float
    last_distance: float
    last_r_sz: np.ndarray | None
    human_speed_used: float
    noise_margin: float
    fault: str
    braking_kept: bool
    time_tolerance: float


@dataclass(frozen=True)
class CycleProgress:
    """What a loop of no-decision cycles changed (:meth:`Supervisor.resume_cycle_state`).

    Attributes
    ----------
    t
        Time of the last cycle it ran [s].
    t_prev, history, n_checks
        As in :class:`CycleState`, after the loop's checks.
    ts_ratios
        The ratios t_s / t_s,opt of the time-optimal references it computed, in order.
    command_q, command_gamma
        The last command's joint reference and gamma (NaN off the path).
    last_check
        Its last check, or None when it ran none.
    """

    t: float
    t_prev: float
    history: tuple[float, float, float, float]
    n_checks: int
    ts_ratios: tuple[float, ...]
    command_q: np.ndarray
    command_gamma: float
    last_check: CheckRecord | None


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
        passes), instead of on the nominal law at ``t0`` (the paper's study). ``None`` (default):
        ``settings.start_stopped``, true for the library's :class:`SupervisorSettings` and false
        for :meth:`SupervisorSettings.paper`.
    gamma0
        Where on the path the supervisor starts (default 0: its start): the nominal law passes
        gamma0 at ``t0``, or the robot rests there.
    worker
        With ``settings.planning == "ahead"``: who plans the stops ahead of time, ``"process"``
        (default: a child process, so that ``update`` is bounded in time), ``"thread"`` (a
        background thread), ``"inline"``
        (in the ``update`` that asks, released at once: simulations, reproducible) or a
        :class:`~safestop.supervisor.workers.PlanningWorker`. Call :meth:`close` when done.
    fast_cycle
        Run the ordinary cycles (moving or resuming, the planned stop ready, no danger, no bad
        data, no fault, no state change) in one compiled call
        (:mod:`safestop.supervisor.fast_cycle`), with the same results as the Python cycle's;
        False: every cycle in Python. Where the fast path does not implement the settings,
        every cycle runs in Python and :attr:`fast_cycle_refusal` says why.

    Notes
    -----
    The library's defaults are the safe ones (docs/method.md, "Fallback chain", "Verified
    stops", "Monitors"): the fallback chain when no t_s passes, executed stops refined until
    the dense check passes, the tracking, rest and human-speed monitors, and the start at rest.
    A tracking or rest fault, or a stop off the path, latches :attr:`fault` until
    :meth:`reset_faults`.
    """

    def __init__(self, pd: PathDynamics, planner: StopPlanner, solver: ExactSolver | SQPSolver,
                 settings: SupervisorSettings | None = None, t_prev0: float | None = None,
                 reference: StopPlanner | None = None, reference_every: int = 10, t0: float = 0.0,
                 start_stopped: bool | None = None, worker: str | PlanningWorker = "process",
                 gamma0: float = 0.0, fast_cycle: bool = True) -> None:
        self.pd = pd
        self.path = pd.path
        self.robot = pd.robot
        self.planner = planner
        self.solver = solver
        self.settings = settings or SupervisorSettings()
        self._mean_last_period = self.settings.rest_in_period == "mean"
        self.t_prev = solver.settings.t_max if t_prev0 is None else float(t_prev0)
        self.state = State.MOVING
        gamma0 = float(gamma0)
        if not 0.0 <= gamma0 <= 1.0:
            raise ValueError(f"gamma0 must be in [0, 1], got {gamma0!r}")
        self.law: TimingLaw = NominalLaw(float(t0), gamma0, self.settings.nominal_rate)
        self.stop: Stop | None = None
        #: Why the robot stops, holds or is latched (false while it follows its law).
        self.reason: StopReason = NO_REASON
        self.n_stops = 0
        self.stops: list[Stop] = []
        self.reference = reference
        self.reference_every = max(int(reference_every), 1)
        self.ts_ratios: list[float] = []
        self._n_checks = 0
        self._last_command_gamma = gamma0
        self._last_t = float(t0) - self.settings.period
        self._last_command_q: np.ndarray | None = None
        self._last_fast: tuple | None = None  # the fields of a check a compiled cycle recorded
        self._fast_check: tuple | None = None  # the check of a compiled call that found this cycle not ordinary
        self._robot_ok: tuple | None = None  # (q, qd) that call found good
        self._human_ok = self._speed_ok = None  # the observation whose data (and speed step) it found good
        self._last_c: _Check | None = None
        self._rest_q: np.ndarray | None = None
        self._rest_gamma = gamma0
        self._clear_since = math.nan  # first cycle of the current run of passed resume checks
        s = self.settings
        if start_stopped is None:
            start_stopped = s.start_stopped
        self._tracking = TrackingMonitor(s.tracking_limit) if s.tracking_limit is not None else None
        self._rest = RestMonitor(s.rest_speed_limit) if s.rest_speed_limit is not None else None
        ms = MonitorSettings(s.separation.human_speed, s.human_speed_max, s.human_speed_window, s.period,
                             s.human_speed_memory, s.human_noise_factor)
        # The one person of observations without identities, and the people of those with.
        self._solo = PersonSpeed(ms)
        self._speed = self._solo.monitor
        self._people = People(ms, s.max_data_age)
        self._crowd: Crowd | None = None
        #: A latched fault (false for none): the robot stays stopped until :meth:`reset_faults`.
        self.fault: StopReason = NO_REASON
        self._off_path = False
        self.human_speed = math.nan
        self._v_used = s.separation.human_speed
        self._speed_model = s.separation.speed_model_code
        self._noise_margin = 0.0
        self._v_note = ""
        self._keep_braking = False
        self._prev_q: np.ndarray | None = None
        self._prev_q_t = math.nan
        #: Counters of the monitors, fallbacks and verified stops (see :meth:`counters`).
        self.n_tracking_faults = 0
        self.n_rest_faults = 0
        self.n_speed_stops = 0
        self.n_speed_checks = 0
        #: The executed stops that came from the fallback chain.
        self.fallback_stops: list[Stop] = []
        self.n_verified = 0
        self.verify_added = 0.0
        if start_stopped:
            self.state = State.STOPPED
            self.law = HoldLaw(gamma0)
            self._rest_q = np.array(self.path.q(gamma0), dtype=float)
        # Where the robot rests when done (the cycle that gets there does not evaluate the path).
        self._end_q = np.array(self.path.q(1.0), dtype=float)
        self._end_near = cycle.END_OF_PATH - PREPARE_END_CYCLES * self.settings.period * self.settings.nominal_rate
        self._data = self.robot.create_data()
        self._chain = default_chain(self.robot)
        #: Plans the stop of a check made in this cycle (the paper's behaviour, and the study).
        self._planning = StopPlanning(pd, planner, solver, fallback=s.fallback, verified_stops=s.verified_stops,
                                      chain=self._chain)
        self._stop_request = NO_REASON
        self._n_flagged_ahead = 0
        self._ahead_law = self._ahead_law0 = None
        self._resume_at_zero: ResumeLaw | None = None
        self._rest_step = 0  # (_prepare_rest's step for the stop being executed)
        #: The stops planned ahead of time (settings.planning == "ahead"), else None.
        self._ahead: AheadStops | None = None
        self._zero_qd = np.zeros(self.robot.nq)
        self._fk_key: bytes | None = None
        # (time, t_s) of the last two successful solves, for the solver's warm start.
        self._history: tuple[float, float, float, float] = (math.nan,) * 4
        self._ssl_index = np.ascontiguousarray(self.robot.ssl_point_index, dtype=np.int64)
        # The robot SSLs as a danger's reason names them (formatted once: a decision cycle's time).
        names = self.robot.ssl_names
        self._robot_labels = [f"robot SSL {k + 1}" + (f" ({names[k]})" if k < len(names) else "")
                              for k in range(self.robot.n_ssl)]
        self._fk_points: np.ndarray | None = None
        self._r_v = self.robot.ssl_radii
        self._eps = 1e-9
        #: The fast path's attempt at this cycle asked the worker already: (t, index) (see update).
        self._refilled: tuple[float, int] | None = None
        self._fast: FastCycle | None = None
        #: Why the ordinary cycles run in Python ('' when they run compiled).
        self.fast_cycle_refusal = "switched off (fast_cycle=False)"
        if s.planning == "ahead":
            self._ahead = self._plan_ahead(worker)
            if self.state is State.STOPPED:
                self._ahead.prime(self._resume_law(0.0))
            else:
                self._ahead.prime(self.law.shifted(-law_start(self.law)))
            # A supervisor dropped without close(): its worker is told to end, without waiting
            # for it (the collection that finalizes it may run inside another one's cycle).
            weakref.finalize(self, self._ahead.close, False)
            self._warm_up()
        if fast_cycle:
            self.fast_cycle_refusal = fast_refusal(self, Supervisor)
            if not self.fast_cycle_refusal:
                self._fast = FastCycle(self)
                if self.state is State.STOPPED and self._ahead is not None:
                    # The first call's check at rest, written now (its stops were primed).
                    self._set_rest(self._ahead.schedule, self._resume_at_zero)

    @property
    def chain(self):
        """The compiled kinematic chain of the robot (None without one)."""
        return self._chain

    # --- the hand-over to a loop of no-decision cycles (the compiled cycle) ---------------
    def cycle_state(self) -> CycleState:
        """The state a loop of no-decision cycles carries on from (see :class:`CycleState`)."""
        c = self._last
        nan = math.nan
        return CycleState(
            state=self.state, law=self.law, stop=self.stop, t_prev=self.t_prev, history=self._history,
            n_checks=self._n_checks, rest_gamma=self._rest_gamma, rest_q=self._rest_q,
            last_t_s=c.t_s if c is not None else nan, last_s_h=c.s_h if c is not None else nan,
            last_margin=c.margin if c is not None else nan, last_distance=c.distance if c is not None else nan,
            last_r_sz=c.r_sz if c is not None else None, human_speed_used=self._v_used,
            noise_margin=self._noise_margin, fault=self.fault, braking_kept=self._keep_braking,
            time_tolerance=self._eps)

    def resume_cycle_state(self, progress: CycleProgress) -> None:
        """Take back what a loop of no-decision cycles changed, as if :meth:`update` had run them.

        Its cycles took no decision: the state, the law and the stop are the same; a last check
        becomes this supervisor's last check (with its stop problem rebuilt from the path state
        at t*), and at rest it ends the run of passed resume checks (the loop's all failed).
        """
        self.t_prev = float(progress.t_prev)
        self._history = tuple(float(x) for x in progress.history)
        self._n_checks = int(progress.n_checks)
        self.ts_ratios.extend(progress.ts_ratios)
        self._last_t = float(progress.t)
        self._last_command_q = progress.command_q
        self._last_command_gamma = float(progress.command_gamma)
        self._fk_key = None  # the loop ran its own forward kinematics
        c = progress.last_check
        if c is None:
            return
        if self.state is State.STOPPED:
            self._clear_since = math.nan
            law = ResumeLaw(c.t, self._rest_gamma, self.settings.nominal_rate, self.settings.resume_blend)
        else:
            law = self.law
        problem = self.planner.problem(c.t_star, c.gamma, c.gamma_dot, c.gamma_ddot)
        s_r = self.pd.swept_distance(law.state(c.t)[0], c.gamma)
        self._last = _Check(t_s=c.t_s, stop=problem.stop(c.t_s), r_sz=c.r_sz, s_h=c.s_h, margin=c.margin,
                            distance=c.distance, pair=c.pair, danger=False, flagged=False, seconds=math.nan,
                            law=law, fault=NO_REASON, problem=problem, fallback=None, t_solver=c.t_s, s_r=s_r,
                            speed=self._v_used, age=c.age, noise=self._noise_margin, speed_note=self._v_note)

    # --- stops planned ahead of time ---------------------------------------------------
    def _plan_ahead(self, worker) -> AheadStops:
        s = self.settings
        # The worker's own planner and chain: it runs beside the cycle and shares no scratch memory.
        chain = default_chain(self.robot)
        planner = make_planner(self.planner.name, self.pd, self.planner.constraints, chain=chain)
        planning = StopPlanning(self.pd, planner, self.solver, fallback=s.fallback, verified_stops=s.verified_stops,
                                chain=chain)
        spacing = s.plan_spacing * s.period
        ahead = max(int(math.ceil(s.plan_horizon / spacing - 1e-9)), 1)
        return AheadStops(make_worker(worker), AheadPlanner(planning, self.solver.settings.t_max),
                          s.separation.reaction_time, spacing, ahead)

    def _warm_up(self) -> None:
        """Call the cycle's compiled kernels once, at set-up: a first call loads them (tens of
        milliseconds), which no cycle may wait for."""
        g = self._rest_gamma
        q = np.ascontiguousarray(self.path.q(g), dtype=float)
        self._fk_key = None
        pts = self.robot_points(q)
        far = np.array([[1e3, 1e3, 1e3]])
        r = np.zeros(self.robot.n_ssl)
        closest_pair(pts, self._ssl_index, far, far, r, np.zeros(1))
        self.pd.swept_distance(g, g)
        self.path.joint_reference(g, 0.0, 0.0)
        self._fk_key = None
        self._resume_law(0.0)
        if self._tracking is not None:  # pure checks
            self._tracking.check(q, q)
        if self._rest is not None:
            self._rest.check(np.zeros_like(q))
        if self._speed is not None:  # a monitor of its own: this one's window stays empty
            mon = HumanSpeedMonitor(self.settings.human_speed_window, self.settings.period)
            for k in range(3):
                mon.update(far + 1e-3 * k, far + 1e-3 * k, k * self.settings.period)
        self._people.warm_up()  # (the several-people path's kernels)
        # One check and one command of the first cycle, their results dropped: the memory the
        # cycle works in is touched once here (after the worker's fork, each page is copied on
        # its first write).
        sch = self._ahead.schedule
        law = self.law if self.state is not State.STOPPED else self._resume_law(self._last_t + self.settings.period)
        t = law_start(law)
        if sch is not None and 0 in sch.entries and sch.entries[0].plan is not None:
            obs = HumanObservation(far, far, np.zeros(1), t)
            self._human_problem(t, obs)  # (pure)
            self._scheduled_check(t, law, t, sch.entries[0], obs, q)
            SupervisorOutput(self._command(t), self._diagnostics(t, True))
            # What the first cycle of a stop calls of it (a stop class's kernels load on first use).
            stop = sch.entries[0].stop(t)
            stop.state_at(t)
            stop.path_gamma(t)
            self._last, self._n_checks, self._n_flagged_ahead, self.n_speed_checks = None, 0, 0, 0
        self._command(t)
        self._fk_key = None

    def _resume_law(self, t: float, gamma: float | None = None) -> ResumeLaw:
        """The resume law that would start at ``t`` from the rest point (or from ``gamma``;
        built once per rest point, then shifted: its validation costs more than the shift)."""
        key = self._rest_gamma if gamma is None else gamma
        if self._resume_at_zero is None or self._resume_at_zero.gamma0 != key:
            self._resume_at_zero = ResumeLaw(0.0, key, self.settings.nominal_rate, self.settings.resume_blend)
        return self._resume_at_zero.shifted(t)

    def _prepare_rest(self) -> None:
        """While reacting and braking (planning ahead): request the first stops of the resume
        law from the stop's rest point, so that the cycle that comes to rest finds them planned
        (it would otherwise start a new schedule and hand its first jobs over, the costliest
        cycle of a stop), and the robot can resume as soon as the way is clear. What the cycle
        that comes to rest reads is made ready here, in cycles that decide nothing: the rest
        configuration (kept by the stop), the stop its first check takes (a stop from the
        planning process is decoded when first read) and the compiled rest cycle's check.
        The first three cycles after the decision take one step each (together they cost the
        first of them up to 400 us): the rest configuration, the resume law, its schedule;
        then every cycle hands the schedule's next jobs over and takes what is ready."""
        stop = self.stop
        step = self._rest_step
        if step < 3:
            self._rest_step = step + 1
            if step == 0:
                stop.final_configuration  # noqa: B018 - computed once, here rather than at rest
            elif step == 1:
                self._resume_law(0.0, stop.resume_gamma)  # (built once per rest point)
            else:
                self._ahead.use(self._resume_at_zero)  # (a new schedule: the old one's jobs cancelled)
            return
        sch = self._ahead.use(self._resume_at_zero)
        self._ahead.refill(0)
        e = sch.entries.get(0)
        if e is not None and e.plan is not None:
            e.plan.stop  # noqa: B018
            f = self._fast
            if f is not None and (sch is not f.rest_schedule or e is not f.rest_at):
                self._set_rest(sch, self._resume_at_zero)

    def close(self) -> None:
        """Stop the planning worker (the supervisor must not be updated afterwards)."""
        if self._ahead is not None:
            self._ahead.close()

    def request_stop(self, detail: str = "") -> None:
        """Stop now and stay at rest until :meth:`clear_stop_request`: what a control loop calls
        when it knows it cannot call :meth:`update` in time (a pause, a mode change).

        The next :meth:`update` starts a fail-safe stop with the cause
        :attr:`StopCause.STOP_REQUESTED` and ``detail``; the robot does not resume while the
        request stands.
        """
        self._stop_request = StopReason(StopCause.STOP_REQUESTED, detail)

    def clear_stop_request(self) -> None:
        """Withdraw :meth:`request_stop`: the robot resumes once its resume check passes."""
        self._stop_request = NO_REASON

    @property
    def n_fast_cycles(self) -> int:
        """Cycles that ran compiled (:mod:`safestop.supervisor.fast_cycle`; 0 without the fast path)."""
        return self._fast.n_cycles if self._fast is not None else 0

    @property
    def n_late_plans(self) -> int:
        """Checks whose planned stop was not ready (each started a fail-safe stop)."""
        return self._ahead.n_late if self._ahead is not None else 0

    def accepts_human_data(self, t: float, human: HumanObservation | None) -> bool:
        """Whether a check at ``t`` would use ``human`` as it is (present, well formed, finite, not
        stale, and nobody in it missing: a missing person's held placement is the supervisor's)."""
        return not self._human_problem(t, human) and not getattr(human, "missing", ())

    # --- the per-cycle call -----------------------------------------------------------
    def update(self, t: float, human: HumanObservation | None,
               q_measured: np.ndarray | None = None, qd_measured: np.ndarray | None = None, *,
               fault: StopReason | None = None) -> SupervisorOutput:
        """One control cycle at time ``t``: decide, and return the reference for ``t``.

        Never raises: a time that is not finite or goes backwards, a measured robot state that
        is not a finite (nq,) vector, and bad human data all start a stop (fail-safe) with
        its cause and detail in :attr:`Diagnostics.cause` and :attr:`Diagnostics.detail`;
        so does a solver that raises or returns an unusable t_s (not finite, not in [0, t_max],
        or infeasible), which executes the stop planned one cycle earlier or, without one, the
        stop of duration t_max; and so does an
        unexpected internal error, after which the supervisor keeps the robot on the stop it
        was executing or holds it.

        ``qd_measured`` (optional) feeds the rest monitor; without it the joint speed is the
        difference of successive measured positions.

        ``fault`` (optional) is a problem the caller found in its own inputs before they reached
        this call (a message it could not decode, a sensor that went quiet): a
        :class:`StopReason` whose cause is fail-safe. This cycle then starts a fail-safe stop
        with it, as for bad data given here.
        """
        self._refilled = self._fast_check = self._robot_ok = self._human_ok = self._speed_ok = None
        if self._fast is not None and fault is None:
            try:
                out = self._fast_update(t, human, q_measured, qd_measured)
            except Exception:  # noqa: BLE001 - before it commits anything: the Python cycle decides
                out = None
            if out is not None:
                return out
        t, time_problem = self._checked_time(t)
        ok = self._robot_ok
        if ok is not None and ok[0] is q_measured and ok[1] is qd_measured:
            # The compiled call found these arrays finite float64 (nq,) vectors, each value at
            # most 1e150 in size: what _checked_robot_state would find, returning them as they are.
            robot_problem = NO_REASON
        else:
            q_measured, robot_problem = self._checked_robot_state(q_measured, "joint positions q_measured")
            if qd_measured is not None:
                qd_measured, speed_problem = self._checked_robot_state(qd_measured, "joint speeds qd_measured")
                robot_problem = robot_problem or speed_problem
        try:
            if fault is not None and not (isinstance(fault, StopReason) and fault.cause.fail_safe):
                fault = StopReason(StopCause.INTERNAL_ERROR, f"fault: must be a fail-safe StopReason, got {fault!r}")
            return self._update(t, human, q_measured,
                                time_problem or robot_problem or fault or self._stop_request, qd_measured)
        except Exception as exc:  # noqa: BLE001 - the control loop must get a command
            return self._emergency(t, StopReason(StopCause.INTERNAL_ERROR, f"{type(exc).__name__}: {exc}"))

    def _fast_update(self, t, human, q, qd) -> SupervisorOutput | None:
        """This cycle in one compiled call if it is ordinary (:mod:`safestop.supervisor.fast_cycle`),
        with what :meth:`_update` would return and record; None, with nothing changed that the
        Python cycle would not change alike, when it is not (or when an input is not of the
        types the call takes).

        Every operation here is paid by most cycles: the arrays' shapes are checked by the call,
        and the check is recorded for later (:attr:`_last` builds it when a Python cycle reads
        it)."""
        state = self.state
        if self._stop_request.cause is not _NO_CAUSE or self.fault.cause is not _NO_CAUSE:
            return None
        braking = state is not _MOVING and state is not _RESUMING  # (or at rest)
        if braking and state is not _REACTING and state is not _STOPPING and state is not _STOPPED:
            return None
        f = self._fast
        # The time check of _checked_time: only a call that advances within the watchdog's limit.
        if type(t) is not float:
            if not isinstance(t, float):
                return None
            t = float(t)
        if not self._eps < t - self._last_t <= f.late_limit:
            return None
        # The types of _checked_robot_state and _human_problem (their shapes and values: the call).
        if type(q) is not np.ndarray or q.dtype != _F64 or q.ndim != 1:
            return None
        if qd is not None and (type(qd) is not np.ndarray or qd.dtype != _F64 or qd.ndim != 1):
            return None
        if type(human) is not HumanObservation or human.person is not None or human.missing:
            return None
        a, b, r, stamp = human.a, human.b, human.radius, human.stamp
        if (type(a) is not np.ndarray or type(b) is not np.ndarray or type(r) is not np.ndarray
                or a.dtype != _F64 or b.dtype != _F64 or r.dtype != _F64 or a.ndim != 2 or b.ndim != 2
                or r.ndim != 1):
            return None
        if type(stamp) is not float:
            if not isinstance(stamp, float):
                return None
            stamp = float(stamp)
        if braking:
            if state is _STOPPED:
                return self._fast_rest(t, human, q, qd, a, b, r, stamp)
            return self._fast_brake(t, human, q, qd, a, b, r, stamp)
        # _ahead_check: the law's schedule, as the Python cycle would take it.
        law, ahead = self.law, self._ahead
        sch = ahead.schedule
        if law is not f.law or state is not f.state or sch is not f.schedule:
            if law is not self._ahead_law or sch is None or sch.law != self._ahead_law0:
                return None
            f.set_law(law, state, STATE_CODES[state], law_start(law), sch)
        j = sch.index_for(t - f.start, self._eps)
        e = sch.entries.get(j)
        if e is None:  # (else the refill comes after the check, as in _ahead_check)
            ahead.refill(j)
            self._refilled = (t, j)
            e = sch.entries.get(j)
            if e is None:
                return None
        if e is not f.entry:  # (an entry is immutable: checked once, when it is set)
            if e.plan is None or e.plan.fault:
                return None
            f.set_entry(e)
        solo = self._solo
        mon = solo._mon
        if not f.takes(a.shape[0], mon):
            return None
        middle, entry_point = f._middle, f._entry_point
        # The command's and the zone's arrays: new ones every cycle, as the Python cycle's.
        c3, z2 = np.empty(f.q3), np.empty(f.ssl2)
        cq, cqd, cqdd, r_sz, s_r = c3[0], c3[1], c3[2], z2[0], z2[1]
        if mon is not None:
            entry_point(f.par, f.plan, f.s_s, t, q, qd if qd is not None else q, qd is not None, a, b, r, stamp,
                        mon._last_stamp, mon._speed, mon._noise, solo._peak, solo._peak_t, 0.0, 0.0, *middle,
                        cq, cqd, cqdd, r_sz, s_r)
        else:
            entry_point(f.par, f.plan, f.s_s, t, q, q, False, a, b, r, stamp, 0.0, 0.0, 0.0, 0.0, 0.0, solo.v_used,
                        solo.noise_margin, *middle, cq, cqd, cqdd, r_sz, s_r)
        o, status = self._call_result(human, mon, solo, stamp, q, qd)
        if status != ORDINARY:
            if status == fc.DANGER and o[fc.MARGIN] == o[fc.MARGIN]:
                # The check failed: commit to its stop here, as the Python cycle would.
                return self._fast_decision(t, human, q, o, e, f.start, law, Command(cq, cqd, cqdd, o[fc.G]),
                                           r_sz, s_r)
            if status == fc.DANGER or status == fc.TRACKING:
                # The call made the whole check: the Python cycle that decides takes it.
                f.n_python[fc.DANGER] += status == fc.DANGER
                self._keep_check(t, e, human, q, o, r_sz, s_r)
            return None
        # The cycle is ordinary: record what _update records.
        if self._refilled is None:
            ahead.refill(j)
        f.n_cycles += 1
        new = int(o[fc.STATE_AFTER])
        if new != f.state_code:  # (resuming to moving at the end of the blend)
            self.state = state = _STATES[new]
        self._record_call(t, q)
        out = self._checked_output(t, state, o, e, f.start, law, Command(cq, cqd, cqdd, o[fc.G]), r_sz, s_r, False,
                                   f.figures)
        if o[fc.MARGIN] < PREPARE_MARGIN or o[fc.G] >= self._end_near:
            # A decision (or the path's end) may be near: the stops it would take (this
            # instant's, or the next one's when the instant advances) are read, so decoded,
            # now rather than in that cycle.
            e.plan.stop  # noqa: B018
            nxt = sch.entries.get(j + 1)
            if nxt is not None and nxt.plan is not None:
                nxt.plan.stop  # noqa: B018
        elif j + 1 not in sch.entries:
            # The planning process is behind: should the next instant's stop still be missing in
            # its cycle, that cycle fails safe on this check's stop (planning late), so it is
            # read now. Unpickled there, cold, it cost that cycle 110-250 us (a 1 h soak; stops now
            # cross flat, 1.5x cheaper to read cold).
            e.plan.stop  # noqa: B018
        return out

    def _fast_decision(self, t: float, human, q, o: list, e: ScheduledStop, start: float, law, cmd: Command,
                       r_sz, s_r) -> SupervisorOutput:
        """The cycle whose compiled call (``o``) found danger with the planned stop ``e`` of
        ``law`` (started at ``start``): what :meth:`_update` does after the same check, without
        its input checks (the call made them) or the check itself (its figures are the call's:
        ``_compiled_check``). The commit, the reason and the diagnostics are the Python cycle's
        own methods; the command is the law's at t (the stop brakes at t* > t)."""
        f = self._fast
        f.n_cycles += 1
        f.n_decisions += 1
        self._record_call(t, q)
        self._keep_call_check(o, e, start, law, r_sz, s_r, True)
        chk = self._last
        self._commit(chk, self._danger(chk, human))
        self._last_command_q = cmd.q
        self._last_command_gamma = cmd.gamma
        return SupervisorOutput(cmd, self._diagnostics(t, True))

    def _fast_brake(self, t: float, human, q, qd, a, b, r, stamp: float) -> SupervisorOutput | None:
        """This reacting or stopping cycle in one compiled call (:func:`fast_cycle.braking_cycle`)
        if it is ordinary, as :meth:`_fast_update` for a moving one (its time and input types
        checked there); None, with nothing changed, when it is not."""
        f = self._fast
        state, stop = self.state, self.stop
        if stop is not f.brake_stop or state is not f.brake_state:
            if stop is None or not f.set_brake(stop, state, STATE_CODES[state]):
                return None
        if state is _REACTING:
            law = self.law
            if law is not f.law:  # (the law the robot follows until it brakes)
                if type(law) is not NominalLaw and type(law) is not ResumeLaw:
                    return None
                f.set_law(law, state, STATE_CODES[state], law_start(law), None)
        solo = self._solo
        mon = solo._mon
        if not f.takes(a.shape[0], mon):
            return None
        cq, cqd, cqdd = np.empty(f.q3)
        if mon is not None:
            f.brake_entry(f.par, f.plan, f.brake, f.poly, t, q, qd if qd is not None else q, qd is not None, a, b, r,
                          stamp, mon._last_stamp, mon._speed, mon._noise, solo._peak, solo._peak_t, *f.brake_middle,
                          cq, cqd, cqdd)
        else:
            f.brake_entry(f.par, f.plan, f.brake, f.poly, t, q, q, False, a, b, r, stamp, 0.0, 0.0, 0.0, 0.0, 0.0,
                          *f.brake_middle, cq, cqd, cqdd)
        o, status = self._call_result(human, mon, solo, stamp, q, qd)
        if status != ORDINARY:
            if status == fc.AT_REST:
                # The stop ends: enter the rest, and this cycle is one at rest (as in _update).
                self._enter_stopped()
                out = self._fast_rest(t, human, q, qd, a, b, r, stamp)
                f.n_python[fc.AT_REST] += out is None
                return out
            return None
        # The cycle is ordinary: do and record what _update does.
        f.n_cycles += 1
        f.n_brake_cycles += 1
        new = int(o[fc.STATE_AFTER])
        if new != STATE_CODES[state]:  # (reacting to stopping: braking begins)
            self.state = _STATES[new]
        self._record_call(t, q)
        if self._ahead is not None:  # (no fault: the caller checked)
            self._prepare_rest()
        g = o[fc.G]
        self._last_command_q = cq
        self._last_command_gamma = g
        if self._mean_last_period and self.state is _STOPPING:
            cqdd = rest_in_period(cqd, cqdd, t, stop.t_end, self.settings.period)
        return SupervisorOutput(Command(cq, cqd, cqdd, g), self._diagnostics(t, False))

    def _fast_rest(self, t: float, human, q, qd, a, b, r, stamp: float) -> SupervisorOutput | None:
        """This cycle at rest in one compiled call (:func:`fast_cycle.rest_cycle`) if it is
        ordinary, as :meth:`_fast_update` for a moving one: its check of the resume law that
        would start at t (``_ahead_check`` at rest, with the first stop of the rest point's
        schedule), and the resume dwell's bookkeeping; the cycle that resumes, and any other,
        runs in Python (None, with nothing changed)."""
        f, ahead = self._fast, self._ahead
        gamma = self._rest_gamma
        law0 = self._resume_at_zero
        if ahead is None or _path_done(gamma) or law0 is None or law0.gamma0 != gamma:
            return None
        sch = ahead.schedule
        if sch is not f.rest_schedule and (sch is None or sch.law != law0):
            return None
        ahead.refill(0)  # (the check at rest uses the stop of the schedule's first braking instant)
        self._refilled = (t, 0)
        if (sch is not f.rest_schedule or sch.entries.get(0) is not f.rest_at) and not self._set_rest(sch, law0):
            return None  # (else it is written: by _prepare_rest, or by an earlier cycle at rest)
        e = f.rest_at
        start = law0.t_start + t  # (the resume law shifted to t, as _resume_law places it)
        pl = f.rest_plan
        pl[fc.L_T0] = start
        pl[fc.E_BRAKE_AT] = start + e.brake_time
        solo = self._solo
        mon = solo._mon
        if not f.takes(a.shape[0], mon):
            return None
        middle = f._middle
        prev = self._prev_q
        f.rest[fc.R_HAS_PREV], f.rest[fc.R_PREV_T] = (1.0, self._prev_q_t) if prev is not None else (0.0, 0.0)
        c3, z2 = np.empty(f.q3), np.empty(f.ssl2)
        cq, cqd, cqdd, r_sz, s_r = c3[0], c3[1], c3[2], z2[0], z2[1]
        if mon is not None:
            f.rest_entry(f.par, pl, f.rest_s_s, f.rest, self._rest_q, prev if prev is not None else q, t, q,
                         qd if qd is not None else q, qd is not None, a, b, r, stamp, mon._last_stamp, mon._speed,
                         mon._noise, solo._peak, solo._peak_t, 0.0, 0.0, *middle, cq, cqd, cqdd, r_sz, s_r)
        else:
            f.rest_entry(f.par, pl, f.rest_s_s, f.rest, self._rest_q, prev if prev is not None else q, t, q, q,
                         False, a, b, r, stamp, 0.0, 0.0, 0.0, 0.0, 0.0, solo.v_used, solo.noise_margin, *middle, cq,
                         cqd, cqdd, r_sz, s_r)
        o, status = self._call_result(human, mon, solo, stamp, q, qd)
        if status != ORDINARY:
            return None
        margin = o[fc.MARGIN]
        danger = _is_danger(margin)
        clear = _resume_clear(danger, margin, self.settings.resume_hysteresis)
        since = self._clear_since
        if clear:
            if not since <= t:  # (NaN: the first passed check)
                since = t
            if t - since >= self.settings.resume_dwell - self._eps:
                return self._fast_resume(t, human, q, o, e, r_sz, s_r)
        # The cycle is ordinary: record what _update and _scheduled_check record.
        f.n_cycles += 1
        f.n_rest_cycles += 1
        self._record_call(t, q)
        self._clear_since = since if clear else math.nan
        # (The check's law is the resume law that would start at t, a new one every cycle in
        # Python; none is made here: no later check refers to it.)
        return self._checked_output(t, _STOPPED, o, e, start, None, Command(cq, cqd, cqdd, gamma), r_sz, s_r, danger,
                                    f.rest_figures)

    def _set_rest(self, sch, law0: ResumeLaw) -> bool:
        """Write the check at rest of the schedule ``sch`` of the resume law ``law0`` for the
        compiled rest cycle, once its first stops are all planned; whether it is written."""
        if sch is None or sch.law != law0 or not sch.ready_through(self._ahead.ahead):
            return False
        e = sch.entries[0]
        if e.plan is None or e.plan.fault:
            return False
        self._fast.set_rest(law0, sch, e)
        return True

    def _fast_resume(self, t: float, human, q, o: list, e: ScheduledStop, r_sz, s_r) -> SupervisorOutput | None:
        """The cycle at rest whose compiled call (``o``) found the way clear for the dwell with the
        planned stop ``e``: the resume, as :meth:`_update` makes it after the same check (its
        inputs, the call's; the check, the call's figures: ``_compiled_check``), with its command
        and tracking monitor. None, for the Python cycle to resume taking the call's check, when
        the resume law's state or schedule is not the one the call checked."""
        law = self._resume_law(t)
        start = law_start(law)
        if law is not self._ahead_law:  # (as _ahead_check: the law's own schedule)
            self._ahead_law, self._ahead_law0 = law, law.shifted(-start)
        sch = self._ahead.schedule
        g, gd, gdd = law.state(t)
        if self._ahead.use(self._ahead_law0) is not sch or g != o[fc.G] or start != self._fast.rest_plan[fc.L_T0]:
            self._keep_check(t, e, human, q, o, r_sz, s_r)
            return None
        f = self._fast
        f.n_cycles += 1
        f.n_resumes += 1
        self._record_call(t, q)
        self._keep_call_check(o, e, start, law, r_sz, s_r, False)
        self.state = State.RESUMING
        self.law = law
        self.reason = NO_REASON
        self._clear_since = math.nan
        cmd = Command(*self.path.joint_reference(g, gd, gdd), g)  # (_command's)
        if self._tracking is not None:
            cmd = self._monitor_robot(t, cmd, q, True)
        self._last_command_q = cmd.q
        self._last_command_gamma = cmd.gamma
        return SupervisorOutput(cmd, self._diagnostics(t, True))

    def _checked_output(self, t: float, state: State, o: list, e: ScheduledStop, start: float, law, cmd: Command,
                        r_sz, s_r, danger: bool, figures: tuple[bool, str]) -> SupervisorOutput:
        """The output of a compiled cycle that checked (``o``) the planned stop ``e`` of ``law``
        (started at ``start``), recorded as :meth:`_scheduled_check` and :meth:`_update` record
        theirs: the counters, the check as :class:`_Check`'s fields (built only if a Python cycle
        reads it, :attr:`_last`) and the command."""
        c = self._keep_call_check(o, e, start, law, r_sz, s_r, danger)
        self._last_command_q = cmd.q
        self._last_command_gamma = cmd.gamma
        reason = self.reason
        return SupervisorOutput(cmd, Diagnostics(t, state, c[2], r_sz, c[4], c[5], c[6], c[7], danger, figures[0],
                                                 0.0, True, self.human_speed, figures[1], "", reason.cause,
                                                 reason.detail))

    def _keep_call_check(self, o: list, e: ScheduledStop, start: float, law, r_sz, s_r, danger: bool) -> tuple:
        """Count and keep the check a compiled call made (``o``) of the planned stop ``e`` of
        ``law`` (started at ``start``), as :meth:`_scheduled_check` does its own: as
        :class:`_Check`'s fields after the stop's planned form and start (built only if a Python
        cycle reads it, :attr:`_last`). Returns those fields."""
        p = e.plan
        v = o[fc.V]
        self._count_check(p, v)
        self._last_c = None
        c = self._last_fast = (e, start, p.t_s, r_sz, o[fc.S_H], o[fc.MARGIN], o[fc.DIST], (int(o[fc.K]), int(o[fc.J])),
                               danger, p.flagged, 0.0, law, NO_REASON, None, p.fallback, p.t_solver, s_r, v,
                               o[fc.AGE], o[fc.NOISE_MARGIN], self._v_note, p.verified, p.verify_added, e.kept_braking)
        return c

    def _record_call(self, t: float, q: np.ndarray) -> None:
        """What a cycle finished after a compiled call records as :meth:`_update` would: its time,
        the measured q (the joint-speed history) and the person's speed as the call found it."""
        self._last_t = t
        if self._rest is not None:
            self._prev_q, self._prev_q_t = q, t
        self._crowd = None
        self._take_speed(self._solo)

    def _count_check(self, p: PlannedStop, v: float) -> None:
        """Count a check of the planned stop ``p`` whose S_h took the speed ``v``, and carry its
        braking fallback on (planning ahead: :meth:`_scheduled_check` and the compiled cycles)."""
        if _above_v_h(v, self.settings.separation.human_speed):
            self.n_speed_checks += 1
        self._n_checks += 1
        self._n_flagged_ahead += p.flagged
        self._keep_braking = p.keep_braking

    def _keep_check(self, t: float, e: ScheduledStop, human, q, o: list, r_sz, s_r) -> None:
        """Keep the check a compiled call made (``o``) of the planned stop ``e``, for the Python
        cycle that follows at ``t`` with the same inputs (:meth:`_compiled_check` takes it)."""
        self._fast_check = (t, e, human, q, o[fc.G], s_r, r_sz, o[fc.S_H], o[fc.MARGIN], o[fc.DIST],
                            (int(o[fc.K]), int(o[fc.J])))

    def _call_result(self, human, mon, solo: PersonSpeed, stamp: float, q, qd) -> tuple[list, int]:
        """What the compiled call wrote (``out`` as a list) and its status, with the speed window's
        step recorded; a call that goes to Python is counted, and what it found good is kept for
        a Python cycle that follows (the cycle's own, or after an ordinary call that leaves the
        decision to Python): the robot's state (checked first), the person's data (checked next)
        and the speed window's step when the person was not too fast."""
        f = self._fast
        o = f.out.tolist()
        if o[fc.OBSERVED]:
            _record_speed(o, mon, solo, stamp)
        status = int(o[fc.STATUS])
        if status != ORDINARY and status != fc.DANGER and status != fc.AT_REST:  # (those: the caller counts)
            f.n_python[status] += 1
        if status != fc.ROBOT_STATE:
            self._robot_ok = (q, qd)
            if status != fc.HUMAN_DATA:
                self._human_ok = human
                if o[fc.OBSERVED] and status != fc.TOO_FAST:
                    self._speed_ok = human
        return o, status

    @property
    def _last(self) -> _Check | None:
        """The last check that passed (the one a compiled cycle recorded is built here, when a
        Python cycle first reads it)."""
        fields = self._last_fast
        if fields is not None:
            self._last_fast = None
            e, start, t_s, *rest = fields
            self._last_c = _Check(t_s, e.stop(start), *rest)
        return self._last_c

    @_last.setter
    def _last(self, check: _Check | None) -> None:
        self._last_fast = None
        self._last_c = check

    def _checked_time(self, t) -> tuple[float, StopReason]:
        """This cycle's time, and no reason (false) or why the caller's clock cannot be trusted.

        - A time that is not finite counts as one period after the last cycle.
        - A discontinuity (a call later than :meth:`late_call_limit` after the last, a time
          that does not advance, or one that goes backwards) re-bases the motion: the timing
          law and the stop being executed are shifted in time so that this cycle continues
          from the last command (the reference does not jump), and from then on the
          supervisor follows the caller's clock. A late call within ``extrapolated_cycles``
          missed cycles is not re-based: the robot's controller moved on over the gap.

        Either starts a fail-safe stop (the reason is returned); the human data's age is
        always measured on the caller's clock.
        """
        try:
            t = float(t)
        except (TypeError, ValueError):
            t = math.nan
        last = self._last_t
        period = self.settings.period
        if not math.isfinite(t):
            self._last_t = last + period
            return self._last_t, StopReason(StopCause.TIME_NOT_FINITE, "taken as one period after the last cycle")
        step = t - last
        if step <= self._eps:
            why = (StopReason(StopCause.TIME_DID_NOT_ADVANCE) if step >= -self._eps
                   else StopReason(StopCause.TIME_WENT_BACKWARDS, f"{-step * 1e3:.1f} ms before the last cycle"))
        elif step > self.late_call_limit + self._eps:
            detail = f"{step * 1e3:.1f} ms since the last cycle (limit {self.late_call_limit * 1e3:.1f} ms)"
            if step <= (self.settings.extrapolated_cycles + 1) * period + self._eps:
                # The robot extrapolated the missed cycles: it is where the motion is at t.
                self._last_t = t
                return t, StopReason(StopCause.LATE_CALL, detail + "; not re-based: the robot extrapolated "
                                                                   "the missed cycles")
            why = StopReason(StopCause.LATE_CALL, detail)
        else:
            self._last_t = t
            return t, NO_REASON
        self._retime(step - period)
        self._last_t = t
        return t, why

    @property
    def late_call_limit(self) -> float:
        """A call later than this after the last one is a clock fault [s] (the watchdog):
        ``watchdog_periods`` periods."""
        return self.settings.watchdog_periods * self.settings.period

    def _retime(self, shift: float) -> None:
        """Shift the motion in time by ``shift`` (after a jump of the caller's clock)."""
        self.law = self.law.shifted(shift)
        if self.stop is not None and self.state in (State.REACTING, State.STOPPING):
            self.stop = ShiftedStop(self.stop, shift)
        # The warm start's extrapolation and the resume dwell were measured on the old time base.
        self._history = (math.nan,) * 4
        self._clear_since = math.nan

    def _checked_robot_state(self, q, what: str) -> tuple[np.ndarray | None, StopReason]:
        if q is None:
            return None, NO_REASON
        try:
            q = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            return None, StopReason(StopCause.ROBOT_STATE_MALFORMED, f"{what} is not an array of numbers")
        if q.shape != (self.robot.nq,):
            return None, StopReason(StopCause.ROBOT_STATE_MALFORMED,
                                    f"{what} has shape {q.shape}, expected ({self.robot.nq},)")
        if not math.isfinite(float(q.sum())):
            return None, StopReason(StopCause.ROBOT_STATE_NOT_FINITE, what)
        return q, NO_REASON

    def _emergency(self, t: float, reason: StopReason) -> SupervisorOutput:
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
                           math.nan, (-1, -1), True, False, 0.0, False, cause=reason.cause, detail=reason.detail)
        return SupervisorOutput(cmd, diag)

    def _update(self, t: float, human: HumanObservation | None, q_measured: np.ndarray | None,
                input_problem: StopReason, qd_measured: np.ndarray | None = None) -> SupervisorOutput:
        eps = self._eps
        if self.state in _CHANGING:  # (the other states change only on a decision)
            stop, code = self.stop, STATE_CODES[self.state]
            new = _top_of_cycle(code, t, stop.t_start if stop is not None else math.inf,
                                stop.t_end if stop is not None else math.inf,
                                self.law.t_start + self.law.blend if self.state is State.RESUMING else math.inf, eps)
            if new == cycle.STOPPED:
                self._enter_stopped()
            elif new != code:
                self.state = _STATES[new]
            if (self.state is State.STOPPING or self.state is State.REACTING) and self._ahead is not None \
                    and not self.fault:
                self._prepare_rest()

        checked = False
        if self._rest is not None and q_measured is not None:
            if self.state is State.STOPPED or self.state is State.DONE:
                # Before any decision: an arm that moves while it should be at rest must not resume.
                qd = self._joint_speed(t, q_measured, qd_measured)
                if qd is not None:
                    why = self._rest.check(qd)
                    if why:
                        self.n_rest_faults += not self.fault
                        self._latch(why)
            else:  # (the joint speed is checked at rest only: its history alone)
                self._prev_q, self._prev_q_t = q_measured, t
        # Every cycle, whatever the state: bad or missing data resets the speed window, so that
        # the first observation after a loss has no estimate from stale samples (S_h then uses
        # the monitored maximum).
        # (A compiled call that got past the person's data found them good, as this test would.)
        human_bad = NO_REASON if human is not None and human is self._human_ok else self._human_problem(t, human)
        speed_bad = self._observe_speed(t, None if human_bad else human)
        if self._crowd is not None:
            human = self._crowd  # several people: the check tests every one, each with their S_h
        if self.state in (State.MOVING, State.RESUMING):
            if _path_done(self.law.state(t)[0]):
                self._enter_done()
            else:
                bad = input_problem or human_bad or speed_bad
                chk = self._check(t, self.law, human if not bad else None, q_measured)
                checked = True
                if bad or chk.danger:
                    self._commit(chk, bad or chk.fault or self._danger(chk, human))
        elif self.state is State.STOPPED:
            if _path_done(self._rest_gamma) and not self.fault:
                self._enter_done()
            elif self.fault:
                self.reason = self.fault
            else:
                law = self._resume_law(t)
                bad = input_problem or human_bad or speed_bad
                if bad:
                    self.reason = bad
                    self._clear_since = math.nan
                else:
                    chk = self._check(t, law, human, q_measured)
                    checked = True
                    clear = _resume_clear(chk.danger, chk.margin, self.settings.resume_hysteresis)
                    if clear and not self._clear_since <= t:  # NaN: the first passed check
                        self._clear_since = t
                    if clear and t - self._clear_since >= self.settings.resume_dwell - eps:
                        self.state = State.RESUMING
                        self.law = law
                        self.reason = NO_REASON
                        self._clear_since = math.nan
                    elif not clear:
                        self._clear_since = math.nan
                        if chk.fault:
                            self.reason = chk.fault
        elif input_problem:
            self.reason = input_problem
        cmd = self._command(t)
        if q_measured is not None and self._tracking is not None:
            cmd = self._monitor_robot(t, cmd, q_measured, checked)
        self._last_command_q = cmd.q
        self._last_command_gamma = cmd.gamma
        return SupervisorOutput(cmd, self._diagnostics(t, checked))

    # --- monitors, fallbacks, verified stops --------------------------------------------
    def reset_faults(self) -> bool:
        """Clear a latched monitor fault (an operator's acknowledgement); returns whether it did.

        A robot stopped off its path by the joint-space brake stays latched: resuming along
        the path from there would make the reference jump.
        """
        if self._off_path or not self.fault:
            return False
        self.fault = NO_REASON
        return True

    def _danger(self, chk: _Check, human: HumanObservation | None) -> StopReason:
        """The reason of a danger detection: the closest pair, named where names are known."""
        k, j = chk.pair
        names = getattr(human, "names", None)
        labels = self._robot_labels
        robot = labels[k] if 0 <= k < len(labels) else f"robot SSL {k + 1}"
        person = f"human SSL {j + 1}"
        if names is not None and len(names) == len(human.radius) and 0 <= j < len(names):
            person += f" ({names[j]})"
        return StopReason(StopCause.DANGER, f"{robot} / {person}, margin {chk.margin:.3f} m")

    def _latch(self, why: StopReason) -> None:
        if not self.fault:
            self.fault = why
        self.reason = why

    def _observe_speed(self, t: float, human: HumanObservation | None) -> StopReason:
        """Feed the human-speed monitor; no reason (false), why a person is too fast, or why
        the people cannot be placed (a person missing too long).

        Sets what S_h uses this cycle. One person (no identities): ``_v_used`` and
        ``_noise_margin``, v_h or the observed speed when it is above v_h (up to the maximum);
        with no estimate yet (after a start, a loss or a re-acquisition), the maximum. Several
        people: the same per identity, in ``_crowd`` (:mod:`safestop.supervisor.people`).
        """
        if human is None:
            self._solo.lost()
            self._people.lost()
            self._crowd = None
            self._take_speed(self._solo)
            return NO_REASON
        solo = self._solo
        if human is self._speed_ok:
            # A compiled call stepped the window on these data and found the person not too
            # fast: observing them again would give the same figures (it is idempotent).
            self._crowd = None
            self._take_speed(solo)
            return NO_REASON
        one = getattr(human, "person", None) is None and not getattr(human, "missing", ())
        if one and solo._mon is None:
            self._crowd = None
            self._take_speed(solo)
            return NO_REASON
        a, b = human.a, human.b  # shapes checked by _human_problem
        if not (type(a) is np.ndarray and a.dtype == np.float64):
            a = np.asarray(a, dtype=float)
        if not (type(b) is np.ndarray and b.dtype == np.float64):
            b = np.asarray(b, dtype=float)
        if one:
            self._crowd = None
            why = solo.observe(a, b, float(human.stamp))
            self._take_speed(solo)
            return why
        r = human.radius
        if not (type(r) is np.ndarray and r.dtype == np.float64):
            r = np.asarray(r, dtype=float)
        crowd, bad, too_fast = self._people.observe(t, human, a, b, r, float(human.stamp))
        self._crowd = crowd
        if bad:  # unusable identities, or a person missing too long: as with no data
            self._people.lost()
            self._solo.lost()
            self._take_speed(self._solo)
            return bad
        self.human_speed = self._people.fastest
        if crowd.speed:
            k = max(range(len(crowd.speed)), key=crowd.speed.__getitem__)
            self._v_used, self._noise_margin, self._v_note = crowd.speed[k], 0.0, crowd.note(k)
        return too_fast

    def _take_speed(self, p: PersonSpeed) -> None:
        self.human_speed, self._v_used, self._noise_margin, self._v_note = p.estimate, p.v_used, p.noise_margin, p.note

    def _joint_speed(self, t: float, q: np.ndarray, qd: np.ndarray | None) -> np.ndarray | None:
        if qd is None and self._prev_q is not None and t > self._prev_q_t:
            diff = q - self._prev_q
            dt = t - self._prev_q_t
            # A jump that would overflow (or does: q is finite, the difference may not be) is an
            # infinite speed, a fault; checked here rather than under np.errstate (10 us a cycle).
            if not float(np.abs(diff).max()) < 1e300 * min(dt, 1.0):
                qd = np.full_like(q, math.inf)
            else:
                qd = diff / dt
        self._prev_q, self._prev_q_t = q, t
        return qd

    def _monitor_robot(self, t: float, cmd: Command, q: np.ndarray, checked: bool) -> Command:
        """The tracking monitor on this cycle's measured state and command."""
        why = self._tracking.check(q, cmd.q)
        if not why:
            return cmd
        self.n_tracking_faults += not self.fault
        self._latch(why)
        if self.state in (State.MOVING, State.RESUMING):
            # Stop now, on the stop this cycle's check planned (or a new check, whose danger is forced).
            chk = self._last if checked and self._last is not None else self._check(t, self.law, None, q)
            self._commit(chk, why)
            return self._command(t)
        return cmd

    def _commit(self, chk: _Check, reason: StopReason) -> None:
        """Start executing the stop of ``chk`` (danger, bad data or a monitor), with ``reason``."""
        if chk.verified:
            self.n_verified += 1
            self.verify_added += chk.verify_added
        if chk.fallback is not None:
            reason = reason.with_note(chk.fallback.reason)
        kept = chk.kept_braking if chk.kept_braking is not None else (
            isinstance(chk.problem, TimeOptimalStopProblem) and not self.planner.name.startswith("time_optimal"))
        if kept:
            reason = reason.with_note("fallback kept: time-optimal braking along the path (shorter than the "
                                      "approach's stop, since the last check with no feasible t_s)")
        v_h = self.settings.separation.human_speed
        if _above_v_h(chk.speed, v_h):
            reason = reason.with_note(f"S_h at {chk.speed:.2f} m/s ({chk.speed_note}, above v_h = {v_h:g} m/s)")
        if reason.cause is StopCause.PERSON_TOO_FAST:
            self.n_speed_stops += 1
        self.reason = reason
        self.state = State.REACTING
        self.stop = chk.stop
        if self._ahead is not None:
            self._ahead.drop()  # the law ends with this stop
        self.stops.append(chk.stop)
        self._rest_step = 0
        self.n_stops += 1
        if chk.fallback is not None or kept:
            self.fallback_stops.append(chk.stop)
        if chk.stop.leaves_path:
            self._off_path = True
            self._latch(StopReason(StopCause.OFF_PATH, reason.text))
            self.reason = reason

    # The planning's counters (of the stops planned in this cycle and, ahead, by the worker).
    @property
    def n_flagged(self) -> int:
        """Checks whose stop's solve found no t_s in [t_min, t_max] meeting the limits (planning
        ahead: the checks that used such a planned stop)."""
        return self._planning.n_flagged + self._n_flagged_ahead

    @property
    def n_fallbacks(self) -> int:
        """Checks whose problem had no admissible braking law (approach 3's own fallback)."""
        return self._planning.n_fallbacks + self._ahead_counter("n_fallbacks")

    @property
    def n_solver_faults(self) -> int:
        """Solves whose answer could not be used."""
        return self._planning.n_solver_faults + self._ahead_counter("n_solver_faults")

    @property
    def fallback_counts(self) -> dict[str, int]:
        """Fallback stops planned, by kind."""
        ahead = self._ahead.counters["fallback_counts"] if self._ahead is not None else {}
        return {k: v + ahead.get(k, 0) for k, v in self._planning.fallback_counts.items()}

    @property
    def n_dense_checks(self) -> int:
        """Dense checks made to verify stops."""
        return self._planning.n_dense_checks + self._ahead_counter("n_dense_checks")

    @property
    def verify_seconds(self) -> float:
        """Wall time spent verifying stops [s]."""
        return self._planning.verify_seconds + self._ahead_counter("verify_seconds")

    def _ahead_counter(self, name: str):
        return self._ahead.counters[name] if self._ahead is not None else 0

    def counters(self) -> dict:
        """What the monitors, fallbacks and verified stops did so far (for summaries)."""
        return {"tracking_faults": self.n_tracking_faults, "rest_faults": self.n_rest_faults,
                "speed_stops": self.n_speed_stops, "speed_checks": self.n_speed_checks,
                "fallback_braking": self.fallback_counts["braking"],
                "fallback_joint_brake": self.fallback_counts["joint_brake"],
                "fallback_none": self.fallback_counts["none"], "verified_stops_refined": self.n_verified,
                "dense_checks": self.n_dense_checks, "verify_added_ms": self.verify_added * 1e3,
                "verify_seconds": self.verify_seconds}

    # --- pieces -----------------------------------------------------------------------
    def _human_problem(self, t: float, human: HumanObservation | None) -> StopReason:
        """Why the human data cannot be trusted this cycle (no reason, false, if it can)."""
        if human is None:
            return StopReason(StopCause.HUMAN_DATA_MISSING)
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
            return StopReason(StopCause.HUMAN_DATA_MALFORMED, "a, b, radius or stamp is not numeric")
        if a.ndim != 2 or a.shape[1] != 3 or b.shape != a.shape or r.shape != (a.shape[0],):
            return StopReason(StopCause.HUMAN_DATA_MALFORMED, f"shapes {a.shape}, {b.shape}, {r.shape}")
        if a.shape[0] == 0 and getattr(human, "person", None) is None:
            return StopReason(StopCause.HUMAN_DATA_MALFORMED, "no SSL (give person identities for nobody in view)")
        # A sum of finite numbers is finite (huge values that overflow are rejected too).
        if not (math.isfinite(float(a.sum()) + float(b.sum()) + float(r.sum())) and math.isfinite(stamp)):
            return StopReason(StopCause.HUMAN_DATA_NOT_FINITE)
        if r.size and r.min() < 0:
            return StopReason(StopCause.HUMAN_RADIUS_NEGATIVE, f"{float(r.min()):.3f} m")
        age = t - stamp
        if age > self.settings.max_data_age + self._eps:
            return StopReason(StopCause.HUMAN_DATA_STALE, f"{age * 1e3:.1f} ms old")
        if age < -self._eps:
            return StopReason(StopCause.HUMAN_DATA_FROM_FUTURE, f"{-age * 1e3:.1f} ms ahead")
        return NO_REASON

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
        if self._ahead is not None:
            return self._ahead_check(t, law, human, q_measured)
        sep = self.settings.separation
        t_star = t + sep.reaction_time
        g0 = law.state(t)[0]
        g, gd, gdd = law.state(t_star)
        if g >= 1.0:
            # The robot reaches the end of its path before t*: it will be at rest there.
            g, gd, gdd = 1.0, 0.0, 0.0
        t_solve = time.perf_counter()
        plan = self._planning
        problem = self.planner.problem(t_star, g, gd, gdd)
        t_s, flagged, fault = plan.solve(problem, self.t_prev, self._hint(t))
        # Building the problem is part of the solve (approach 3 integrates its stop there).
        solve_seconds = time.perf_counter() - t_solve
        if fault:
            # The stop planned one cycle ago under the same law passed its check: executing it
            # is what a detection one cycle earlier would have done.
            chk = self._last_passed_stop(t, law, fault, flagged=True, seconds=solve_seconds)
            if chk is not None:
                plan.n_solver_faults += 1
                self._last = chk
                return chk
        else:
            self.t_prev = t_s
            self._history = (self._history[2], self._history[3], t, t_s) if not flagged else (math.nan,) * 4
        p = plan.finish(problem, t_s, flagged, fault, g, gd, gdd, keep_braking=self._keep_braking,
                        same_law=law is self.law, seconds=solve_seconds)
        self._keep_braking = p.keep_braking
        problem, t_s, stop, fallback, flagged = p.problem, p.t_s, p.stop, p.fallback, p.flagged
        self._n_checks += 1
        if self.reference is not None and self._n_checks % self.reference_every == 0 and gd > 0.0:
            ref = self.reference.problem(t_star, g, gd, gdd)
            t_opt = ref.t_opt
            # Only where the bound t_min does not decide the approach's t_s (before the dense refinement).
            if t_opt > 0.0 and p.t_approach > self.solver.settings.t_min * (1 + 1e-9) and not flagged:
                self.ts_ratios.append(p.t_approach / t_opt)
        t_solver, verified, added = p.t_solver, p.verified, p.verify_added
        s_r = self.pd.swept_distance(g0, g)
        s_s = stop.stopping_distance()
        r_sz = sep.safety_zone_radii(self._r_v, s_r, s_s)
        # S_h covers the stop that will run (approach 3's braking law sets its own duration),
        # and the age of the data: the person may have walked v (t - stamp) since it was taken.
        # v is v_h, or the observed speed when the human-speed monitor sees the person faster.
        margin, dist, pair, danger, s_h, v, age, noise, note = self._people_test(
            human if not fault else None, q_measured, g0, r_sz, t, sep.reaction_time, stop.t_s)
        if _above_v_h(v, sep.human_speed):
            self.n_speed_checks += 1
        chk = _Check(t_s, stop, r_sz, s_h, margin, dist, pair, danger, flagged, solve_seconds, law, fault, problem,
                     fallback, t_solver, s_r, v, age, noise, note, verified, added)
        self._last = chk
        return chk

    def _separation_test(self, human: HumanObservation | Crowd | None, q_measured: np.ndarray | None, g0: float,
                         r_sz: np.ndarray, s_h: float | np.ndarray) -> tuple[float, float, tuple[int, int], bool]:
        """The SSM test at the robot's configuration: (margin, axis distance, pair, danger);
        danger without a distance when there is no person to test (no data, or a fault).
        ``s_h`` is one S_h, or one per human SSL (several people)."""
        if human is None:
            return -math.inf, math.nan, (-1, -1), True
        q = q_measured  # finite (nq,) when given: _checked_robot_state
        if q is None:
            q = self.path.state(g0)[0]
        # The SSM test of danger_test, fused with the segment distances in one compiled call.
        margin, k, j, dist = closest_pair(self.robot_points(q), self._ssl_index,
                                          np.ascontiguousarray(human.a, dtype=float),
                                          np.ascontiguousarray(human.b, dtype=float), r_sz,
                                          np.asarray(human.radius, float) + s_h)
        return margin, dist, (k, j), _is_danger(margin)

    def _people_test(self, human: HumanObservation | Crowd | None, q_measured: np.ndarray | None, g0: float,
                     r_sz: np.ndarray, t: float, t_reach: float, t_s: float) -> tuple:
        """The SSM test of the person (or of several people, each SSL inflated by its own
        person's S_h), braking ``t_reach`` after ``t`` and stopping in ``t_s``.

        Returns the test's (margin, distance, pair, danger) and the S_h, speed, data age, noise
        margin and speed note of the person of the closest pair (with no pair, of the person
        with the largest S_h): what the check reports. No person (no data, a fault): danger.
        """
        if type(human) is not Crowd:
            s_h, v, age, noise = self._solo_separation(t, human, t_reach, t_s)
            return (*self._separation_test(human, q_measured, g0, r_sz, s_h), s_h, v, age, noise, self._v_note)
        crowd = human
        if crowd.a.shape[0] == 0:  # nobody in view
            return math.inf, math.nan, (-1, -1), False, 0.0, self._v_used, 0.0, 0.0, "nobody in view"
        per, ages, inflate = crowd.separations(t, t_reach, t_s, self._speed_model)
        margin, dist, pair, danger = self._separation_test(crowd, q_measured, g0, r_sz, inflate)
        k = int(crowd.index[pair[1]]) if pair[1] >= 0 else int(np.argmax(per))
        return margin, dist, pair, danger, float(per[k]), crowd.speed[k], float(ages[k]), crowd.noise[k], crowd.note(k)

    def _compiled_check(self, t: float, e: ScheduledStop, human, q_measured, g0: float, t_reach: float,
                        t_s: float) -> tuple | None:
        """This cycle's check as its compiled call made it, when the call was for these same
        inputs, law state and planned stop, and the S_h the Python cycle computes from its own
        speed state is the call's to the bit (the same formulas: tests/test_supervisor_fast_cycle.py);
        else None. As :meth:`_scheduled_check` unpacks it: S_r, r_SZ, then :meth:`_people_test`'s."""
        pre, self._fast_check = self._fast_check, None
        if (pre is None or pre[0] != t or pre[1] is not e or pre[2] is not human or pre[3] is not q_measured
                or pre[4] != g0 or type(human) is Crowd):
            return None
        s_h, v, age, noise = self._solo_separation(t, human, t_reach, t_s)
        if s_h != pre[7]:
            return None
        self._fast.n_checks_taken += 1
        margin = pre[8]
        return pre[5], pre[6], margin, pre[9], pre[10], _is_danger(margin), s_h, v, age, noise, self._v_note

    def _solo_separation(self, t: float, human: HumanObservation | None, t_reach: float,
                         t_s: float) -> tuple[float, float, float, float]:
        """One person's (S_h, speed, data age, noise margin), braking ``t_reach`` after ``t`` and
        stopping in ``t_s`` (no data: age 0)."""
        v, noise = self._v_used, self._noise_margin
        age = _data_age(t, float(human.stamp)) if human is not None else 0.0
        return _human_separation(v, t_reach, t_s, age, noise, self._speed_model), v, age, noise

    def _ahead_check(self, t: float, law: TimingLaw, human: HumanObservation | None,
                     q_measured: np.ndarray | None) -> _Check:
        """The check of the cycle at ``t`` with the stop planned ahead for it (planning ahead).

        It uses the stop of the smallest planned braking instant at or after t + t_r. When
        that stop is not planned yet, the check fails (fail-safe: planning late) with the last
        stop known to be safe from here: the stop of the last passed check of this law while it
        has not begun braking (docs/method.md, "Stops planned ahead").
        """
        a = self._ahead
        start = law_start(law)
        if law is not self._ahead_law:  # the law's own schedule (a new law: look it up once)
            self._ahead_law, self._ahead_law0 = law, law.shifted(-start)
        sch = a.use(self._ahead_law0)
        u = t - start
        j = sch.index_for(u, self._eps)
        chk = self._schedule_check(t, law, human, q_measured, sch, j, u, start)
        if not chk.danger and self._refilled != (t, j):
            # After the check: a cycle that commits to a stop ends the law, and its schedule.
            a.refill(j)
        return chk

    def _schedule_check(self, t: float, law: TimingLaw, human: HumanObservation | None,
                        q_measured: np.ndarray | None, sch, j: int, u: float, start: float) -> _Check:
        """:meth:`_ahead_check` with the stop of index ``j`` of the law's schedule ``sch``, at law
        time ``u``: the schedule is refilled first only at rest or when that stop is missing."""
        a = self._ahead
        if (self.state is State.STOPPED or j not in sch.entries) and self._refilled != (t, j):
            # (else the fast path's attempt at this cycle asked already)
            a.refill(j)
            self._refilled = (t, j)
        e = sch.entries.get(j)
        if self.state is State.STOPPED and not sch.ready_through(a.ahead):
            # At rest nothing is executed: the robot waits for the stops of its first cycles.
            why = StopReason(StopCause.PLANNING_LATE, f"at rest until the stops of the next "
                                                      f"{a.ahead * a.spacing * 1e3:.0f} ms are planned")
            n = self.robot.n_ssl
            chk = _Check(math.nan, None, np.full(n, math.nan), math.nan, -math.inf, math.nan, (-1, -1), True, False,
                         0.0, law, why)
            self._last = chk
            return chk
        if e is None or e.plan is None:
            a.n_late += 1
            when = start + sch.brake_time(j)
            why = e.error if e is not None else StopReason(
                StopCause.PLANNING_LATE, f"the stop braking at t = {when:.4f} s is not planned yet")
            return self._failed_check(t, law, why, sch.latest_executable(j, u, self._eps), start)
        p = e.plan
        if p.fault:
            return self._failed_check(t, law, p.fault, e, start)
        return self._scheduled_check(t, law, start, e, human, q_measured)

    def _last_passed_stop(self, t: float, law: TimingLaw, why: StopReason, *, flagged: bool | None = None,
                          seconds: float = 0.0) -> _Check | None:
        """The last check, if it passed under ``law`` and its stop has not begun braking, as a
        failed check with ``why`` that executes that stop (None otherwise)."""
        prev = self._last
        if (prev is None or prev.law is not law or prev.danger or prev.fault
                or prev.stop.t_start < t - self._eps):
            return None
        return replace(prev, margin=-math.inf, distance=math.nan, pair=(-1, -1), danger=True,
                       flagged=prev.flagged if flagged is None else flagged, seconds=seconds, fault=why)

    def _failed_check(self, t: float, law: TimingLaw, why: StopReason, entry: ScheduledStop | None,
                      start: float) -> _Check:
        """A check that fails with ``why``: it executes the stop of the last passed check of
        ``law`` while that stop has not begun braking, else the stop of ``entry``."""
        chk = self._last_passed_stop(t, law, why)
        if chk is None:
            if entry is None:
                raise RuntimeError(f"{why.text}; no planned stop is executable")
            chk = self._scheduled_check(t, law, start, entry, None, None)
            chk.fault = why
        self._last = chk
        return chk

    def _scheduled_check(self, t: float, law: TimingLaw, start: float, e: ScheduledStop,
                         human: HumanObservation | None, q_measured: np.ndarray | None) -> _Check:
        """The zone of the planned stop ``e`` of ``law`` (started at ``start``) and its SSM test.

        Braking starts at ``start + e.brake_time`` >= t + t_r: S_r covers the path up to there
        and S_h counts the whole time to rest from ``t``.
        """
        sep = self.settings.separation
        p = e.plan
        g0 = law.state(t)[0]
        t_reach = start + e.brake_time - t
        taken = self._compiled_check(t, e, human, q_measured, g0, t_reach, p.t_s)
        if taken is not None:
            s_r, r_sz, margin, dist, pair, danger, s_h, v, age, noise, note = taken
        else:
            s_r = self.pd.swept_distance(g0, e.gamma)
            r_sz = sep.safety_zone_radii(self._r_v, s_r, e.stopping_distance)
            margin, dist, pair, danger, s_h, v, age, noise, note = self._people_test(
                human, q_measured, g0, r_sz, t, t_reach, p.t_s)
        self._count_check(p, v)
        chk = _Check(p.t_s, e.stop(start), r_sz, s_h, margin, dist, pair, danger, p.flagged, 0.0, law, NO_REASON,
                     None, p.fallback, p.t_solver, s_r, v, age, noise, note, p.verified,
                     p.verify_added, e.kept_braking)
        self._last = chk
        return chk

    def _hint(self, t: float) -> float:
        """A guess of this cycle's t_s for the solver's warm start.

        After two solves on the two cycles before this one, the linear extrapolation of t_s
        (typically within 1e-5 s of the new t_s while t_s itself moves by 1e-4 s per cycle);
        otherwise t_s,prev. The guess only decides where the refinement starts.
        """
        return _warm_start_hint(t, *self._history, self.t_prev, self.settings.period)

    def _enter_stopped(self) -> None:
        self._keep_braking = False
        self.state = State.STOPPED
        self._rest_q = self.stop.final_configuration
        self._rest_gamma = self.stop.resume_gamma
        self.law = HoldLaw(self._rest_gamma)

    def _enter_done(self) -> None:
        self.state = State.DONE
        self.law = HoldLaw(1.0)
        self._rest_q = self._end_q.copy()  # (its own array, as every rest configuration)
        self._rest_gamma = 1.0

    def _command(self, t: float) -> Command:
        if self.state is State.STOPPING:
            q, qd, qdd = self.stop.state_at(t)
            if self._mean_last_period:
                qdd = rest_in_period(qd, qdd, t, self.stop.t_end, self.settings.period)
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
                               math.nan, (-1, -1), False, False, 0.0, checked, self.human_speed, "",
                               self.fault.text if self.fault else "", self.reason.cause, self.reason.detail)
        if self.state in (State.REACTING, State.STOPPING) and self.stop is not None:
            t_s = self.stop.t_s
        else:
            t_s = c.t_s
        return Diagnostics(t, self.state, t_s, c.r_sz, c.s_h, c.margin, c.distance, c.pair, c.danger,
                           c.flagged and checked, c.seconds if checked else 0.0, checked,
                           self.human_speed, c.fallback.kind if c.fallback is not None and checked else "",
                           self.fault.text if self.fault else "", self.reason.cause, self.reason.detail)
