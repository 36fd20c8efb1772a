"""Who plans the stops of a :class:`~safestop.supervisor.stop_schedule.StopSchedule`.

:meth:`Supervisor.update` hands jobs over and picks results up without waiting, once per
cycle:

- :class:`ProcessWorker` plans in a child process forked from the supervisor's (the default
  of the library's supervisor in a control loop, where ``fork`` exists): ``update`` returns in
  bounded time whatever the planning costs, the planning takes neither the cycle's GIL nor its
  core, and when a stop is not ready by the cycle that needs it, the supervisor executes the
  last stop known to be safe (docs/method.md, "Stops planned ahead").
- :class:`ThreadWorker` plans in a background thread of the same process: bounded as well, but
  the planning's Python parts hold the GIL that ``update`` needs (docs/performance.md compares).
- :class:`InlineWorker` plans at once, inside the ``update`` that hands the job over, and
  releases the result a fixed number of cycles later: a simulation with it gives the same
  numbers on every run and every machine (and its updates are not bounded in time).
"""

from __future__ import annotations

import collections
import io
import multiprocessing
import os
import pickle
import queue
import select
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

from safestop.supervisor.causes import StopCause
from safestop.supervisor.memory import own_pages
from safestop.supervisor.stop_schedule import PlanJob, ScheduledStop

PlanFunction = Callable[[PlanJob], ScheduledStop]


class PlanningWorker(ABC):
    """Plans jobs and hands the results back; :meth:`submit` and :meth:`poll` never wait."""

    def bind(self, plan: PlanFunction, shared: tuple = ()) -> None:
        """Set the function that plans a job (the supervisor's :class:`AheadPlanner`), and the
        objects its results refer to (the path tables, the robot, ...), which a worker in
        another process does not copy back."""
        self._plan = plan
        self._shared = tuple(shared)

    @abstractmethod
    def submit(self, jobs: list[PlanJob]) -> None:
        """Queue ``jobs``, in order."""

    @abstractmethod
    def poll(self) -> list[ScheduledStop]:
        """The results finished since the last poll (called once per cycle)."""

    @abstractmethod
    def cancel_before(self, generation: int) -> None:
        """Drop the queued jobs of generations older than ``generation``."""

    def start(self) -> None:  # noqa: B027 - most workers have nothing to start
        """Get ready to plan (at set-up: a worker that needs a process or a thread starts it
        here, not in the first cycle)."""

    def close(self) -> None:  # noqa: B027 - most workers have nothing to stop
        """Stop planning (the worker can be dropped afterwards)."""

    def plan_now(self, jobs: list[PlanJob]) -> list[ScheduledStop]:
        """Plan ``jobs`` in the caller's thread (at set-up, before the first cycle)."""
        return [self._plan(job) for job in jobs]


class InlineWorker(PlanningWorker):
    """Plans each job when it is submitted and releases it ``latency`` polls later.

    Parameters
    ----------
    latency
        Cycles between the hand-over and the result (0: ready at the next poll, which is in
        the same ``update``).
    """

    #: Jobs cost nothing to hand over: all of them at once.
    jobs_per_cycle = 10**9

    def __init__(self, latency: int = 0) -> None:
        if int(latency) != latency or latency < 0:
            raise ValueError(f"InlineWorker latency must be a whole number of cycles >= 0, got {latency!r}")
        self.latency = int(latency)
        self._polls = 0
        self._pending: collections.deque[tuple[int, ScheduledStop]] = collections.deque()

    def submit(self, jobs):
        for job in jobs:
            self._pending.append((self._polls + self.latency, self._plan(job)))

    def poll(self):
        out = []
        while self._pending and self._pending[0][0] <= self._polls:
            out.append(self._pending.popleft()[1])
        self._polls += 1
        return out

    def cancel_before(self, generation):
        self._pending = collections.deque(x for x in self._pending if x[1].generation >= generation)


class ThreadWorker(PlanningWorker):
    """Plans in a daemon thread, one job after the other.

    The robot's compiled kernels release the GIL, so most of the planning runs beside the
    cycle; its Python parts take the GIL in short slices (docs/integration.md measures what
    that costs the cycle, and how ``sys.setswitchinterval`` bounds it).
    """

    def __init__(self) -> None:
        self._jobs: queue.SimpleQueue[PlanJob | None] = queue.SimpleQueue()
        self._done: collections.deque[ScheduledStop] = collections.deque()
        self._oldest = 0
        self._thread: threading.Thread | None = None
        self._closed = False

    def _run(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            if job.generation < self._oldest:
                continue
            result = self._plan(job)
            if result.generation >= self._oldest:
                self._done.append(result)

    def start(self):
        if self._thread is None and not self._closed:
            self._thread = threading.Thread(target=self._run, name="safestop-stop-planning", daemon=True)
            self._thread.start()

    def submit(self, jobs):
        if self._closed:
            return
        self.start()
        for job in jobs:
            self._jobs.put(job)

    def poll(self):
        out = []
        while self._done:
            out.append(self._done.popleft())
        return out

    def cancel_before(self, generation):
        self._oldest = max(self._oldest, generation)

    def close(self):
        self._closed = True
        if self._thread is not None:
            self._jobs.put(None)
            self._thread.join(timeout=5.0)


#: How many results :meth:`ProcessWorker.poll` takes in per cycle.
RESULTS_PER_CYCLE = 1
#: How often an idle planning process looks for jobs [s] (a job waits at most this long).
IDLE_POLL = 0.0005
#: How much lower the planning process's priority is than the control loop's (``nice``).
CHILD_NICENESS = 10


def _shared_table(shared: tuple) -> tuple:
    """The objects a result refers to instead of carrying: those the supervisor names
    (``bind``'s ``shared``) and the stop causes (an enum member unpickles by a call)."""
    return (*shared, *StopCause)


#: The dtypes of the arrays in results, sent as their index (a dtype costs more to unpickle than
#: its array; looked up by equality: an array made by compiled code has its own equal instance).
_DTYPES = (np.dtype(np.float64), np.dtype(np.int64), np.dtype(np.bool_))
_DTYPE_INDEX = {d: k for k, d in enumerate(_DTYPES)}


def _array(data: bytes, dtype: np.dtype | int, shape: tuple) -> np.ndarray:
    """An array from its bytes (writable: its own buffer); ``dtype`` may be an index of :data:`_DTYPES`."""
    a = np.frombuffer(bytearray(data), _DTYPES[dtype] if type(dtype) is int else dtype)
    return a if len(shape) == 1 else a.reshape(shape)


class _SharedPickler(pickle.Pickler):
    """Pickles a result with the objects both processes hold (by their index) left out, and
    arrays as their bytes (NumPy's own reduction costs some 5 us per array to unpickle)."""

    def __init__(self, file, ids: dict[int, int]) -> None:
        super().__init__(file, protocol=pickle.HIGHEST_PROTOCOL)
        self._ids = ids

    def persistent_id(self, obj):
        return self._ids.get(id(obj))

    def reducer_override(self, obj):
        if type(obj) is np.ndarray and not obj.dtype.hasobject:
            k = _DTYPE_INDEX.get(obj.dtype)
            return _array, (obj.tobytes(), obj.dtype if k is None else k, obj.shape)
        return NotImplemented


class _SharedUnpickler(pickle.Unpickler):
    def __init__(self, file, shared: tuple) -> None:
        super().__init__(file)
        self._shared_objects = shared

    def persistent_load(self, pid):
        return self._shared_objects[pid]


def _take(waiting: collections.deque, msg) -> None:
    """A message of the parent: a batch of jobs (a list), a cancellation (an int) or None."""
    if isinstance(msg, list):
        waiting.extend(msg)
    else:
        waiting.append(msg)


def _plan_in_child(plan: PlanFunction, jobs, results, ids: dict[int, int], sent) -> None:
    """The child's loop: take the jobs in order, skip cancelled generations, send the results
    and count them in ``sent`` (shared memory: the parent reads it instead of polling the pipe)."""
    try:
        # Below the control loop: where both want one core, the cycle goes first (a stop that is
        # late is a fail-safe stop; a late cycle is a missed deadline).
        os.nice(CHILD_NICENESS)
    except OSError:
        pass
    waiting: collections.deque = collections.deque()
    oldest = 0
    while True:
        try:
            if not waiting:
                # Idle: look for jobs every IDLE_POLL seconds instead of blocking in a read, so
                # that the parent's write has nobody to wake (waking a process on another core
                # costs the writing cycle 40-70 us on these VMs; a write to a pipe nobody waits
                # on, a few).
                while not jobs.poll():
                    time.sleep(IDLE_POLL)
                _take(waiting, jobs.recv())
            while jobs.poll():
                _take(waiting, jobs.recv())
        except (EOFError, OSError):
            return
        msg = waiting.popleft()
        if msg is None:
            return
        if isinstance(msg, int):
            oldest = max(oldest, msg)
            continue
        # Cancellations queued behind this job apply to it too.
        oldest = max([oldest] + [m for m in waiting if isinstance(m, int)])
        if msg.generation < oldest:
            continue
        buf = io.BytesIO()
        _SharedPickler(buf, ids).dump(plan(msg))
        try:
            results.send_bytes(buf.getvalue())
        except (BrokenPipeError, OSError):
            return
        # After the write has returned: a parent that sees the count finds the bytes in the pipe.
        sent.value += 1


class ProcessWorker(PlanningWorker):
    """Plans in a child process forked, at the supervisor's set-up, from its process.

    The child starts with a copy of everything the supervisor has built (the path tables, the
    planner, the compiled kernels), so a job is a few numbers and a result comes back as its
    stop's own data: the objects both processes hold are referred to, not copied
    (:meth:`bind`'s ``shared``). Jobs and results go through pipes; :meth:`poll` reads only
    what is there. After the fork the control process copies the pages it shares with the
    child at once (:func:`safestop.supervisor.memory.own_pages`): no cycle then pays a
    copy-on-write fault, at the price of about 180 MB more resident memory.
    """

    def __init__(self) -> None:
        self._proc = None
        #: Bytes of this process's memory copied after the fork (0: not supported here).
        self.owned_bytes = 0
        self._jobs_w = self._results_r = None
        self._oldest = 0
        self._closed = False

    def start(self) -> None:
        if self._proc is None and not self._closed:
            self._start()

    def _start(self) -> None:
        ctx = multiprocessing.get_context("fork")
        jobs_r, self._jobs_w = ctx.Pipe(duplex=False)
        self._results_r, results_w = ctx.Pipe(duplex=False)
        table = _shared_table(self._shared)
        ids = {id(obj): k for k, obj in enumerate(table)}
        self._table = table
        # Results sent (written by the child only) and taken in (by this process only).
        self._sent = ctx.RawValue("Q", 0)
        self._taken = 0
        self._proc = ctx.Process(target=_plan_in_child, args=(self._plan, jobs_r, results_w, ids, self._sent),
                                 name="safestop-stop-planning", daemon=True)
        self._proc.start()
        jobs_r.close()
        results_w.close()
        # Copy the pages shared with the child now, not in the cycles that first write them.
        self.owned_bytes = own_pages()
        # One poll object for the whole run (Connection.poll builds a selector at every call).
        self._ready = select.poll()
        self._ready.register(self._results_r.fileno(), select.POLLIN)

    def submit(self, jobs):
        if self._closed or not jobs:
            return
        if self._proc is None:
            self._start()
        # One write for the cycle's jobs (pickled here: Connection.send's pickler costs more).
        self._jobs_w.send_bytes(pickle.dumps(list(jobs), pickle.HIGHEST_PROTOCOL))

    def poll(self):
        r = self._results_r
        # Most cycles find nothing new: the shared count says so without a system call.
        if r is None or self._sent.value == self._taken:
            return []
        out = []
        # At most RESULTS_PER_CYCLE results per cycle (each is read and unpickled in the cycle),
        # and the worker makes about one per plan_spacing periods.
        while len(out) < RESULTS_PER_CYCLE and self._ready.poll(0):
            try:
                data = r.recv_bytes()
            except (EOFError, OSError):  # the child is gone: nothing more will come
                self._results_r = None
                break
            self._taken += 1
            entry = _SharedUnpickler(io.BytesIO(data), self._table).load()
            if entry.generation >= self._oldest:
                out.append(entry)
        return out

    def cancel_before(self, generation):
        self._oldest = max(self._oldest, generation)
        if self._proc is not None and not self._closed:
            self._jobs_w.send_bytes(pickle.dumps(int(generation), pickle.HIGHEST_PROTOCOL))

    @property
    def alive(self) -> bool:
        """Whether the child process runs."""
        return self._proc is not None and self._proc.is_alive()

    def close(self):
        if self._closed:
            return
        self._closed = True
        if self._proc is not None:
            try:
                self._jobs_w.send(None)
            except (BrokenPipeError, OSError):
                pass
            self._proc.join(timeout=2.0)
            if self._proc.is_alive():
                self._proc.terminate()
            self._jobs_w.close()
            if self._results_r is not None:
                self._results_r.close()


#: Worker names, for settings and the command line.
WORKERS = ("process", "thread", "inline")


def make_worker(worker: str | PlanningWorker) -> PlanningWorker:
    """A worker from its name (``"process"``, ``"thread"``, ``"inline"``) or the worker itself.

    ``"process"`` needs the ``fork`` start method (Linux, macOS); elsewhere it is a thread.
    """
    if isinstance(worker, PlanningWorker):
        return worker
    if worker == "process":
        return ProcessWorker() if "fork" in multiprocessing.get_all_start_methods() else ThreadWorker()
    if worker == "thread":
        return ThreadWorker()
    if worker == "inline":
        return InlineWorker()
    raise ValueError(f"planning worker must be one of {WORKERS} or a PlanningWorker, got {worker!r}")


__all__ = ["WORKERS", "InlineWorker", "PlanningWorker", "ProcessWorker", "ThreadWorker", "make_worker"]
