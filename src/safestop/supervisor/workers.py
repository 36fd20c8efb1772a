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
import math
import mmap
import multiprocessing
import os
import pickle
import platform
import queue
import select
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable

from safestop.supervisor import wire
from safestop.supervisor.causes import StopCause, StopReason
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

    def close(self, wait: bool = True) -> None:  # noqa: B027 - most workers have nothing to stop
        """Stop planning (the worker can be dropped afterwards). With ``wait`` False, ask the
        worker to end and return at once: what a supervisor's finalizer does, which a garbage
        collection may run inside another supervisor's cycle."""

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

    def close(self, wait=True):
        self._closed = True
        if self._thread is not None:
            self._jobs.put(None)
            if wait:
                self._thread.join(timeout=5.0)


#: How many results :meth:`ProcessWorker.poll` takes in per cycle.
RESULTS_PER_CYCLE = 1
#: How often an idle planning process looks for jobs [s] (a job waits at most this long).
IDLE_POLL = 0.0005
#: How much lower the planning process's priority is than the control loop's (``nice``).
CHILD_NICENESS = 10


def _take(waiting: collections.deque, msg, laws: dict) -> None:
    """A message of the parent: a batch of jobs (a list of (generation, index, brake time,
    law or None) tuples: a generation's law comes with its first job only, and ``laws`` keeps
    the latest), a cancellation (an int) or None."""
    if isinstance(msg, list):
        for generation, index, brake_time, law in msg:
            if law is not None:
                laws.clear()
                laws[generation] = law
            waiting.append(PlanJob(generation, index, laws[generation], brake_time))
    else:
        waiting.append(msg)


class _Ring:
    """A queue of byte messages from one process to one other, in shared memory: putting and
    getting make no system call (each costs a cycle 15-70 us on these VMs).

    Single producer, single consumer. The head (written by the producer only) and the tail
    (by the consumer only) are byte positions that only grow, stored as aligned 8-byte words;
    a message is its length (8 bytes) then its bytes, padded to 8; one that would cross the
    end of the buffer starts again at its beginning, behind a wrap mark. The producer writes a
    message before it moves the head, and x86-64 makes stores visible in program order (its
    memory model, TSO), so a consumer that sees the head finds the message complete: used on
    x86-64 only (:data:`RING_TRANSPORT`), pipes elsewhere.
    """

    _WRAP = 2**64 - 1

    def __init__(self, capacity: int) -> None:
        if capacity % 8:
            raise ValueError(f"a ring's capacity must be a multiple of 8 bytes, got {capacity}")
        self.capacity = capacity
        self._mm = mmap.mmap(-1, 16 + capacity)
        self._mm.write(bytes(16 + capacity))  # every page touched now, not in a cycle
        # 8-byte words: [0] the head, [1] the tail, then the buffer (a memoryview's items are
        # Python ints: cheaper to read than a NumPy array's in a cycle).
        self._w = memoryview(self._mm).cast("Q")

    def put(self, data: bytes) -> bool:
        """Append ``data`` (False: no room now)."""
        w = self._w
        head, tail = w[0], w[1]
        cap = self.capacity
        n = len(data)
        need = 8 + (n + 7) // 8 * 8
        if need > cap // 2:
            raise ValueError(f"a message of {n} bytes does not fit a ring of {cap} bytes")
        at = head % cap
        skip = cap - at if at + need > cap else 0
        if head + skip + need - tail > cap:
            return False
        if skip:
            w[2 + at // 8] = self._WRAP
            head += skip
            at = 0
        self._mm[16 + at + 8:16 + at + 8 + n] = data
        w[2 + at // 8] = n
        w[0] = head + need  # (last: the message is complete before it is seen)
        return True

    def get(self) -> bytes | None:
        """The next message (None: none)."""
        w = self._w
        tail = w[1]
        if tail == w[0]:
            return None
        cap = self.capacity
        at = tail % cap
        n = w[2 + at // 8]
        if n == self._WRAP:
            tail += cap - at
            at = 0
            n = w[2]
        data = self._mm[16 + at + 8:16 + at + 8 + n]
        w[1] = tail + 8 + (n + 7) // 8 * 8
        return data


#: Whether the planning process's messages go through shared memory (:class:`_Ring`) rather than
#: pipes: where stores are seen in program order (x86-64).
RING_TRANSPORT = platform.machine().lower() in ("x86_64", "amd64")
#: Bytes of the rings: the jobs (a few hundred bytes each) and the results (one to a few kB each).
JOB_RING, RESULT_RING = 1 << 18, 1 << 22


class _PipeIn:
    """The pipe form of :meth:`_Ring.get`: the next message, without waiting (None: none);
    EOFError once the writer is gone and the pipe is empty. ``sent``: a shared count of the
    messages written (the reader's test without a system call), or None."""

    def __init__(self, conn, sent=None) -> None:
        self._conn, self._sent, self._taken = conn, sent, 0
        self._ready = select.poll()  # (Connection.poll builds a selector at every call)
        self._ready.register(conn.fileno(), select.POLLIN)

    def get(self) -> bytes | None:
        if self._sent is not None and self._sent.value == self._taken:
            return None
        if not self._ready.poll(0):
            return None
        data = self._conn.recv_bytes()
        self._taken += 1
        return data


class _PipeOut:
    """The pipe form of :meth:`_Ring.put` (always room: a full pipe blocks the writer)."""

    def __init__(self, conn, sent=None) -> None:
        self._conn, self._sent = conn, sent

    def put(self, data: bytes) -> bool:
        self._conn.send_bytes(data)
        if self._sent is not None:
            # After the write has returned: a reader that sees the count finds the bytes.
            self._sent.value += 1
        return True


def _plan_in_child(plan: PlanFunction, jobs, results, ids: dict[int, int], parent: int) -> None:
    """The child's loop: take the jobs in order, skip cancelled generations, send the results.

    ``jobs`` and ``results`` are a :class:`_Ring` each, or their pipe forms. Idle, the child
    looks for jobs every :data:`IDLE_POLL` seconds (it never blocks in a read: a writer then
    has nobody to wake), and it ends when its parent ``parent`` is gone.
    """
    try:
        # Below the control loop: where both want one core, the cycle goes first (a stop that is
        # late is a fail-safe stop; a late cycle is a missed deadline).
        os.nice(CHILD_NICENESS)
    except OSError:
        pass
    waiting: collections.deque = collections.deque()
    laws: dict = {}
    oldest = 0
    encoder = wire.ResultEncoder(ids)
    while True:
        try:
            while (data := jobs.get()) is not None:
                _take(waiting, wire.decode_message(data), laws)
        except (EOFError, OSError):
            return
        if not waiting:
            if os.getppid() != parent:
                return
            time.sleep(IDLE_POLL)
            continue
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
        data = encoder.encode(plan(msg))
        if len(data) > RESULT_RING // 4:  # (never seen: a result is a few kB) a fail-safe stop, not a crash
            data = encoder.encode(ScheduledStop(
                msg.generation, msg.index, msg.brake_time, math.nan, math.nan, math.nan, None, None, 0.0,
                StopReason(StopCause.INTERNAL_ERROR, f"planning: a result of {len(data)} bytes")))
        try:
            while not results.put(data):  # full: the parent takes one result per cycle
                if os.getppid() != parent:
                    return
                time.sleep(IDLE_POLL)
        except (BrokenPipeError, OSError):
            return


class ProcessWorker(PlanningWorker):
    """Plans in a child process forked, at the supervisor's set-up, from its process.

    The child starts with a copy of everything the supervisor has built (the path tables, the
    planner, the compiled kernels), so a job is a few numbers and a result comes back as its
    stop's own data: the objects both processes hold are referred to, not copied
    (:meth:`bind`'s ``shared``). Jobs and results go through shared memory on x86-64
    (:class:`_Ring`: a cycle that hands over makes no system call) and through pipes
    elsewhere; :meth:`poll` takes only what is there. After the fork the control process
    copies the pages it shares with the child at once
    (:func:`safestop.supervisor.memory.own_pages`): no cycle then pays a copy-on-write fault,
    at the price of about 180 MB more resident memory.

    Parameters
    ----------
    ring
        Messages through shared memory (default: :data:`RING_TRANSPORT`, where the processor
        orders stores) or through pipes.
    """

    def __init__(self, ring: bool | None = None) -> None:
        self._proc = None
        #: Bytes of this process's memory copied after the fork (0: not supported here).
        self.owned_bytes = 0
        self.ring = RING_TRANSPORT if ring is None else bool(ring)
        self._jobs = self._results = None
        self._pipes: tuple = ()
        self._outbox: collections.deque[bytes] = collections.deque()  # jobs that found no room yet
        self._oldest = 0
        self._law_sent = -1  # the generation whose law the child has
        self._closed = False

    def start(self) -> None:
        if self._proc is None and not self._closed:
            self._start()

    def _start(self) -> None:
        ctx = multiprocessing.get_context("fork")
        table = wire.shared_table(self._shared)
        ids = {id(obj): k for k, obj in enumerate(table)}
        self._decoder = wire.ResultDecoder(table)
        if self.ring:
            self._jobs, self._results = _Ring(JOB_RING), _Ring(RESULT_RING)
            child = (self._jobs, self._results)
        else:
            jobs_r, jobs_w = ctx.Pipe(duplex=False)
            results_r, results_w = ctx.Pipe(duplex=False)
            sent = ctx.RawValue("Q", 0)  # results written: most cycles test it, not the pipe
            self._jobs, self._results = _PipeOut(jobs_w), _PipeIn(results_r, sent)
            self._pipes = (jobs_w, results_r)
            child = (_PipeIn(jobs_r), _PipeOut(results_w, sent))
        self._proc = ctx.Process(target=_plan_in_child, args=(self._plan, *child, ids, os.getpid()),
                                 name="safestop-stop-planning", daemon=True)
        self._proc.start()
        if not self.ring:
            jobs_r.close()
            results_w.close()
        # Copy the pages shared with the child now, not in the cycles that first write them.
        self.owned_bytes = own_pages()

    def _send(self, data: bytes) -> None:
        """Hand ``data`` over, after those still waiting for room (none waits, but for a
        child that has stopped taking jobs: its stops are then late, a fail-safe stop)."""
        self._outbox.append(data)
        self._send_waiting()

    def submit(self, jobs):
        if self._closed or not jobs:
            return
        if self._proc is None:
            self._start()
        # One message for the cycle's jobs, as tuples of numbers (a job's dataclass and its law
        # cost the cycle tens of microseconds to pickle), the law with a generation's first job.
        msg = []
        for job in jobs:
            law = job.law if job.generation != self._law_sent else None
            self._law_sent = job.generation
            msg.append((job.generation, job.index, job.brake_time, law))
        self._send(wire.encode_jobs(msg))

    def poll(self):
        if self._results is None:
            return []
        if self._outbox:
            self._send_waiting()
        out = []
        # At most RESULTS_PER_CYCLE results per cycle (each is unpickled in the cycle), and the
        # worker makes about one per plan_spacing periods.
        while len(out) < RESULTS_PER_CYCLE:
            try:
                data = self._results.get()
            except (EOFError, OSError):  # the child is gone: nothing more will come
                self._results = None
                break
            if data is None:
                break
            entry = self._decoder.decode(data)
            if entry.generation >= self._oldest:
                out.append(entry)
        return out

    def _send_waiting(self) -> None:
        out = self._outbox
        try:
            while out and self._jobs.put(out[0]):
                out.popleft()
        except (BrokenPipeError, OSError):  # the child is gone
            out.clear()

    def cancel_before(self, generation):
        self._oldest = max(self._oldest, generation)
        if self._proc is not None and not self._closed:
            self._send(wire.encode_cancel(int(generation)))

    @property
    def alive(self) -> bool:
        """Whether the child process runs."""
        return self._proc is not None and self._proc.is_alive()

    def close(self, wait=True):
        if self._closed:
            return
        self._closed = True
        if self._proc is not None:
            self._send(pickle.dumps(None))
            if not wait:
                # The child ends at the message, within IDLE_POLL, or when this process does;
                # multiprocessing reaps it at its next start of a process.
                return
            self._proc.join(timeout=2.0)
            if self._proc.is_alive():
                self._proc.terminate()
            for conn in self._pipes:
                conn.close()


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
