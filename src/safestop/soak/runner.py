"""The soak: hours of simulated continuous operation, watching memory, timing and invariants.

The robot repeats random tasks: each time it finishes one (the supervisor reaches ``done``)
it starts the next, a new seeded random trajectory from the trajectory generator that
begins where the last one ended (the generator's start pose is the robot's current
configuration, so the motion is continuous). The person keeps walking (the configured
:class:`~safestop.human.WalkingMotion`, one continuous time across tasks). The supervisor,
the computed-torque controller and the plant run at the control period exactly as in
:func:`safestop.simulation.run.simulate`, one :class:`Supervisor` per task.

Every ``sample_every`` simulated seconds a sample records the resident memory (from
``/proc/self/statm``), the Python heap (``sys.getallocatedblocks``), and over the window the
mean, p99 and maximum wall time of a control cycle and of the supervisor's solve. Every
cycle checks the invariants: the command and the torque are finite, no contact while the
robot moves, the supervisor neither raises nor falls back on its internal-error emergency,
no state lasts longer than it can (reacting: t_r; stopping: t_s,max; resuming: the blend;
moving: t_n; stopped: ``stuck_after``), no task overruns the time cap; and every executed
stop is verified (:func:`~safestop.stops.verify.verify_stop`, 0.1 ms, exact dynamics) for
its torque ratio.

``safestop soak`` writes ``samples.csv``, ``tasks.csv``, ``summary.json`` (memory growth
per hour, drift of the per-cycle time between the first and last quarter, invariant
violations) and ``soak.png``.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field

try:
    import resource
except ImportError:  # pragma: no cover - not on Windows
    resource = None
from pathlib import Path

import numpy as np

from safestop.config import Config, default_config
from safestop.factory import (
    make_constraints,
    make_generator,
    make_human,
    make_options,
    make_robot,
    make_solver_from,
    make_supervisor_settings,
)
from safestop.geometry.distance_kernel import pairwise_distances
from safestop.paths.path_dynamics import PathDynamics
from safestop.paths.random_trajectory import RandomTrajectoryGenerator
from safestop.robot.dynamics import rnea
from safestop.robot.kinematics import frame_points, ssl_segments
from safestop.simulation.plant import ComputedTorqueController, Plant
from safestop.simulation.run import MOVING_STATES, _HumanTable
from safestop.soak.collector import Collections, check_gc_mode, collect_at_rest, collector
from safestop.soak.floor import NoiseFloor
from safestop.soak.phases import Phases
from safestop.stops.planners import approach_name, default_chain, make_planner
from safestop.stops.verify import verify_stop
from safestop.supervisor.causes import StopCause
from safestop.supervisor.supervisor import HumanObservation, State, Supervisor

#: Log-spaced histogram of cycle times (1 us to 10 s) for whole-run percentiles in constant memory.
_HIST_EDGES = np.logspace(-6, 1, 701)
#: The first invariant violations that the summary lists.
_MAX_LOGGED = 50
#: The calls over the budget in own time that the summary lists (the first ones): 50 were all
#: one task's in a soak whose planning fell behind, the other 46 unseen.
_MAX_OVER_LOGGED = 200


#: ``resource.RUSAGE_THREAD`` (Linux), looked up once: the loop asks twice per cycle.
_RUSAGE_THREAD = getattr(resource, "RUSAGE_THREAD", None) if resource is not None else None


def thread_usage():
    """The calling thread's resource usage (``getrusage(RUSAGE_THREAD)``: page faults, context
    switches), or None where there is none (not Linux)."""
    return resource.getrusage(_RUSAGE_THREAD) if _RUSAGE_THREAD is not None else None


def steal_seconds() -> float:
    """Processor time the hypervisor has taken from this virtual machine's processors since it
    booted, all processors together [s] (the ``steal`` column of ``/proc/stat``; NaN where there
    is none). It is time a thread waits without being preempted by this kernel."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return math.nan


def rss_bytes() -> int:
    """Resident set size of this process [bytes] (``/proc/self/statm``; peak RSS elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        import resource

        return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


def _hist_percentile(counts: np.ndarray, q: float) -> float:
    total = counts.sum()
    if total == 0:
        return math.nan
    i = int(np.searchsorted(np.cumsum(counts), q / 100.0 * total))
    i = min(i, counts.size - 1)
    return float(math.sqrt(_HIST_EDGES[i] * _HIST_EDGES[i + 1]))  # bin centre (log scale)


def _stats(x: np.ndarray) -> tuple[float, float, float]:
    if x.size == 0:
        return math.nan, math.nan, math.nan
    return float(x.mean()), float(np.percentile(x, 99)), float(x.max())


def drift_between_quarters(t: np.ndarray, values: np.ndarray) -> dict:
    """The mean of ``values`` over the first and the last quarter of the times ``t``, and its drift.

    The drift is in percent of the first quarter's mean: 0 when neither quarter measured
    anything (a paced run solves in its worker, so its loop may time no solve at all), NaN when
    only the first quarter measured nothing or a quarter holds no sample.
    """
    total = t[-1] if t.size else 0.0
    first = values[t <= total / 4 + 1e-9]
    last = values[t > 3 * total / 4 + 1e-9]
    if first.size == 0 or last.size == 0:
        return {"first_quarter": math.nan, "last_quarter": math.nan, "drift_percent": math.nan}
    a = float(np.nanmean(first)) if np.isfinite(first).any() else math.nan
    b = float(np.nanmean(last)) if np.isfinite(last).any() else math.nan
    drift = (b / a - 1.0) * 100.0 if a > 0 else (0.0 if a == 0 and b == 0 else math.nan)
    return {"first_quarter": a, "last_quarter": b, "drift_percent": drift}


@dataclass
class SoakResult:
    """Samples (one dict per window), tasks (one dict per task) and the summary."""

    samples: list[dict]
    tasks: list[dict]
    summary: dict
    paths: dict[str, Path] = field(default_factory=dict)


class _Records:
    """Rows of numbers kept in a preallocated array, so that recording does not grow the heap.

    The Python heap is one of the soak's measurements: a list of dicts of floats would add
    about 20 objects per row and hide (or fake) a leak.
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = max(int(capacity), 1)
        self.n = 0
        self.columns: list[str] = []
        self.kinds: list[type] = []
        self.data: np.ndarray | None = None

    def append(self, row: dict) -> None:
        if self.data is None:
            self.columns = list(row)
            self.kinds = [bool if isinstance(v, bool) else int if isinstance(v, int) else float for v in row.values()]
            self.data = np.full((self.capacity, len(self.columns)), np.nan)
        if self.n == self.data.shape[0]:  # more than planned: grow (not expected)
            self.data = np.concatenate([self.data, np.full_like(self.data, np.nan)])
        self.data[self.n] = [float(row[c]) for c in self.columns]
        self.n += 1

    def __len__(self) -> int:
        return self.n

    def rows(self) -> list[dict]:
        if self.data is None:
            return []
        return [{c: (k(v) if math.isfinite(v) else math.nan) if k is not float else float(v)
                 for c, k, v in zip(self.columns, self.kinds, r)} for r in self.data[:self.n]]


class _Task:
    """One task: its path, path tables, planner and supervisor."""

    def __init__(self, index: int, seed: int, sample, pd: PathDynamics, sup: Supervisor, t0: float,
                 setup_seconds: float) -> None:
        self.index, self.seed, self.sample, self.pd, self.sup = index, seed, sample, pd, sup
        self.t0, self.setup_seconds = t0, setup_seconds


class Soak:
    """Continuous operation over many tasks; :meth:`run` returns a :class:`SoakResult`.

    Parameters
    ----------
    cfg
        Configuration (robot, person, trajectories, supervisor, stop problem, gains).
    approach
        The stop approach (``path_consistent``, ``quintic``, ``time_optimal``, or 1, 2, 3, 3s).
    seed
        Task ``i`` draws its trajectory with seed ``seed * 1_000_000 + i``.
    constraints
        Constraint set of the stop problem (``paper`` or ``franka``).
    solver
        Stop-time solver (default: the configuration's).
    sample_every
        Simulated seconds per sample window.
    torque_tolerance
        A verified stop whose worst torque ratio exceeds 1 + this is a violation.
    stuck_after
        Longest acceptable stay in ``stopped`` [s] (the person walks on within seconds).
    start_at_rest
        Start each task held at rest at gamma = 0, so that its first motion needs the
        supervisor's resume check to pass (as after a stop). Off: each task starts on the
        nominal law at once, as :class:`Supervisor` does and as the study's simulations
        start, and a task that begins next to the person moves for t_r + t_s before it stops.
    pace
        One cycle per period of the wall clock, the stops planned ahead by a worker process.
    gc_mode
        Python's collector during the loop (:data:`~safestop.soak.collector.GC_MODES`; default
        ``"freeze"``, as ``safestop latency`` and the README's control loop).
    phases
        Time the parts of each update and log them for the calls over the budget
        (:mod:`safestop.soak.phases`; a diagnosis: the wrappers cost every call some microseconds).
    floor_us
        Time the machine's noise floor (:class:`~safestop.soak.floor.NoiseFloor`, sized to
        this CPU time [us]) after every update; None: not timed.
    """

    def __init__(self, cfg: Config | None = None, *, approach: str = "path_consistent", seed: int = 0,
                 constraints: str = "paper", solver: str | None = None, sample_every: float = 10.0,
                 torque_tolerance: float = 1e-3, stuck_after: float = 60.0, start_at_rest: bool = False,
                 pace: bool = False, gc_mode: str = "freeze", floor_us: float | None = None,
                 phases: bool = False) -> None:
        self.cfg = cfg or default_config()
        self.approach = approach_name(approach)
        if int(seed) != seed or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        self.seed = int(seed)
        self.robot = make_robot(self.cfg)
        self.chain = default_chain(self.robot)
        self.constraints = make_constraints(self.cfg, self.robot, constraints)
        self.solver = make_solver_from(self.cfg, solver)
        self.settings = make_supervisor_settings(self.cfg)
        self.options = make_options(self.cfg)
        self.human = make_human(self.cfg)
        self.dt = self.settings.period
        n = int(round(sample_every / self.dt))
        if not n >= 1:
            raise ValueError(f"sample_every must be at least one period ({self.dt} s), got {sample_every!r}")
        self.sample_cycles = n
        self.torque_tolerance = float(torque_tolerance)
        self.start_at_rest = bool(start_at_rest)
        #: Paced on the wall clock, one cycle per period, the stops planned ahead by a worker
        #: process as in a control loop; else as fast as it goes, planned in the cycle that asks
        #: (InlineWorker: the same numbers on every run).
        self.pace = bool(pace)
        #: What the loop does about Python's collector (soak.collector) and, if not None, the CPU
        #: time [us] of the machine's noise floor timed after every update (soak.floor).
        self.gc_mode = check_gc_mode(gc_mode)
        if floor_us is not None and not (math.isfinite(floor_us) and floor_us > 0):
            raise ValueError(f"floor_us must be a positive number of microseconds or None, got {floor_us!r}")
        self.floor_us = floor_us
        #: Whether to time the parts of each update (:mod:`safestop.soak.phases`, a diagnosis).
        self.phases = bool(phases)
        s = self.cfg.supervisor
        dt = self.dt
        # A stop planned ahead brakes at its instant on the planning grid, up to plan_spacing
        # periods after t + t_r (SupervisorSettings.plan_spacing; its zone counts the lead).
        lead = self.settings.plan_spacing * dt if self.settings.planning == "ahead" else 0.0
        self.state_limits = {  # longest possible stay in each state [s]
            State.REACTING: s.reaction_time + lead + 2 * dt,
            State.STOPPING: self.cfg.stop.t_max + 2 * dt,
            State.RESUMING: s.resume_blend + 2 * dt,
            State.MOVING: self.cfg.trajectory.duration + 2 * dt,
            State.STOPPED: float(stuck_after),
            State.DONE: 2 * dt,
        }

    # --- tasks ----------------------------------------------------------------------
    def _new_task(self, index: int, start: np.ndarray, t0: float) -> _Task:
        w0 = time.perf_counter()
        t = self.cfg.trajectory
        gen = RandomTrajectoryGenerator(self.robot, start, n_points=t.n_points, duration=t.duration,
                                        bench_clearance=t.bench_clearance, sampler=t.sampler)
        seed = self.seed * 1_000_000 + index
        sample = gen.sample(seed)
        pd = PathDynamics(self.robot, sample.path, chain=self.chain)
        planner = make_planner(self.approach, pd, self.constraints, chain=self.chain)
        reference = None
        if self.options.optimal_reference_every > 0 and planner.name != "time_optimal":
            reference = make_planner("time_optimal", pd, self.constraints)
        sup = Supervisor(pd, planner, self.solver, self.settings, reference=reference,
                         reference_every=self.options.optimal_reference_every, t0=t0,
                         start_stopped=self.start_at_rest, worker="process" if self.pace else "inline")
        return _Task(index, seed, sample, pd, sup, t0, time.perf_counter() - w0)

    def _finish_task(self, task: _Task, t_end: float, completed: bool) -> dict:
        w0 = time.perf_counter()
        worst = 0.0
        over = 0
        sup = task.sup
        for stop in sup.stops:
            if stop.t_start > t_end:  # planned, but the soak ended before it began
                continue
            v = verify_stop(self.robot, stop, self.constraints, task.sample.path, chain=self.chain)
            worst = max(worst, v.worst_torque_ratio)
            if not v.worst_torque_ratio <= 1.0 + self.torque_tolerance:
                over += 1
                self._violate("torque_ratio_above_limit", t_end,
                              f"task {task.index}: stop at {stop.t_start:.3f} s, torque ratio "
                              f"{v.worst_torque_ratio:.4f}")
        # Its planning process ends now, not with the collection that finds the supervisor: a
        # task later, its idle polls beside the next task's all that time.
        sup.close()
        return {
            "task": task.index, "seed": task.seed, "t_start": task.t0, "t_end": t_end,
            "duration": t_end - task.t0, "completed": completed, "stops": int(sup.n_stops),
            "verified_stops": len([s for s in sup.stops if s.t_start <= t_end]),
            "late_plans": sup.n_late_plans,
            "worst_torque_ratio": worst, "stops_over_limit": over, "infeasible_cycles": int(sup.n_flagged),
            "rejected_trajectories": int(task.sample.rejected), "setup_seconds": task.setup_seconds,
            "verify_seconds": time.perf_counter() - w0,
        }

    def _violate(self, kind: str, t: float, message: str) -> None:
        self.violations[kind] = self.violations.get(kind, 0) + 1
        if len(self.violation_log) < _MAX_LOGGED:
            self.violation_log.append({"kind": kind, "t": round(t, 6), "message": message})

    def _points(self, data, q: np.ndarray, zero: np.ndarray) -> np.ndarray:
        """The robot's SSL end points at ``q`` (the compiled chain's with joint speeds ``zero``,
        else Pinocchio's)."""
        if self.chain is not None:
            return self.chain.point_kinematics(q, zero)[0]
        return frame_points(self.robot, data, q)

    # --- the loop -------------------------------------------------------------------
    def run(self, hours: float = 1.0, progress: bool = False) -> SoakResult:
        """Simulate ``hours`` of operation; return the samples, the tasks and the summary."""
        if not (math.isfinite(hours) and hours > 0):
            raise ValueError(f"hours must be a positive number, got {hours!r}")
        robot, dt = self.robot, self.dt
        n_total = max(int(round(hours * 3600.0 / dt)), 1)
        rest_monitor = self.settings.rest_speed_limit is not None
        self.violations = {k: 0 for k in (
            "supervisor_raised", "internal_error_cycles", "non_finite_command", "non_finite_torque",
            "contact_while_moving", "state_stuck", "task_over_time_cap", "torque_ratio_above_limit")}
        self.violation_log: list[dict] = []
        time_cap = self.cfg.simulation.time_cap
        ideal = self.options.ideal_tracking
        # The configured start pose, or the robot's ready pose (as make_generator does).
        start = make_generator(self.cfg, robot).start.copy()
        plant = Plant(robot, start)
        ctrl = ComputedTorqueController(robot, self.options.gains)
        data = robot.create_data()
        table = _HumanTable(self.human, dt)
        names = tuple(self.human.names)
        zero = np.zeros(robot.nq)
        r_v = robot.ssl_radii
        # The loop's own kernels once before the clock starts: on a cold Numba cache the first
        # call compiles for seconds, which would be the run's longest cycle.
        h_a, h_b, h_r = table.at(0, 0.0)
        ctrl.torque(start, zero, start, zero, zero)
        rnea(robot, data, start, zero, zero)
        Plant(robot, start).step(np.zeros(robot.nq), dt)
        pairwise_distances(*ssl_segments(robot, self._points(data, start, zero)), h_a, h_b)

        m = self.sample_cycles
        cyc = np.empty(m)
        cpu = np.empty(m)
        upd = np.empty(m)
        solve = np.empty(m)
        hist = np.zeros(_HIST_EDGES.size - 1, dtype=np.int64)
        solve_hist = np.zeros_like(hist)
        # The update alone: wall clock and the calling thread's CPU time (its own computation).
        upd_own = np.empty(m)
        upd_hist, own_hist = np.zeros_like(hist), np.zeros_like(hist)
        budget = self.settings.budget
        upd_over = own_over = 0
        noise = None if self.floor_us is None else NoiseFloor(self.floor_us)
        floor_own = np.full(m, math.nan)
        floor_hist = np.zeros_like(hist)
        floor_over, floor_max = 0, 0.0
        # Whether a garbage collection ran inside the update, and the own times of those calls.
        upd_gc = np.zeros(m, dtype=bool)
        upd_fast = np.zeros(m, dtype=bool)
        # Minor and major page faults, preemptions and waits (voluntary switches) inside each update.
        upd_faults = np.zeros((m, 4), dtype=np.int64)
        faults_in = np.zeros(4, dtype=np.int64)  # updates with at least one of each
        upd_state = [""] * m
        last_state = ""  # the state after the last call of the window before ('' before the first)
        over_log: list[dict] = []
        # The parts of each update over the budget (soak.phases): their wall times by cycle.
        parts = Phases() if self.phases else None
        parts_of: dict[int, dict] = {}
        n_timed = 0
        gc_calls = gc_over = 0
        gc_max = 0.0
        upd_max = own_max = 0.0
        samples = _Records(math.ceil(n_total / m) + 1)
        # A task lasts at least t_n (stops and resume blends only slow the path down).
        tasks = _Records(math.ceil(n_total * dt / self.cfg.trajectory.duration) + 2)
        i_cyc = i_solve = 0
        sat_cycles = 0
        flagged_checks = 0
        min_clear = math.inf
        stops_total = 0
        state_since = 0.0
        prev_state = None
        over_cap_reported = False
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=round(n_total * dt), unit="s sim", desc=f"soak {self.approach}", file=sys.stderr)
        with collector(self.gc_mode), Collections() as gcs, \
                (parts.stop_reads() if parts is not None else contextlib.nullcontext()):
            steal0 = steal_seconds()
            wall0 = time.perf_counter()
            self._last_clock = (wall0, time.process_time())
            task: _Task | None = None
            q_end = start
            # The paced clock: cycle k is due k periods after pace0. A task's end (its stops
            # verified) and the next one's set-up are not cycles (a cell sets up a new path while
            # the robot rests), so pace0 moves on by them, rather than the cycles after them
            # running back to back to catch up.
            pace0 = wall0
            for k in range(n_total):
                t = k * dt
                if task is None:
                    w = time.perf_counter()
                    task = self._new_task(len(tasks), q_end, t)  # it starts where the last one ended
                    over_cap_reported = False
                    collect_at_rest(self.gc_mode)  # the set-up's garbage, before its first cycle
                    pace0 += time.perf_counter() - w
                if self.pace:
                    while time.perf_counter() < pace0 + k * dt:
                        pass
                c0 = time.perf_counter()
                p0 = time.thread_time()
                sup = task.sup
                h_a, h_b, h_r = table.at(k, t)
                try:
                    obs = HumanObservation(h_a, h_b, h_r, t, names)
                    n_gc, n_fast = gcs.count, sup.n_fast_cycles
                    if parts is not None:
                        parts.install(sup)
                        before = dict(parts.ns)
                    r0 = thread_usage()
                    u0 = time.thread_time()
                    out = sup.update(t, obs, plant.q, plant.qd) if rest_monitor else sup.update(t, obs, plant.q)
                    upd_own[i_cyc] = time.thread_time() - u0
                    r1 = thread_usage()
                    if r0 is not None:  # page faults, preemptions and waits inside the update
                        upd_faults[i_cyc] = (r1.ru_minflt - r0.ru_minflt, r1.ru_majflt - r0.ru_majflt,
                                             r1.ru_nivcsw - r0.ru_nivcsw, r1.ru_nvcsw - r0.ru_nvcsw)
                    upd_gc[i_cyc] = gcs.count != n_gc
                    upd_fast[i_cyc] = sup.n_fast_cycles != n_fast
                    if parts is not None:
                        n_timed += 1
                        if upd_own[i_cyc] > budget:
                            parts_of[i_cyc] = parts.since(before)
                except Exception as exc:  # noqa: BLE001 - an invariant violation, recorded; hold still
                    self._violate("supervisor_raised", t, f"{type(exc).__name__}: {exc}")
                    out = None
                    upd_own[i_cyc] = math.nan
                    upd_state[i_cyc] = "raised"
                c1 = time.perf_counter()
                if noise is not None:  # the machine's floor, timed after the update (soak.floor)
                    floor_own[i_cyc] = noise.own_seconds()
                if out is None:
                    q_ref, qd_ref, qdd_ref, state, checked = plant.q.copy(), zero, zero, State.STOPPED, False
                else:
                    cmd, dg = out.command, out.diagnostics
                    q_ref, qd_ref, qdd_ref, state, checked = cmd.q, cmd.qd, cmd.qdd, dg.state, dg.checked
                    upd_state[i_cyc] = state.value
                    if not math.isfinite(float(q_ref.sum()) + float(qd_ref.sum()) + float(qdd_ref.sum())):
                        self._violate("non_finite_command", t, f"task {task.index}: {state.value}")
                        q_ref, qd_ref, qdd_ref = plant.q.copy(), zero, zero
                    if checked:
                        solve[i_solve] = dg.solve_seconds
                        i_solve += 1
                        flagged_checks += bool(dg.solver_flagged)
                    if dg.cause is StopCause.INTERNAL_ERROR:
                        self._violate("internal_error_cycles", t, f"task {task.index}: {dg.reason}")
                if ideal:
                    plant.q, plant.qd = q_ref.copy(), qd_ref.copy()
                    tau = rnea(robot, data, q_ref, qd_ref, qdd_ref)
                    sat = np.abs(tau) > robot.limits.tau_max
                else:
                    tau, sat = ctrl.torque(plant.q, plant.qd, q_ref, qd_ref, qdd_ref)
                if sat.any():
                    sat_cycles += 1
                if not math.isfinite(float(tau.sum())):
                    self._violate("non_finite_torque", t, f"task {task.index}: {state.value}")
                    tau = np.zeros(robot.nq)
                # True clearance between the robot's and the person's SSL surfaces.
                a_r, b_r = ssl_segments(robot, self._points(data, plant.q, zero))
                clear = float(np.min(pairwise_distances(a_r, b_r, h_a, h_b) - r_v[:, None] - h_r[None, :]))
                if state in MOVING_STATES and float(np.abs(plant.qd).max()) > 1e-6:
                    min_clear = min(min_clear, clear)
                    if clear < 0:
                        self._violate("contact_while_moving", t, f"task {task.index}: clearance {clear:.4f} m")
                if state is not prev_state:
                    state_since, prev_state = t, state
                elif t - state_since > self.state_limits[state] + 1e-9:
                    self._violate("state_stuck", t, f"task {task.index}: {state.value} since {state_since:.3f} s")
                    state_since = t  # report again only after another full limit
                if not over_cap_reported and t - task.t0 > time_cap:
                    self._violate("task_over_time_cap", t, f"task {task.index}: running for {t - task.t0:.1f} s")
                    over_cap_reported = True
                if not ideal:
                    plant.step(tau, dt)
                c2 = time.perf_counter()
                cpu[i_cyc] = time.thread_time() - p0
                cyc[i_cyc] = c2 - c0
                upd[i_cyc] = c1 - c0
                i_cyc += 1
                if state is State.DONE:
                    w = time.perf_counter()
                    stops_total += sup.n_stops
                    tasks.append(self._finish_task(task, t, True))  # its stops verified, at rest
                    q_end = task.sample.path.q(1.0)
                    task = None
                    pace0 += time.perf_counter() - w
                if i_cyc == m or k == n_total - 1:
                    samples.append(self._sample(t + dt, wall0, cyc[:i_cyc], cpu[:i_cyc], upd[:i_cyc], solve[:i_solve],
                                                len(tasks), stops_total + (task.sup.n_stops if task else 0),
                                                sat_cycles))
                    hist += np.histogram(cyc[:i_cyc], _HIST_EDGES)[0]
                    solve_hist += np.histogram(solve[:i_solve], _HIST_EDGES)[0]
                    u, o = upd[:i_cyc], upd_own[:i_cyc]
                    upd_hist += np.histogram(u, _HIST_EDGES)[0]
                    own_hist += np.histogram(o[np.isfinite(o)], _HIST_EDGES)[0]
                    upd_over += int(np.count_nonzero(u > budget))
                    own_over += int(np.count_nonzero(o > budget))
                    upd_max, own_max = max(upd_max, float(u.max())), max(own_max, float(np.nanmax(o, initial=0.0)))
                    g = o[upd_gc[:i_cyc]]
                    gc_calls += g.size
                    gc_over += int(np.count_nonzero(g > budget))
                    gc_max = max(gc_max, float(np.nanmax(g, initial=0.0)))
                    for i in np.flatnonzero(o > budget)[:_MAX_OVER_LOGGED - len(over_log)]:
                        # Each call over the budget in own time, with the floor's calls around it:
                        # slow too, the machine was; fast, the call was.
                        over_log.append({
                            "t": round(t - (i_cyc - 1 - int(i)) * dt, 6), "own_us": float(o[i]) * 1e6,
                            "wall_us": float(u[i]) * 1e6, "state_before": upd_state[i - 1] if i else last_state,
                            "state_after": upd_state[i], "compiled": bool(upd_fast[i]),
                            "collection": bool(upd_gc[i]),
                            "minor_faults": int(upd_faults[i, 0]), "major_faults": int(upd_faults[i, 1]),
                            "preempted": int(upd_faults[i, 2]), "waited": int(upd_faults[i, 3]),
                            "floor_us": [] if noise is None else
                            [float(x) * 1e6 for x in floor_own[max(int(i) - 1, 0):min(int(i) + 2, i_cyc)]]})
                        if parts is not None:
                            over_log[-1]["parts_us"] = parts_of.get(int(i), {})
                    parts_of.clear()
                    last_state = upd_state[i_cyc - 1] if i_cyc else last_state
                    upd_gc[:] = False
                    faults_in += np.count_nonzero(upd_faults[:i_cyc] > 0, axis=0)
                    upd_faults[:] = 0
                    if noise is not None:
                        f = floor_own[:i_cyc]
                        floor_hist += np.histogram(f, _HIST_EDGES)[0]
                        floor_over += int(np.count_nonzero(f > budget))
                        floor_max = max(floor_max, float(f.max()))
                    i_cyc = i_solve = 0
                    if bar is not None:
                        bar.update(round((t + dt) - bar.n))
        t_end = n_total * dt
        if task is not None:
            stops_total += task.sup.n_stops
            tasks.append(self._finish_task(task, t_end, False))
        wall = time.perf_counter() - wall0
        self._stolen = steal_seconds() - steal0
        if bar is not None:
            bar.close()
        samples, tasks = samples.rows(), tasks.rows()
        summary = self._summary(samples, tasks, hist, solve_hist, hours, n_total, wall,
                                sat_cycles, flagged_checks, min_clear, stops_total)
        # The latency histogram of the update, as `safestop latency` prints it.
        summary["update_time_us"] = {
            "median": _hist_percentile(upd_hist, 50) * 1e6, "p99": _hist_percentile(upd_hist, 99) * 1e6,
            "p999": _hist_percentile(upd_hist, 99.9) * 1e6, "max": upd_max * 1e6,
            "own_median": _hist_percentile(own_hist, 50) * 1e6, "own_p99": _hist_percentile(own_hist, 99) * 1e6,
            "own_p999": _hist_percentile(own_hist, 99.9) * 1e6, "own_max": own_max * 1e6,
            "budget_us": budget * 1e6, "over_budget": upd_over, "own_over_budget": own_over,
            "over_period": int(upd_hist[_HIST_EDGES[1:] > dt].sum()), "paced": self.pace,
            "late_plans": int(sum(tk.get("late_plans", 0) for tk in tasks)),
            "gc_mode": self.gc_mode,
            # The updates inside which a garbage collection ran: how many, their largest own
            # time and how many of them were over the budget in it.
            "with_collection": {"calls": gc_calls, "own_max": gc_max * 1e6, "own_over_budget": gc_over},
            # The first calls over the budget in own time: when, the states before and after, whether
            # the cycle was compiled or had a collection inside, and the floor's calls around it.
            "own_over_budget_calls": over_log,
            # Updates that took a minor or a major page fault, that were preempted, and that waited
            # (gave up the processor themselves: a system call that blocks, a lock) (getrusage).
            "with_faults": {"minor": int(faults_in[0]), "major": int(faults_in[1]), "preempted": int(faults_in[2]),
                            "waited": int(faults_in[3])},
        }
        if parts is not None:  # the mean wall time of each part per update (soak.phases)
            summary["update_time_us"]["parts_mean_us"] = {k: v / 1e3 / max(n_timed, 1) for k, v in parts.ns.items()}
        if noise is not None:  # the machine's noise floor beside the update (safestop.soak.floor)
            summary["noise_floor_us"] = {
                "target": noise.target_us, "calls": int(floor_hist.sum()),
                "median": _hist_percentile(floor_hist, 50) * 1e6, "p999": _hist_percentile(floor_hist, 99.9) * 1e6,
                "max": floor_max * 1e6, "over_budget": floor_over,
            }
        return SoakResult(samples, tasks, summary)

    def _sample(self, t: float, wall0: float, cyc, cpu, upd, solve, tasks_done: int, stops: int, sat: int) -> dict:
        c_mean, c_p99, c_max = _stats(cyc)
        p_mean, p_p99, _ = _stats(cpu)
        wall, proc = time.perf_counter(), time.process_time()
        last_wall, last_proc = self._last_clock
        self._last_clock = (wall, proc)
        u_mean, u_p99, _ = _stats(upd)
        s_mean, s_p99, s_max = _stats(solve)
        return {
            "t_sim_s": round(t, 9), "wall_s": time.perf_counter() - wall0,
            "rss_mb": rss_bytes() / 2**20, "python_blocks": sys.getallocatedblocks(),
            "cycles": int(cyc.size), "cycle_mean_us": c_mean * 1e6, "cycle_p99_us": c_p99 * 1e6,
            "cycle_max_us": c_max * 1e6, "cycle_cpu_mean_us": p_mean * 1e6, "cycle_cpu_p99_us": p_p99 * 1e6,
            "update_mean_us": u_mean * 1e6, "update_p99_us": u_p99 * 1e6,
            "checks": int(solve.size), "solve_mean_us": s_mean * 1e6, "solve_p99_us": s_p99 * 1e6,
            "solve_max_us": s_max * 1e6, "tasks_completed": tasks_done, "stops": stops, "saturated_cycles": sat,
            "violations": sum(self.violations.values()),
            # Share of the window's wall time this process ran, and the machine's load: a
            # p99 far above the CPU-time p99 means the process was preempted, not slow.
            "cpu_share": (proc - last_proc) / (wall - last_wall) if wall > last_wall else math.nan,
            "load_avg_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan,
        }

    def _summary(self, samples, tasks, hist, solve_hist, hours, n_total, wall, sat_cycles,
                 flagged, min_clear, stops_total) -> dict:
        setup_times = [tk["setup_seconds"] for tk in tasks]
        t = np.array([s["t_sim_s"] for s in samples])
        rss = np.array([s["rss_mb"] for s in samples])
        blocks = np.array([s["python_blocks"] for s in samples], dtype=float)
        # Warm-up: the first window (compiled kernels, caches, first allocations) is left out.
        keep = slice(1, None) if len(samples) >= 3 else slice(None)

        def slope_per_hour(y: np.ndarray, part=keep) -> float:
            tt, yy = t[part], y[part]
            if tt.size < 2 or np.ptp(tt) == 0:
                return math.nan
            return float(np.polyfit(tt / 3600.0, yy, 1)[0])

        second_half = t > t[-1] / 2 if t.size else slice(None)

        def load_correlation(key: str) -> float:
            x = np.array([s["load_avg_1min"] for s in samples], dtype=float)
            y = np.array([s[key] for s in samples], dtype=float)
            ok = np.isfinite(x) & np.isfinite(y)
            if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
                return math.nan
            return float(np.corrcoef(x[ok], y[ok])[0, 1])

        def quarters(key: str) -> dict:
            return drift_between_quarters(t, np.array([s[key] for s in samples], dtype=float))

        cycle_mean = float(np.average([s["cycle_mean_us"] for s in samples], weights=[s["cycles"] for s in samples]))
        checks = sum(s["checks"] for s in samples)
        solve_mean = float(np.nansum([s["solve_mean_us"] * s["checks"] for s in samples]) / checks) if checks \
            else math.nan
        verified = sum(tk["verified_stops"] for tk in tasks)
        inv = dict(self.violations)
        done = [tk for tk in tasks if tk["completed"]]
        return {
            "approach": self.approach, "constraints": self.constraints.name, "solver": self.solver.name,
            "seed": self.seed, "start_at_rest": self.start_at_rest, "verified_mode": self.settings.verified_stops,
            "monitors": self.settings.tracking_limit is not None,
            "hours_simulated": n_total * self.dt / 3600.0, "cycles": int(n_total),
            "period_s": self.dt, "wall_seconds": wall, "real_time_factor": n_total * self.dt / wall,
            "sample_every_s": self.sample_cycles * self.dt, "samples": len(samples),
            "tasks_started": len(tasks), "tasks_completed": len(done),
            "task_duration_mean_s": float(np.mean([tk["duration"] for tk in done])) if done else math.nan,
            "task_duration_max_s": float(np.max([tk["duration"] for tk in done])) if done else math.nan,
            "stops": int(stops_total), "verified_stops": int(verified),
            "worst_torque_ratio": float(max((tk["worst_torque_ratio"] for tk in tasks), default=0.0)),
            "infeasible_checks": int(flagged), "saturated_cycles": int(sat_cycles),
            "min_clearance_moving_m": float(min_clear),
            "memory": {
                "rss_first_mb": float(rss[0]), "rss_last_mb": float(rss[-1]), "rss_max_mb": float(rss.max()),
                "rss_after_warmup_mb": float(rss[keep][0]),
                "rss_growth_mb_per_hour": slope_per_hour(rss),
                "rss_growth_mb_per_hour_second_half": slope_per_hour(rss, second_half),
                "python_blocks_first": int(blocks[0]), "python_blocks_last": int(blocks[-1]),
                "python_blocks_growth_per_hour": slope_per_hour(blocks),
                "python_blocks_growth_per_hour_second_half": slope_per_hour(blocks, second_half),
                "warmup_excluded_s": float(t[0]) if keep.start else 0.0,
            },
            "cycle_time_us": {
                "mean": cycle_mean, "p99": _hist_percentile(hist, 99) * 1e6,
                "p999": _hist_percentile(hist, 99.9) * 1e6,
                "max": float(max(s["cycle_max_us"] for s in samples)),
                "mean_drift": quarters("cycle_mean_us"), "p99_drift": quarters("cycle_p99_us"),
                "cpu_mean": float(np.average([s["cycle_cpu_mean_us"] for s in samples],
                                             weights=[s["cycles"] for s in samples])),
                "cpu_p99_median_window": float(np.median([s["cycle_cpu_p99_us"] for s in samples])),
                "cpu_mean_drift": quarters("cycle_cpu_mean_us"),
            },
            "machine": {
                "cpu_share_mean": float(np.nanmean([s["cpu_share"] for s in samples])),
                "load_avg_1min_mean": float(np.nanmean([s["load_avg_1min"] for s in samples])),
                "load_avg_1min_max": float(np.nanmax([s["load_avg_1min"] for s in samples])),
                "cpus": os.cpu_count(),
                # Processor time the hypervisor took from the machine's processors during the run
                # (all together), and its share of their time.
                "steal_seconds": self._stolen,
                "steal_share": self._stolen / (wall * (os.cpu_count() or 1)),
                # Correlation over the windows of the machine's load with the cycle time: a drift
                # that follows the load is the machine's, not the soak's.
                "load_vs_cycle_mean_correlation": load_correlation("cycle_mean_us"),
                "load_vs_cycle_cpu_mean_correlation": load_correlation("cycle_cpu_mean_us"),
            },
            "solve_time_us": {
                "mean": solve_mean, "p99": _hist_percentile(solve_hist, 99) * 1e6,
                "max": float(np.nanmax([s["solve_max_us"] for s in samples])) if checks else math.nan,
                "mean_drift": quarters("solve_mean_us"), "p99_drift": quarters("solve_p99_us"),
            },
            "task_setup_ms": {"mean": float(np.mean(setup_times)) * 1e3, "max": float(np.max(setup_times)) * 1e3},
            "verify_seconds_total": float(sum(tk["verify_seconds"] for tk in tasks)),
            "invariants": {**inv, "ok": not any(inv.values())},
            "first_violations": self.violation_log,
        }


# --- output ----------------------------------------------------------------------------
def _json_clean(obj):
    if isinstance(obj, dict):
        return {k: _json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_clean(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _write_csv(rows: list[dict], path: Path) -> None:
    with path.open("w", newline="") as f:
        if not rows:
            return
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def plot_soak(samples: list[dict], summary: dict, path: str | Path) -> Path:
    """Memory and per-cycle time against simulated time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array([s["t_sim_s"] for s in samples]) / 60.0
    fig, axes = plt.subplots(3, 1, figsize=(8.0, 8.0), sharex=True, constrained_layout=True)
    ax = axes[0]
    ax.plot(t, [s["rss_mb"] for s in samples], color="C0")
    ax.set_ylabel("resident memory [MB]")
    ax2 = ax.twinx()
    ax2.plot(t, np.array([s["python_blocks"] for s in samples]) / 1e3, color="C1", lw=0.8)
    ax2.set_ylabel("Python heap [k blocks]", color="C1")
    m = summary["memory"]
    ax.set_title(f"soak, approach {summary['approach']} ({summary['constraints']} limits), seed {summary['seed']}: "
                 f"RSS {m['rss_growth_mb_per_hour']:+.2f} MB/h after warm-up,\n"
                 f"{m['rss_growth_mb_per_hour_second_half']:+.2f} MB/h over the second half", fontsize=9)
    ax = axes[1]
    ax.plot(t, [s["cycle_mean_us"] for s in samples], label="mean")
    ax.plot(t, [s["cycle_p99_us"] for s in samples], label="p99")
    ax.plot(t, [s["update_p99_us"] for s in samples], label="supervisor update p99", lw=0.8)
    ax.plot(t, [s["cycle_cpu_p99_us"] for s in samples], label="p99 of CPU time", lw=0.8, ls="--")
    ax.set_ylabel("control cycle [us]")
    ax.set_yscale("log")
    d = summary["cycle_time_us"]["mean_drift"]["drift_percent"]
    ax.set_title(f"wall time per 1 ms cycle (window {summary['sample_every_s']:g} s); mean drift "
                 f"first to last quarter {d:+.1f} %", fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    ax = axes[2]
    ax.plot(t, [s["solve_mean_us"] for s in samples], label="mean")
    ax.plot(t, [s["solve_p99_us"] for s in samples], label="p99")
    ax.set_ylabel("stop-time solve [us]")
    ax.set_xlabel("simulated time [min]")
    ax.legend(fontsize=8, loc="upper right")
    for a in axes:
        a.grid(alpha=0.3)
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_soak(result: SoakResult, out: str | Path) -> dict[str, Path]:
    """Write samples.csv, tasks.csv, summary.json and soak.png into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"samples": out / "samples.csv", "tasks": out / "tasks.csv", "summary": out / "summary.json"}
    _write_csv(result.samples, paths["samples"])
    _write_csv(result.tasks, paths["tasks"])
    paths["summary"].write_text(json.dumps(_json_clean(result.summary), indent=2) + "\n")
    paths["figure"] = plot_soak(result.samples, result.summary, out / "soak.png")
    result.paths = paths
    return paths


def run_soak(cfg: Config | None = None, *, hours: float = 1.0, seed: int = 0, approach: str = "path_consistent",
             constraints: str = "paper", solver: str | None = None, sample_every: float = 10.0,
             out: str | Path | None = None, progress: bool = False, start_at_rest: bool = False,
             supervisor: str = "study", pace: bool = False, gc_mode: str = "freeze",
             floor_us: float | None = None, phases: bool = False) -> SoakResult:
    """Run a soak and, with ``out``, write its files.

    ``supervisor="library"`` runs the library's safe supervisor (monitors, fallback chain,
    verified stops, every task starting at rest) instead of the configuration's. ``pace`` runs
    one cycle per period of the wall clock, with the stops planned ahead by a worker process
    as in a control loop (else as fast as it goes, the plans made in the cycle that asks).
    ``gc_mode``, ``floor_us`` and ``phases`` are :class:`Soak`'s.
    """
    if supervisor not in ("study", "library"):
        raise ValueError(f"supervisor must be 'study' or 'library', got {supervisor!r}")
    if supervisor == "library":
        from safestop.factory import library_supervisor

        cfg = library_supervisor(cfg or default_config())
        start_at_rest = True
    soak = Soak(cfg, approach=approach, seed=seed, constraints=constraints, solver=solver,
                sample_every=sample_every, start_at_rest=start_at_rest, pace=pace, gc_mode=gc_mode,
                floor_us=floor_us, phases=phases)
    res = soak.run(hours, progress=progress)
    if out is not None:
        write_soak(res, out)
    return res
