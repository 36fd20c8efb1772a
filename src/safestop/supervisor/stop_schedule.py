"""Stops planned ahead of time, so that :meth:`Supervisor.update` never waits for one.

The motion under a timing law is known in advance: the nominal law and the resume law are
fixed functions of time from their start. So the stop of a check does not depend on the person
(only its safety zone's test does) and can be planned, verified and replaced by a fallback
*before* the check that needs it. A :class:`StopSchedule` holds, for one law, the stops that
brake at the instants

    u_j = t_r + j * spacing,   j = 0, 1, 2, ...

of the law's own time u (the law starting at u = 0). The check of the cycle at law time u uses
the stop of the smallest u_j >= u + t_r: braking begins at most ``spacing`` later than the
paper's t* = t + t_r, and the check's safety zone and S_h count that extra reaction time. The
worker (:mod:`safestop.supervisor.workers`) plans the stops in index order, a horizon ahead of
the present. docs/method.md ("Stops planned ahead") gives the argument that a stop of the
schedule is safe to execute from the present state, and what the supervisor executes when the
stop it needs is not ready.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from safestop.stops.base import ShiftedStop, Stop
from safestop.stops.time_optimal import TimeOptimalStopProblem
from safestop.supervisor.causes import StopCause, StopReason
from safestop.supervisor.planning import PlannedStop, StopPlanning
from safestop.timing.laws import TimingLaw


def law_start(law: TimingLaw) -> float:
    """The absolute time at which ``law`` starts (the field that :meth:`TimingLaw.shifted` moves)."""
    return float(getattr(law, law._time_field))


@dataclass(frozen=True)
class PlanJob:
    """A request to the worker: the stop of index ``index`` of the law ``law`` (started at 0).

    ``generation`` tells the worker which schedule the job belongs to: a new law cancels the
    older generations' jobs.
    """

    generation: int
    index: int
    law: TimingLaw
    brake_time: float


@dataclass(frozen=True)
class ScheduledStop:
    """One stop of a schedule.

    Attributes
    ----------
    generation, index
        Its schedule and its place in it.
    brake_time
        u_j: when it starts braking, in the law's own time [s].
    gamma, gamma_dot, gamma_ddot
        The path state there.
    plan
        The stop, planned with its start at ``brake_time`` (the law starting at 0), and how
        (its ``problem`` left out: the stop and the figures are what a check needs).
    stopping_distance
        S_s of each robot SSL [m], (n_ssl,).
    seconds
        How long planning it took (wall time) [s].
    error
        Why it could not be planned (false for none): the worker's exception.
    kept_braking
        The stop is the time-optimal braking kept after a braking fallback (not the approach's).
    counters
        The worker's planning counters after this stop (:class:`StopPlanning`'s).
    """

    generation: int
    index: int
    brake_time: float
    gamma: float
    gamma_dot: float
    gamma_ddot: float
    plan: PlannedStop | None
    stopping_distance: np.ndarray | None
    seconds: float
    error: StopReason
    kept_braking: bool = False
    counters: dict | None = None

    def stop(self, start: float) -> Stop:
        """The stop in absolute time, for the law that started at ``start``."""
        return ShiftedStop(self.plan.stop, start) if start != 0.0 else self.plan.stop


class AheadPlanner:
    """Plans the stops of the schedules, in index order within each generation (the worker's side).

    It keeps, per generation, what successive checks of one law carry from one to the next:
    the solver's previous t_s (its warm start) and whether a braking fallback is kept.

    Parameters
    ----------
    planning
        The worker's own :class:`StopPlanning` (its own planner and compiled chain: the
        worker runs beside the supervisor's cycle and shares no scratch memory with it).
    t_max
        The solver's upper bound, the first t_s,prev of a generation.
    """

    def __init__(self, planning: StopPlanning, t_max: float) -> None:
        self.planning = planning
        self._t_max = t_max
        self._generation = -1
        self._t_prev = t_max
        self._keep = False

    def plan(self, job: PlanJob) -> ScheduledStop:
        """The stop of ``job`` (never raises: an error is recorded in the result)."""
        import time

        t0 = time.perf_counter()
        if job.generation != self._generation:
            self._generation, self._t_prev, self._keep = job.generation, self._t_max, False
        g, gd, gdd = job.law.state(job.brake_time)
        if g >= 1.0:
            # The robot reaches the end of its path before braking: it will be at rest there.
            g, gd, gdd = 1.0, 0.0, 0.0
        try:
            p = self.planning.plan(job.brake_time, g, gd, gdd, self._t_prev, self._t_prev, keep_braking=self._keep)
            s_s = np.asarray(p.stop.stopping_distance(), dtype=float)
        except Exception as exc:  # noqa: BLE001 - a planning failure is a fail-safe stop, not a crash
            return ScheduledStop(job.generation, job.index, job.brake_time, g, gd, gdd, None, None,
                                 time.perf_counter() - t0,
                                 StopReason(StopCause.INTERNAL_ERROR, f"planning: {type(exc).__name__}: {exc}"),
                                 counters=self.counters())
        if not p.fault:
            self._t_prev = p.t_solver
        self._keep = p.keep_braking
        kept = isinstance(p.problem, TimeOptimalStopProblem) and not self.planning.planner.name.startswith(
            "time_optimal")
        return ScheduledStop(job.generation, job.index, job.brake_time, g, gd, gdd, replace(p, problem=None), s_s,
                             time.perf_counter() - t0, StopReason(), kept, self.counters())

    def counters(self) -> dict:
        """The planning's counters (copied: they travel with a result)."""
        pl = self.planning
        return {"n_flagged": pl.n_flagged, "n_fallbacks": pl.n_fallbacks, "n_solver_faults": pl.n_solver_faults,
                "fallback_counts": dict(pl.fallback_counts), "n_dense_checks": pl.n_dense_checks,
                "verify_seconds": pl.verify_seconds}


class StopSchedule:
    """The stops of one timing law (one generation), planned ahead in the law's own time.

    Parameters
    ----------
    generation
        Its number (increasing: a new law, a new generation).
    law
        The timing law, started at time 0 (the law that runs is this one shifted to its start).
    reaction_time
        t_r [s].
    spacing
        Time between successive braking instants [s].
    """

    def __init__(self, generation: int, law: TimingLaw, reaction_time: float, spacing: float) -> None:
        self.generation = generation
        self.law = law
        self.reaction_time = reaction_time
        self.spacing = spacing
        self.entries: dict[int, ScheduledStop] = {}
        #: The next index to request from the worker.
        self.next_request = 0

    def brake_time(self, index: int) -> float:
        """u_j = t_r + j spacing."""
        return self.reaction_time + index * self.spacing

    def index_for(self, u: float, eps: float = 1e-9) -> int:
        """The stop a check at law time ``u`` uses: the smallest j with u_j >= u + t_r."""
        return max(int(math.ceil((u - eps) / self.spacing)), 0)

    def matches(self, law: TimingLaw) -> bool:
        """Whether ``law`` is this schedule's law, shifted to some start."""
        return law.shifted(-law_start(law)) == self.law

    def jobs_through(self, last: int) -> list[PlanJob]:
        """The jobs of the indices not yet requested, up to ``last``; they count as requested."""
        jobs = [PlanJob(self.generation, j, self.law, self.brake_time(j)) for j in range(self.next_request, last + 1)]
        self.next_request = max(self.next_request, last + 1)
        return jobs

    def add(self, entry: ScheduledStop) -> None:
        if entry.generation == self.generation:
            self.entries[entry.index] = entry

    def ready_through(self, last: int) -> bool:
        """Whether the stops of indices 0..``last`` are all planned."""
        return all(j in self.entries for j in range(last + 1))

    def latest_executable(self, below: int, u: float, eps: float = 1e-9) -> ScheduledStop | None:
        """The planned stop of the largest index below ``below`` that has not started braking
        at law time ``u`` (None if there is none)."""
        for j in range(below - 1, -1, -1):
            e = self.entries.get(j)
            if e is not None and e.plan is not None and e.brake_time >= u - eps:
                return e
            if self.brake_time(j) < u - eps:
                return None
        return None

    def forget_before(self, index: int) -> None:
        """Drop the stops whose braking instants the checks have passed."""
        for j in [j for j in self.entries if j < index - 1]:
            del self.entries[j]


__all__ = ["AheadPlanner", "PlanJob", "ScheduledStop", "StopSchedule", "law_start"]


#: At most this many jobs are handed to the worker per cycle (each is pickled and written).
JOBS_PER_CYCLE = 2
#: The planned stops of a retired schedule freed per cycle (:meth:`AheadStops.refill`): a whole
#: schedule freed at once (its read stops, their arrays) cost the cycle that let it go 40 us.
RECLAIM_PER_CYCLE = 4


class AheadStops:
    """The supervisor's side of planning ahead: the schedule of the law that runs (or, at rest,
    of the resume law that would run) and the worker that fills it.

    Parameters
    ----------
    worker
        Plans the jobs (:mod:`safestop.supervisor.workers`).
    planner
        What the worker runs for each job.
    reaction_time, spacing
        t_r and the spacing of the braking instants [s].
    ahead
        How many stops beyond the present one are requested (the horizon over the spacing).
    """

    def __init__(self, worker, planner: AheadPlanner, reaction_time: float, spacing: float, ahead: int) -> None:
        self.worker = worker
        self.planner = planner
        pl = planner.planning
        # What the planned stops refer to, which a worker in another process does not send back.
        worker.bind(planner.plan, shared=(pl.pd, pl.pd.path, pl.pd.robot, pl.chain, pl.planner, pl.planner.constraints,
                                          pl.solver))
        #: The worker's planning counters, as of its last result.
        self.counters = planner.counters()
        self.reaction_time = reaction_time
        self.spacing = spacing
        self.ahead = ahead
        self.schedule: StopSchedule | None = None
        self._generation = 0
        #: Checks whose stop was not planned in time.
        self.n_late = 0
        self._per_cycle = getattr(worker, "jobs_per_cycle", JOBS_PER_CYCLE)
        self._forgot: StopSchedule | None = None  # the schedule and index of the last forget_before
        self._forgot_index = -1
        #: Schedules let go (a new law, a commit), whose stops later cycles free a few at a time.
        self._retired: list[StopSchedule] = []

    def use(self, law: TimingLaw) -> StopSchedule:
        """The schedule of ``law`` (started at 0): the present one, or a new generation."""
        sch = self.schedule
        if sch is None or sch.law != law:
            self._generation += 1
            self.worker.cancel_before(self._generation)
            if sch is not None:
                self._retired.append(sch)
            sch = self.schedule = StopSchedule(self._generation, law, self.reaction_time, self.spacing)
        return sch

    def drop(self) -> None:
        """Forget the schedule (the robot commits to a stop: its law ends)."""
        if self.schedule is not None:
            self._generation += 1
            self.worker.cancel_before(self._generation)
            self._retired.append(self.schedule)
            self.schedule = None

    def _reclaim(self) -> None:
        """Free up to :data:`RECLAIM_PER_CYCLE` stops of the oldest retired schedule (no cycle
        refers to them: a retired schedule is only compared by identity)."""
        entries = self._retired[0].entries
        for _ in range(RECLAIM_PER_CYCLE):
            if not entries:
                del self._retired[0]
                return
            entries.popitem()

    def refill(self, index: int) -> None:
        """Request the stops up to ``index`` + ahead (at most the worker's ``jobs_per_cycle``,
        default :data:`JOBS_PER_CYCLE`, more per call: handing jobs over to another thread or
        process costs the cycle), and take in what the worker finished."""
        sch = self.schedule
        nr, last = sch.next_request, index + self.ahead
        if nr <= last:  # (else there is no job to hand over)
            self.worker.submit(sch.jobs_through(min(last, max(nr, index) + self._per_cycle - 1)))
        done = self.worker.poll()
        for entry in done:
            sch.add(entry)
            if entry.counters is not None:
                self.counters = entry.counters
        # Nothing to forget when neither the index nor the entries changed since the last call.
        if done or self._forgot is not sch or self._forgot_index != index:
            sch.forget_before(index)
            self._forgot, self._forgot_index = sch, index
        if self._retired:
            self._reclaim()

    def prime(self, law: TimingLaw) -> None:
        """Plan the first stops of ``law`` now, in the caller's thread, and start the worker
        (at set-up: nothing of this happens in a cycle)."""
        sch = self.use(law)
        for entry in self.worker.plan_now(sch.jobs_through(self.ahead)):
            sch.add(entry)
            self.counters = entry.counters
        self.worker.start()

    def close(self, wait: bool = True) -> None:
        """Close the worker (``wait``: :meth:`PlanningWorker.close`'s)."""
        self.worker.close(wait)


__all__ += ["AheadStops"]
