"""The supervisor in a Franka's control loop: one ``update`` per libfranka cycle.

:func:`run_bridge` connects (:mod:`safestop.franka.client`), checks that the arm may move,
starts libfranka's joint-position interface and then, every cycle: ``readOnce`` (the measured
state and the time since the last state), :meth:`Supervisor.update` with the person's SSLs
at that time and the measured q, qd, and ``writeOnce`` of the supervisor's reference q. The
robot's clock is the sum of the periods libfranka reports, so cycles the loop misses show up
as longer periods (and the supervisor's late-call monitor stops the robot when they grow).

libfranka's rate limiter is off on this interface: ``writeOnce`` sends the command as it is
(libfranka applies ``limitRate`` only in its callback ``control()`` loop). A command the arm
rejects therefore ends the motion with a reflex error, which the bridge counts as a failure;
:func:`~safestop.franka.command_limits.command_excess` counts, from the record, the cycles a
real FR3 would refuse, since franky-sim does not simulate those reflexes.

A robot not at the path's start is brought there first by a supervised approach: a
rest-to-rest quintic in joint space (its own supervisor, the same person), within
``approach_fraction`` of the velocity and acceleration limits.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field

import numpy as np

from safestop.franka.client import FrankaError, check_joint_count, connect, pylibfranka, readiness_problem
from safestop.franka.command_limits import command_excess
from safestop.human import HumanMotion
from safestop.paths.path_file import LoadedPath
from safestop.paths.quintic_path import QuinticPath
from safestop.robot.model import RobotModel
from safestop.supervisor.causes import StopCause
from safestop.supervisor.supervisor import STATE_CODES, HumanObservation, State

#: Farther than this from the path's start [rad, any joint], the approach needs ``move_to_start``.
START_TOLERANCE = 0.05
#: Closer than this, no approach: the first command is the measured position.
AT_START = 1e-6
#: Cycles at the start of the motion in which the robot may still report Idle.
_STARTING_CYCLES = 10
#: Lost packets the arm bridges at constant acceleration (libfranka's ``rate_limiting.h``); the
#: twentieth in a row ends the motion with ``communication_constraints_violation``.
LIBFRANKA_EXTRAPOLATED_CYCLES = 19

# Peak speed and acceleration of the rest-to-rest quintic 10u^3 - 15u^4 + 6u^5 over T:
# 15/8 d/T and 10/sqrt(3) d/T^2 for a step d.
_QUINTIC_PEAK_SPEED = 15.0 / 8.0
_QUINTIC_PEAK_ACCEL = 10.0 / math.sqrt(3.0)
_CAUSES = tuple(StopCause)
_CAUSE_CODES = {c: i for i, c in enumerate(_CAUSES)}


@dataclass
class BridgeSettings:
    """How the bridge runs.

    Attributes
    ----------
    approach, constraints, solver
        The stop approach, constraint set and solver of the supervisor
        (:func:`safestop.make_supervisor`).
    move_to_start
        Approach the path's start when the robot is farther than :data:`START_TOLERANCE`.
    approach_fraction
        The approach's peak speed and acceleration, as a fraction of the limits.
    time_cap
        Robot seconds after which the bridge ends the motion (default: 3 t_n + 20 s).
    """

    approach: str = "path_consistent"
    constraints: str = "franka"
    solver: str | None = None
    move_to_start: bool = False
    approach_fraction: float = 0.2
    time_cap: float | None = None


@dataclass
class BridgeResult:
    """Every cycle's record (``series``, columns of :func:`safestop.simulation.io.series_table`)
    and the run's figures (``summary``)."""

    series: dict[str, np.ndarray]
    summary: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """The path was completed with no reflex, control or connection error."""
        return bool(self.summary.get("completed")) and not self.summary.get("errors")


def approach_duration(q_from: np.ndarray, q_to: np.ndarray, robot: RobotModel, fraction: float) -> float:
    """The shortest rest-to-rest quintic time [s] within ``fraction`` of the speed and
    acceleration limits (at least 0.2 s)."""
    d = np.abs(np.asarray(q_to, float) - np.asarray(q_from, float))
    lim = robot.limits
    t_v = _QUINTIC_PEAK_SPEED * d / (fraction * lim.qd_max)
    t_a = np.sqrt(_QUINTIC_PEAK_ACCEL * d / (fraction * lim.qdd_max))
    return float(max(0.2, t_v.max(), t_a.max()))


class _Recorder:
    """Per-cycle columns, preallocated in blocks (no allocation in most cycles)."""

    def __init__(self, nq: int, block: int = 20000) -> None:
        self.nq, self.block, self.n = nq, block, 0
        self.cols: dict[str, np.ndarray] = {}
        self._grow()

    def _grow(self) -> None:
        size = self.block if not self.cols else len(self.cols["t"]) + self.block
        shapes = {"t": (), "period": (), "q": (self.nq,), "qd": (self.nq,), "tau_j": (self.nq,),
                  "q_cmd": (self.nq,), "qd_ref": (self.nq,), "gamma": (), "state": (), "phase": (), "cause": (),
                  "t_s": (), "distance": (), "update_us": (), "cycle_us": ()}
        new = {}
        for k, shape in shapes.items():
            dtype = np.int8 if k in ("state", "phase", "cause") else float
            arr = np.zeros((size, *shape), dtype=dtype)
            if k in self.cols:
                arr[: self.n] = self.cols[k][: self.n]
            new[k] = arr
        self.cols = new

    def add(self, **values) -> None:
        if self.n == len(self.cols["t"]):
            self._grow()
        for k, v in values.items():
            self.cols[k][self.n] = v
        self.n += 1

    def series(self) -> dict[str, np.ndarray]:
        return {k: v[: self.n].copy() for k, v in self.cols.items()}


def _robot_state(state) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.array(state.q), np.array(state.dq), np.array(state.tau_J)


def libfranka_config(config=None):
    """``config`` (default: the library's) with the supervisor told how libfranka's arm bridges
    missed cycles: it moves on at constant acceleration, so a late call is not re-based
    (``supervisor.extrapolated_cycles``, docs/method.md "The caller's clock")."""
    from safestop.config import default_config

    cfg = default_config() if config is None else config
    s = cfg.supervisor.model_copy(update={"extrapolated_cycles": LIBFRANKA_EXTRAPOLATED_CYCLES})
    return cfg.model_copy(update={"supervisor": s})


def _phases(robot: RobotModel, path: LoadedPath, q_now: np.ndarray, settings: BridgeSettings, config):
    """The supervisors to run in turn: the approach (if the robot is away from the start), the path."""
    from safestop.factory import make_supervisor

    def supervisor(p, duration):
        return make_supervisor(robot, p, settings.constraints, approach=settings.approach, solver=settings.solver,
                               duration=duration, config=config)

    q0 = np.asarray(path.path.q(0.0), dtype=float)
    away = float(np.max(np.abs(q_now - q0)))
    phases = []
    if away > START_TOLERANCE and not settings.move_to_start:
        raise FrankaError(f"the robot is {away:.3f} rad (joint {int(np.argmax(np.abs(q_now - q0))) + 1}) from the "
                          f"path's start: move it there, or pass --move-to-start for a supervised approach")
    if away > AT_START:
        t_a = approach_duration(q_now, q0, robot, settings.approach_fraction)
        phases.append(("approach", supervisor(QuinticPath(np.array([q_now, q0])), t_a), t_a))
    phases.append(("path", supervisor(path, path.duration), path.duration))
    return phases


def _rehearse(sup, q: np.ndarray, human: HumanMotion, schedule: tuple[tuple[int, bool], ...]) -> None:
    """Run ``sup`` from ``q`` with ideal tracking: for each (cycles, near) the person is 50 m
    away, or at the robot's last SSL point (a danger stop); then close it, so that its planning
    process has ended before the motion starts."""
    try:
        _run_schedule(sup, q, human, schedule)
    finally:
        sup.close()


def _run_schedule(sup, q: np.ndarray, human: HumanMotion, schedule: tuple[tuple[int, bool], ...]) -> None:
    seen = human.observation(0.0)
    near_point = sup.robot_points(q)[-1]
    near_a = np.broadcast_to(near_point, seen.a.shape).copy()
    near_b = np.broadcast_to(near_point, seen.b.shape).copy()
    k = 0
    for cycles, near in schedule:
        for _ in range(cycles):
            t = k * 1e-3
            a, b = (near_a, near_b) if near else (seen.a + 50.0, seen.b + 50.0)
            q = sup.update(t, HumanObservation(a, b, seen.radius, t, seen.names), q).command.q
            k += 1


def warm_up(robot: RobotModel, path: LoadedPath, human: HumanMotion, settings: BridgeSettings,
            config=None) -> float:
    """Run throwaway supervisors through every state, off-line, before the motion starts.

    The first calls of each code path compile the supervisor's kernels (or load them from
    Numba's cache) and fill its tables: seconds that, inside the control loop, are missed
    cycles and a late-call stop (0.6 s at the end of the first resume, with a cold cache). The
    path's own supervisor resumes, moves and stops; one of a 0.4 s step from its start also
    resumes after the stop and reaches its end. Returns the seconds it took.
    """
    from safestop.factory import make_supervisor

    def supervisor(p, duration):
        return make_supervisor(robot, p, settings.constraints, approach=settings.approach, solver=settings.solver,
                               duration=duration, config=config)

    w0 = time.perf_counter()
    q0 = np.asarray(path.path.q(0.0), dtype=float)
    lim = robot.limits
    step = 0.02 * np.sign(0.5 * (lim.q_min + lim.q_max) - q0)  # towards the middle of each range
    _rehearse(supervisor(path, path.duration), q0, human, ((700, False), (300, True)))
    _rehearse(supervisor(QuinticPath(np.array([q0, q0 + step])), 0.4), q0, human,
              ((300, False), (200, True), (1500, False)))
    return time.perf_counter() - w0


def run_bridge(robot: RobotModel, path: LoadedPath, human: HumanMotion, host: str,
               settings: BridgeSettings | None = None, config=None) -> BridgeResult:
    """Drive the Franka at ``host`` along ``path`` with the supervisor, ``human`` watched.

    Parameters
    ----------
    robot
        The description of the arm (its joint count must be the arm's, 7).
    path
        The nominal path (``safestop.load_path``) and its duration t_n.
    human
        The person; the supervisor sees ``human.observation(t)`` at robot time t.
    host
        The robot's (or franky-sim's) address.
    settings, config
        :class:`BridgeSettings`; the supervisor, stop and separation settings (a
        :class:`~safestop.config.Config`, default the library's), with
        ``supervisor.extrapolated_cycles`` set to libfranka's :data:`LIBFRANKA_EXTRAPOLATED_CYCLES`.

    Raises
    ------
    FrankaError
        Before any motion: the host cannot be reached, the robot is in an error, reflex or
        guiding state, its protocol version differs, or the joint counts differ. A control
        error during the motion does not raise: it ends the motion and is in
        ``summary["errors"]``.
    """
    # libfranka makes the calling thread SCHED_FIFO 99 when it may (as root): right for the
    # motion, not for what the caller does afterwards (a test process's later tests would starve
    # the machine), so the thread gets its own scheduling back at the end.
    with _scheduling_kept():
        return _run_bridge(robot, path, human, host, settings, config)


@contextlib.contextmanager
def _scheduling_kept():
    import os

    try:
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    except (OSError, AttributeError):  # not Linux
        yield
        return
    try:
        yield
    finally:
        try:
            os.sched_setscheduler(0, policy, param)
        except OSError:
            pass


def _run_bridge(robot, path, human, host, settings, config):
    settings = settings or BridgeSettings()
    check_joint_count(robot.nq, robot.name)
    pf = pylibfranka()
    arm = connect(host)
    problem = readiness_problem(arm.read_once(), robot.nq)
    if problem:
        raise FrankaError(f"{host}: {problem}; no motion was commanded")
    config = libfranka_config(config)
    warm_seconds = warm_up(robot, path, human, settings, config)
    q_now, _, _ = _robot_state(arm.read_once())
    phases = _phases(robot, path, q_now, settings, config)
    cap = settings.time_cap if settings.time_cap is not None else 3.0 * path.duration + 20.0
    rec = _Recorder(robot.nq)
    errors: list[str] = []
    reasons: dict[str, str] = {}  # the first stop of each cause, its readable reason
    stops = 0
    completed = False
    k_phase, (phase_name, sup, _) = 0, phases[0]
    t, t_phase0 = 0.0, 0.0
    last_state, final_reason = State.STOPPED, ""
    wall0 = time.perf_counter()
    try:
        ctrl = arm.start_joint_position_control(pf.ControllerMode.JointImpedance)
    except Exception as exc:  # noqa: BLE001 - libfranka's ControlException, CommandException
        raise FrankaError(f"{host}: the robot refused to start joint-position control: {exc}; "
                          "no motion was commanded") from None
    try:
        while True:
            c0 = time.perf_counter()
            state, period = ctrl.readOnce()
            dt = period.to_sec()
            t += dt
            q, qd, tau = _robot_state(state)
            mode = getattr(state.robot_mode, "name", str(state.robot_mode))
            # Idle only while the motion starts (the first states may precede the switch to Move).
            if state.current_errors or not (mode == "Move" or (mode == "Idle" and rec.n < _STARTING_CYCLES)):
                errors.append(f"t={t:.3f} s: robot mode {mode}, errors: {state.current_errors or 'none'}")
                break
            tp = t - t_phase0
            u0 = time.perf_counter()
            # The person moves on the robot's clock, the supervisor runs on the phase's: the
            # observation's stamp (a tracker's sample time, or t) moves to the phase's clock.
            seen = human.observation(t)
            seen.stamp = seen.stamp - t_phase0
            out = sup.update(tp, seen, q, qd)
            u1 = time.perf_counter()
            cmd, diag = out.command, out.diagnostics
            if diag.state in (State.REACTING, State.STOPPING) and last_state not in (State.REACTING, State.STOPPING):
                stops += 1
                reasons.setdefault(diag.cause.value, diag.reason)
            last_state, final_reason = diag.state, diag.reason
            done = diag.state is State.DONE
            last_phase = k_phase == len(phases) - 1
            finished = (done and last_phase) or t >= cap
            jp = pf.JointPositions(cmd.q.tolist())
            jp.motion_finished = finished
            ctrl.writeOnce(jp)
            c1 = time.perf_counter()
            rec.add(t=t, period=dt, q=q, qd=qd, tau_j=tau, q_cmd=cmd.q, qd_ref=cmd.qd, gamma=cmd.gamma,
                    state=STATE_CODES[diag.state], phase=k_phase, cause=_CAUSE_CODES[diag.cause], t_s=diag.t_s,
                    distance=diag.distance,
                    update_us=(u1 - u0) * 1e6, cycle_us=(c1 - c0) * 1e6)
            if finished:
                completed = done and last_phase
                break
            if done:  # the approach reached the start at rest: the path's supervisor takes over
                k_phase += 1
                phase_name, sup, _ = phases[k_phase]
                t_phase0 = t
                last_state = State.STOPPED
    except Exception as exc:  # noqa: BLE001 - a ControlException or NetworkException ends the motion
        errors.append(f"t={t:.3f} s: {type(exc).__name__}: {exc}")
    finally:
        wall = time.perf_counter() - wall0
        try:
            arm.stop()
        except Exception:  # noqa: BLE001 - nothing left to stop
            pass
        for _, phase_sup, _ in phases:
            phase_sup.close()
    series = rec.series()
    summary = _summary(series, robot, host, stops, errors, completed, wall, phases)
    summary["stop_causes"] = reasons
    summary["final_state"] = last_state.value
    summary["final_reason"] = final_reason
    summary["warm_up_seconds"] = warm_seconds
    return BridgeResult(series, summary)


def _summary(series: dict[str, np.ndarray], robot: RobotModel, host: str, stops: int, errors: list[str],
             completed: bool, wall: float, phases) -> dict:
    period = series["period"][1:]  # the first period is 0: no state before it
    upd, cyc = series["update_us"], series["cycle_us"]

    def pct(x, p):
        return float(np.percentile(x, p)) if x.size else math.nan

    s = {"host": host, "robot": robot.name, "interface": "pylibfranka joint positions (readOnce/writeOnce)",
         "rate_limiter": "off: writeOnce sends the command as it is; a refused command is a reflex error",
         "phases": [name for name, _, _ in phases], "path_duration": phases[-1][2],
         "completed": completed, "errors": errors, "stops": stops,
         "cycles": int(series["t"].size), "robot_seconds": float(series["t"][-1]) if series["t"].size else 0.0,
         "wall_seconds": wall,
         "missed_cycles": int(np.round(np.maximum(period / 1e-3 - 1.0, 0.0)).sum()) if period.size else 0,
         "longest_period_ms": float(period.max() * 1e3) if period.size else math.nan,
         "update_us_median": pct(upd, 50), "update_us_p99": pct(upd, 99),
         "update_us_max": float(upd.max()) if upd.size else math.nan,
         "cycle_us_median": pct(cyc, 50), "cycle_us_p99": pct(cyc, 99)}
    # The FR3's command limits; another arm's (a Panda's) are not in safestop yet.
    if robot.name == "fr3" and series["q_cmd"].shape[0] >= 4:
        s.update(command_excess(series["q_cmd"], series["t"]).as_dict())
    return s
