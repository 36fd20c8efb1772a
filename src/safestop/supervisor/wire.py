"""The planning process's messages as bytes: the jobs it is given and the stops it sends back.

Both sides of :class:`~safestop.supervisor.workers.ProcessWorker` hold the same objects (the
child is forked from the supervisor's process), so a message carries numbers and refers to the
shared objects (the path tables, the robot, the stop causes, ...) by their index in a table.
The control cycle decodes every result the child makes (about one per ``plan_spacing``
periods), so the usual result is laid out for that:

- a fixed header read with one :meth:`struct.Struct.unpack_from` (the path state, the stop's
  duration and flags, the planning counters) and the robot SSLs' S_s as doubles;
- the stop itself, read only when something reads it (:class:`ReceivedPlan`, :func:`read_stop`):
  most planned stops are never executed, and an ordinary cycle needs the figures only. A stop
  crosses as its attributes' bytes (:mod:`safestop.supervisor.flat`: the cycle that reads it
  runs no unpickler), or pickled when it is not flat;
- anything rarer (a solver fault, a fallback, a change of the fallback counts) in a pickle
  after them.

A result that does not fit this form (an error, no plan, other counters) crosses as one pickle.
Pickles of results go through :class:`SharedPickler`: arrays as their bytes, the shared objects
by index. A job is three numbers (a generation's first job carries its law, pickled), a
cancellation one.
"""

from __future__ import annotations

import io
import pickle
import struct
from dataclasses import fields

import numpy as np

from safestop.supervisor.causes import NO_REASON, StopCause
from safestop.supervisor.flat import DTYPE_INDEX, DTYPES, TAG_FLAT, FlatDecoder, FlatEncoder
from safestop.supervisor.planning import PlannedStop
from safestop.supervisor.stop_schedule import ScheduledStop
from safestop.timing.laws import NominalLaw, ResumeLaw


def shared_table(shared: tuple) -> tuple:
    """The objects a result refers to instead of carrying: those the supervisor names
    (``bind``'s ``shared``), the stop causes (an enum member unpickles by a call) and
    :data:`~safestop.supervisor.causes.NO_REASON`."""
    return (*shared, *StopCause, NO_REASON)


#: The dtypes of the arrays in results, sent as their index (a dtype costs more to unpickle than
#: its array), as in flat objects.
_DTYPES, _DTYPE_INDEX = DTYPES, DTYPE_INDEX


def _array(data: bytes, dtype: np.dtype | int, shape: tuple) -> np.ndarray:
    """An array from its bytes (writable: its own buffer); ``dtype`` may be an index of :data:`_DTYPES`."""
    a = np.frombuffer(bytearray(data), _DTYPES[dtype] if type(dtype) is int else dtype)
    return a if len(shape) == 1 else a.reshape(shape)


class SharedPickler(pickle.Pickler):
    """Pickles with the objects both processes hold (by their index in ``ids``) left out, and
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


class SharedUnpickler(pickle.Unpickler):
    """The reader of :class:`SharedPickler`'s bytes, with the same ``shared`` table."""

    def __init__(self, file, shared: tuple) -> None:
        super().__init__(file)
        self._shared_objects = shared

    def persistent_load(self, pid):
        return self._shared_objects[pid]


def dumps(obj, ids: dict[int, int]) -> bytes:
    buf = io.BytesIO()
    SharedPickler(buf, ids).dump(obj)
    return buf.getvalue()


def loads(data, table: tuple):
    return SharedUnpickler(io.BytesIO(data), table).load()


#: The tag of a stop that crosses pickled (a flat one's are :mod:`safestop.supervisor.flat`'s).
TAG_PICKLE = b"P"


def read_stop(blob: bytes, reader: FlatDecoder):
    """A planned stop from its bytes: its first read, in the cycle that may execute it."""
    if blob[:1] == TAG_FLAT:
        return reader.decode(blob)
    return loads(blob[1:], reader.table)


class ReceivedPlan(PlannedStop):
    """A :class:`~safestop.supervisor.planning.PlannedStop` from the planning process whose
    stop is read from its bytes (:func:`read_stop`) when it is first read. Equal to the plan it
    was sent as; it pickles as a plain ``PlannedStop``."""

    @property
    def stop(self):
        d = self.__dict__
        blob = d.pop("_blob", None)
        if blob is not None:
            d["_stop"] = read_stop(blob, d.pop("_reader"))
        return d["_stop"]

    @stop.setter
    def stop(self, value) -> None:  # (the dataclass's __init__, e.g. through dataclasses.replace)
        self.__dict__.pop("_blob", None)
        self.__dict__["_stop"] = value

    def _values(self) -> tuple:
        return tuple(getattr(self, f.name) for f in fields(PlannedStop))

    def __eq__(self, other):
        if not isinstance(other, PlannedStop):
            return NotImplemented
        return self._values() == tuple(getattr(other, f.name) for f in fields(PlannedStop))

    def __hash__(self):
        return hash(self._values())

    def __repr__(self) -> str:
        return repr(PlannedStop(*self._values()))

    def __reduce__(self):
        return PlannedStop, self._values()


# The header of a result in its usual form (see the module's docstring): tag, flags, number of
# robot SSLs; generation, index; the path state at brake_time and the result's seconds; the plan's
# t_s, t_solver, verify_added, t_approach and seconds; the counters n_flagged, n_fallbacks,
# n_solver_faults, n_dense_checks and verify_seconds; the stop's pickle length.
_HEAD = struct.Struct("<cBHxxxxqqdddddddddd" + "qqqqd" + "q")
_TAG_RESULT = b"R"
_FLAGGED, _VERIFIED, _KEEP_BRAKING, _KEPT_BRAKING, _EXTRA = 1, 2, 4, 8, 16
_COUNTERS = ("n_flagged", "n_fallbacks", "n_solver_faults", "fallback_counts", "n_dense_checks", "verify_seconds")


class ResultEncoder:
    """Encodes the child's results (it keeps the fallback counts last sent: they travel only
    when they change)."""

    def __init__(self, ids: dict[int, int]) -> None:
        self._ids = ids
        self._counts: dict | None = None
        self._flat = FlatEncoder(ids)

    def encode(self, r: ScheduledStop) -> bytes:
        p, c, s = r.plan, r.counters, r.stopping_distance
        if (r.error or p is None or p.problem is not None or type(c) is not dict or tuple(c) != _COUNTERS
                or type(s) is not np.ndarray or s.dtype != _DTYPES[0] or s.ndim != 1 or s.size > 0xFFFF):
            return dumps(r, self._ids)
        counts = c["fallback_counts"]
        extra = (p.fault, p.fallback, counts if counts != self._counts else None)
        has_extra = bool(p.fault) or p.fallback is not None or extra[2] is not None
        if extra[2] is not None:
            self._counts = dict(counts)
        flags = ((_FLAGGED if p.flagged else 0) | (_VERIFIED if p.verified else 0)
                 | (_KEEP_BRAKING if p.keep_braking else 0) | (_KEPT_BRAKING if r.kept_braking else 0)
                 | (_EXTRA if has_extra else 0))
        stop = self._flat.encode(p.stop)
        if stop is None:
            stop = TAG_PICKLE + dumps(p.stop, self._ids)
        head = _HEAD.pack(_TAG_RESULT, flags, s.size, r.generation, r.index, r.brake_time, r.gamma, r.gamma_dot,
                          r.gamma_ddot, r.seconds, p.t_s, p.t_solver, p.verify_added, p.t_approach, p.seconds,
                          c["n_flagged"], c["n_fallbacks"], c["n_solver_faults"], c["n_dense_checks"],
                          c["verify_seconds"], len(stop))
        parts = [head, s.tobytes(), stop]
        if has_extra:
            parts.append(dumps(extra, self._ids))
        return b"".join(parts)


class ResultDecoder:
    """Decodes the child's results in the supervisor's process (the counterpart of
    :class:`ResultEncoder`, with the shared ``table``)."""

    def __init__(self, table: tuple) -> None:
        self._table = table
        self._counts: dict = {}
        self._flat = FlatDecoder(table)

    def decode(self, data: bytes) -> ScheduledStop:
        if data[:1] != _TAG_RESULT:
            return loads(data, self._table)
        (_, flags, n, gen, index, brake_time, g, gd, gdd, seconds, t_s, t_solver, added, t_approach, p_seconds,
         n_flagged, n_fallbacks, n_faults, n_dense, verify_seconds, n_stop) = _HEAD.unpack_from(data)
        at = _HEAD.size + 8 * n
        s_s = np.frombuffer(data, np.float64, n, _HEAD.size).copy()
        fault, fallback = NO_REASON, None
        if flags & _EXTRA:
            fault, fallback, counts = loads(memoryview(data)[at + n_stop:], self._table)
            if counts is not None:
                self._counts = counts
        plan = ReceivedPlan.__new__(ReceivedPlan)
        # (a frozen dataclass: its fields set as its __init__ would, the stop left as its bytes)
        # (a stop's new layout is learnt now, whether or not the stop is ever read: later ones use it)
        blob = self._flat.learn(data[at:at + n_stop])
        plan.__dict__.update(problem=None, _blob=blob, _reader=self._flat, t_s=t_s,
                             t_solver=t_solver, flagged=bool(flags & _FLAGGED), fault=fault, fallback=fallback,
                             verified=bool(flags & _VERIFIED), verify_added=added, t_approach=t_approach,
                             keep_braking=bool(flags & _KEEP_BRAKING), seconds=p_seconds)
        counters = {"n_flagged": n_flagged, "n_fallbacks": n_fallbacks, "n_solver_faults": n_faults,
                    "fallback_counts": dict(self._counts), "n_dense_checks": n_dense,
                    "verify_seconds": verify_seconds}
        return ScheduledStop(gen, index, brake_time, g, gd, gdd, plan, s_s, seconds, NO_REASON,
                             bool(flags & _KEPT_BRAKING), counters)


# A batch of jobs without a law: the tag, then (generation, index, brake_time) per job.
_TAG_JOBS = b"J"
_JOB = struct.Struct("<qqd")


# A batch whose first job brings a nominal or resume law: the tag, the law (its kind, then t0 or
# t_start, gamma0, rate and blend, 0 for a nominal law), then the jobs as above.
_TAG_LAW_JOBS = b"L"
_LAW = struct.Struct("<qdddd")
_NOMINAL, _RESUME = 0, 1


def encode_jobs(jobs: list[tuple[int, int, float, object]]) -> bytes:
    """A batch of (generation, index, brake_time, law or None) jobs as bytes: numbers, and a
    nominal or resume law with the first job as numbers too (pickling one cost the cycle that
    sends a new law 50-100 us); pickled when any other law comes with them."""
    rest = jobs[1:]
    if jobs and not any(law is not None for *_, law in rest):
        law = jobs[0][3]
        if law is None:
            return _TAG_JOBS + b"".join(_JOB.pack(g, j, b) for g, j, b, _ in jobs)
        if type(law) is NominalLaw:
            head = _LAW.pack(_NOMINAL, law.t0, law.gamma0, law.rate, 0.0)
        elif type(law) is ResumeLaw:
            head = _LAW.pack(_RESUME, law.t_start, law.gamma0, law.rate, law.blend)
        else:
            head = None
        if head is not None:
            return _TAG_LAW_JOBS + head + b"".join(_JOB.pack(g, j, b) for g, j, b, _ in jobs)
    if any(law is not None for *_, law in jobs):
        return pickle.dumps(jobs, pickle.HIGHEST_PROTOCOL)
    return _TAG_JOBS + b"".join(_JOB.pack(g, j, b) for g, j, b, _ in jobs)


# A cancellation: the tag, then the oldest generation to keep.
_TAG_CANCEL = b"C"
_GENERATION = struct.Struct("<q")


def encode_cancel(generation: int) -> bytes:
    """The cancellation of the generations older than ``generation``, as bytes."""
    return _TAG_CANCEL + _GENERATION.pack(generation)


def decode_message(data: bytes):
    """A message of the parent: a batch of jobs (a list of (generation, index, brake_time, law
    or None) tuples), a cancellation (an int) or None (the end, pickled)."""
    tag = data[:1]
    if tag == _TAG_JOBS:
        return [(g, j, b, None) for g, j, b in _JOB.iter_unpack(memoryview(data)[1:])]
    if tag == _TAG_CANCEL:
        return _GENERATION.unpack_from(data, 1)[0]
    if tag == _TAG_LAW_JOBS:
        kind, t0, g0, rate, blend = _LAW.unpack_from(data, 1)
        law = NominalLaw(t0, g0, rate) if kind == _NOMINAL else ResumeLaw(t0, g0, rate, blend)
        jobs = [(g, j, b, None) for g, j, b in _JOB.iter_unpack(memoryview(data)[1 + _LAW.size:])]
        jobs[0] = (*jobs[0][:3], law)
        return jobs
    return pickle.loads(data)


__all__ = ["TAG_PICKLE", "ReceivedPlan", "ResultDecoder", "ResultEncoder", "SharedPickler", "SharedUnpickler",
           "decode_message", "encode_cancel", "encode_jobs", "read_stop", "shared_table"]
