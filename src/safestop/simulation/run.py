"""One closed-loop simulation: robot, person, supervisor, controller, at 1 kHz.

Runs until the robot reaches gamma = 1 or a time cap. Records the time series (q, qd,
references, torques, t_s, r_SZ, S_h, human pose, supervisor state and its reason) and the metrics of
DEFAULTS.md, verifying every executed stop at 0.1 ms.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from safestop.geometry.distance_kernel import closest_pair
from safestop.human import HumanMotion, WalkingMotion
from safestop.paths.path_dynamics import PathDynamics
from safestop.paths.quintic_path import QuinticPath
from safestop.robot.dynamics import rnea
from safestop.robot.model import RobotModel
from safestop.simulation.plant import ComputedTorqueController, ControllerGains, Plant
from safestop.stops.constraints import ConstraintSet
from safestop.stops.planners import default_chain, make_planner
from safestop.stops.solvers import ExactSolver, SQPSolver
from safestop.stops.verify import verify_stop
from safestop.supervisor.reasons import reason_key
from safestop.supervisor.supervisor import (
    STATE_CODES,
    HumanObservation,
    State,
    Supervisor,
    SupervisorSettings,
)

MOVING_STATES = (State.MOVING, State.REACTING, State.STOPPING, State.RESUMING)
_ON_LAW = (State.MOVING, State.RESUMING)
_HALTING = (State.REACTING, State.STOPPING, State.STOPPED)
_AT_REST = (State.STOPPED, State.DONE)


def _supervisor_counters(sup: Supervisor, robot: RobotModel, constraints: ConstraintSet, path: QuinticPath,
                         chain, verify: bool) -> dict:
    """What the monitors, the fallback chain and the verified stops did (summary columns).

    ``fallback_worst_ratio`` is the worst dense ratio (torque or acceleration) over the
    executed fallback stops, re-checked here at 0.1 ms (0 without fallbacks).
    """
    c = sup.counters()
    worst = 0.0
    if verify:
        for st in sup.fallback_stops:
            v = verify_stop(robot, st, constraints, path, chain=chain, path_deviation=False)
            acc = v.worst_acceleration_ratio
            worst = max(worst, v.worst_torque_ratio, acc if math.isfinite(acc) else 0.0)
    out = {k: (float(v) if isinstance(v, float) else int(v)) for k, v in c.items() if k != "verify_seconds"}
    out["fallback_stops"] = len(sup.fallback_stops)
    out["fallback_worst_ratio"] = float(worst)
    out["latched_fault"] = sup.fault
    return out


@dataclass
class SimulationOptions:
    """How to run one simulation.

    Parameters
    ----------
    time_cap
        Give up after this much simulated time [s] (reported as not completed).
    ideal_tracking
        The robot follows the reference exactly (no controller or plant): faster.
    plant_robot
        A different model for the plant (mismatch); the planning model by default.
    gains
        Controller gains.
    verify_stops
        Verify every executed stop at 0.1 ms.
    record
        Keep the per-cycle time series.
    optimal_reference_every
        Every this many safety checks, also compute the time-optimal stop from the same
        state and record the ratio of the approach's t_s to it (0: never).
    drive_limit
        Optional callable t -> tau_max [N m], what the drives can deliver at ``t`` (fault
        injection: torque limits lowered at run time; the controller saturates there). The
        supervisor keeps planning with its constraint set. Ignored with ``ideal_tracking``.
    measurement_filter
        Optional callable (t, q) -> q: what the supervisor measures instead of the plant's q
        (fault injection: an offset or a wrong joint reading); the controller and the contacts
        use the true q.
    """

    time_cap: float = 120.0
    ideal_tracking: bool = False
    plant_robot: RobotModel | None = None
    gains: ControllerGains = field(default_factory=ControllerGains)
    verify_stops: bool = True
    record: bool = True
    optimal_reference_every: int = 10
    drive_limit: Callable[[float], np.ndarray] | None = None
    measurement_filter: Callable[[float, np.ndarray], np.ndarray] | None = None


@dataclass
class RunResult:
    """Time series (columns of equal length), the summary metrics, and the stops started
    per cause (:func:`~safestop.supervisor.reasons.reason_key` of the reason, emergency
    holds included)."""

    series: dict[str, np.ndarray]
    summary: dict
    stop_reasons: dict[str, int] = field(default_factory=dict)


class _HumanTable:
    """The person's SSLs at every cycle, precomputed over one period of a periodic motion.

    A walking motion repeats every few seconds; tabulating one period at the control rate
    replaces a per-cycle evaluation by an index. Motions without a period are evaluated
    every cycle.
    """

    def __init__(self, human: HumanMotion, dt: float) -> None:
        self.human = human
        self.n = 0
        period = getattr(human, "period", None)
        if period is not None and period > 0:
            n = int(round(period / dt))
            if n > 0 and abs(n * dt - period) < 1e-9 * period:
                h = human.ssls_many(np.arange(n) * dt)
                self.a, self.b, self.radius = np.ascontiguousarray(h.a), np.ascontiguousarray(h.b), h.radius
                self.n = n

    def at(self, k: int, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.n:
            i = k % self.n
            return self.a[i], self.b[i], self.radius
        h = self.human.ssls(t)
        return h.a, h.b, h.radius


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def simulate(robot: RobotModel, path: QuinticPath, constraints: ConstraintSet, approach: str,
             solver: ExactSolver | SQPSolver, *, human: HumanMotion | None = None,
             settings: SupervisorSettings | None = None, options: SimulationOptions | None = None,
             pd: PathDynamics | None = None, chain=None, human_filter=None) -> RunResult:
    """Simulate one task execution.

    Parameters
    ----------
    robot, path, constraints, approach, solver
        What to simulate and how the supervisor plans.
    human
        The person (default: the walking motion of DEFAULTS.md); ``None`` entries from
        ``human_filter`` model lost data.
    settings, options
        Supervisor and simulation settings.
    pd
        Precomputed path dynamics (computed here if not given).
    chain
        Optional compiled kinematic chain for approach (2).
    human_filter
        Optional callable (t, HumanObservation) -> HumanObservation | None that corrupts
        what the supervisor sees (fault injection); the true person is used for contacts.
    """
    settings = settings or SupervisorSettings()
    options = options or SimulationOptions()
    human = human if human is not None else WalkingMotion()
    wall0 = time.perf_counter()
    if chain is None:
        chain = default_chain(robot)
    pd = pd if pd is not None else PathDynamics(robot, path, chain=chain)
    planner = make_planner(approach, pd, constraints, chain=chain)
    reference = None
    if options.optimal_reference_every > 0 and planner.name != "time_optimal":
        reference = make_planner("time_optimal", pd, constraints)
    sup = Supervisor(pd, planner, solver, settings, reference=reference,
                     reference_every=options.optimal_reference_every)
    dt = settings.period
    n_max = int(round(options.time_cap / dt)) + 1
    q0 = path.q(0.0)
    plant_robot = options.plant_robot or robot
    plant = Plant(plant_robot, q0)
    ctrl = ComputedTorqueController(robot, options.gains)
    data = robot.create_data()
    r_v = robot.ssl_radii
    ssl_index = np.ascontiguousarray(robot.ssl_point_index, dtype=np.int64)
    ns = robot.n_ssl

    rec = options.record
    cols: dict[str, list] = {k: [] for k in (
        "t", "state", "reason", "gamma", "t_s", "s_h", "margin", "distance", "clearance", "flagged", "solve_us")}
    arr: dict[str, list] = {k: [] for k in ("q", "qd", "q_ref", "qd_ref", "tau", "r_sz", "human_pose")}
    sat_count = 0
    sat_cycles = 0
    max_track = 0.0
    min_clear_moving = math.inf
    contacts = 0
    ts_moving: list[float] = []
    rsz_moving: list[np.ndarray] = []
    # The other readings of the paper's "RMS ... of each simulation" (docs/fidelity.md): the
    # t_s and r_SZ of each executed stop when it is triggered, and those of every cycle.
    ts_stops: list[float] = []
    rsz_stops: list[np.ndarray] = []
    ts_all: list[float] = []
    rsz_all: list[np.ndarray] = []
    solve_times: list[float] = []
    done_t = math.nan
    stop_reasons: dict[str, int] = {}
    fail_safe_cycles = 0
    max_rest_speed = 0.0
    rest_monitor = sup.settings.rest_speed_limit is not None
    prev_state = sup.state
    has_pose = hasattr(human, "pose")
    table = _HumanTable(human, dt)
    for k in range(n_max):
        t = k * dt
        h_a, h_b, h_r = table.at(k, t)
        obs = HumanObservation(h_a, h_b, h_r, t)
        seen = human_filter(t, obs) if human_filter is not None else obs
        q_meas = plant.q if options.measurement_filter is None else options.measurement_filter(t, plant.q)
        # The rest monitor reads the measured joint speed (the plant's).
        out = sup.update(t, seen, q_meas, plant.qd if rest_monitor else None)
        cmd, dg = out.command, out.diagnostics
        if dg.state in _HALTING and prev_state in _ON_LAW:
            key = reason_key(dg.reason)
            stop_reasons[key] = stop_reasons.get(key, 0) + 1
            ts_stops.append(dg.t_s)
            rsz_stops.append(dg.r_sz)
        ts_all.append(dg.t_s)
        rsz_all.append(dg.r_sz)
        prev_state = dg.state
        if dg.reason.startswith("fail-safe"):
            fail_safe_cycles += 1
        if options.drive_limit is not None:
            ctrl.tau_max = np.asarray(options.drive_limit(t), dtype=float)
        if options.ideal_tracking:
            plant.q, plant.qd = cmd.q.copy(), cmd.qd.copy()
            tau = rnea(robot, data, cmd.q, cmd.qd, cmd.qdd)
            sat = np.abs(tau) > robot.limits.tau_max
        else:
            tau, sat = ctrl.torque(plant.q, plant.qd, cmd.q, cmd.qd, cmd.qdd)
        if sat.any():
            sat_count += int(sat.sum())
            sat_cycles += 1
        track = float(np.abs(cmd.q - plant.q).max())
        max_track = max(max_track, track)
        # True clearance between the robot's and the person's SSL surfaces (the supervisor's
        # forward kinematics at the measured q is reused: same configuration, same points).
        clear = closest_pair(sup.robot_points(plant.q), ssl_index, h_a, h_b, r_v, h_r)[0]
        speed = float(np.abs(plant.qd).max())
        moving = dg.state in MOVING_STATES and speed > 1e-6
        if dg.state in _AT_REST:
            max_rest_speed = max(max_rest_speed, speed)
        if moving:
            min_clear_moving = min(min_clear_moving, clear)
            if clear < 0:
                contacts += 1
        if dg.checked and dg.state in (State.MOVING, State.RESUMING):
            ts_moving.append(dg.t_s)
            rsz_moving.append(dg.r_sz)
        if dg.checked:
            solve_times.append(dg.solve_seconds)
        if rec:
            cols["t"].append(t)
            cols["state"].append(STATE_CODES[dg.state])
            cols["reason"].append(dg.reason)
            cols["gamma"].append(cmd.gamma)
            cols["t_s"].append(dg.t_s)
            cols["s_h"].append(dg.s_h)
            cols["margin"].append(dg.margin)
            cols["distance"].append(dg.distance)
            cols["clearance"].append(clear)
            cols["flagged"].append(dg.solver_flagged)
            cols["solve_us"].append(dg.solve_seconds * 1e6)
            arr["q"].append(plant.q.copy())
            arr["qd"].append(plant.qd.copy())
            arr["q_ref"].append(cmd.q)
            arr["qd_ref"].append(cmd.qd)
            arr["tau"].append(tau)
            arr["r_sz"].append(dg.r_sz)
            arr["human_pose"].append(human.pose(t) if has_pose else (math.nan,) * 3)
        if dg.state is State.DONE:
            done_t = t
            break
        if not options.ideal_tracking:
            plant.step(tau, dt)
    wall = time.perf_counter() - wall0

    # Verify every executed stop against the planning model at 0.1 ms.
    worst_ratio = 0.0
    worst_dev_j = 0.0
    worst_dev_c = 0.0
    worst_jump = 0.0
    verified = 0
    if options.verify_stops:
        for stop in sup.stops:
            if stop.t_start > (done_t if math.isfinite(done_t) else n_max * dt):
                continue
            v = verify_stop(robot, stop, constraints, path, chain=chain)
            verified += 1
            worst_ratio = max(worst_ratio, v.worst_torque_ratio)
            worst_dev_j = max(worst_dev_j, v.path_deviation_joint)
            worst_dev_c = max(worst_dev_c, v.path_deviation_tcp)
            worst_jump = max(worst_jump, v.start_jump)
    rsz = np.array(rsz_moving) if rsz_moving else np.full((1, ns), np.nan)
    rsz_s = np.array(rsz_stops) if rsz_stops else np.full((1, ns), np.nan)
    rsz_a = np.array(rsz_all) if rsz_all else np.full((1, ns), np.nan)
    summary = {
        "approach": planner.name,
        "constraints": constraints.name,
        "solver": solver.name,
        "completed": bool(math.isfinite(done_t)),
        "t_time": float(done_t) if math.isfinite(done_t) else float("nan"),
        "r_stops": int(sup.n_stops),
        "rms_t_s": _rms(np.array(ts_moving)),
        **{f"rms_r_sz_{i + 1}": _rms(rsz[:, i]) for i in range(ns)},
        "rms_t_s_stops": _rms(np.array(ts_stops)),
        **{f"rms_r_sz_{i + 1}_stops": _rms(rsz_s[:, i]) for i in range(ns)},
        "rms_t_s_all": _rms(np.array(ts_all)),
        **{f"rms_r_sz_{i + 1}_all": _rms(rsz_a[:, i]) for i in range(ns)},
        "min_clearance_moving": float(min_clear_moving),
        "contacts_moving": int(contacts),
        "saturated_cycles": int(sat_cycles),
        "saturations": int(sat_count),
        "max_tracking_error": float(max_track),
        "infeasible_cycles": int(sup.n_flagged),
        "verified_stops": int(verified),
        "worst_torque_ratio": float(worst_ratio),
        "worst_path_deviation_joint": float(worst_dev_j) if sup.n_stops else 0.0,
        "worst_path_deviation_tcp": float(worst_dev_c) if sup.n_stops else 0.0,
        "worst_start_jump": float(worst_jump),
        "median_solve_us": float(np.median(solve_times) * 1e6) if solve_times else float("nan"),
        "ts_ratio_to_optimal_median": float(np.median(sup.ts_ratios)) if sup.ts_ratios else float("nan"),
        "ts_ratio_to_optimal_min": float(np.min(sup.ts_ratios)) if sup.ts_ratios else float("nan"),
        "optimal_fallbacks": int(sup.n_fallbacks),
        "stops_fail_safe": int(sum(n for r, n in stop_reasons.items() if r.startswith("fail-safe"))),
        "fail_safe_cycles": int(fail_safe_cycles),
        "solver_faults": int(getattr(sup, "n_solver_faults", 0)),
        "max_rest_speed": float(max_rest_speed),
        **_supervisor_counters(sup, robot, constraints, path, chain, options.verify_stops),
        "cycles": int(k + 1),
        "wall_seconds": float(wall),
        "verify_seconds": float(time.perf_counter() - wall0 - wall),
    }
    series: dict[str, np.ndarray] = {}
    if rec:
        # Reasons stay Python strings (object array): most are "" and share one object.
        series = {k2: np.asarray(v, dtype=object if k2 == "reason" else None) for k2, v in cols.items()}
        for k2, v in arr.items():
            series[k2] = np.asarray(v)
    return RunResult(series, summary, stop_reasons)
