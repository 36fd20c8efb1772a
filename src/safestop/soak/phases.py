"""Where an update's time goes: the wall time of its named parts, for the calls over the budget.

A diagnostic of the soak (``safestop soak --phases``), not a part of the supervisor: it wraps,
on one supervisor's objects, the methods an update calls (the compiled call, the hand-over to
the planning process, the decoding of its results, the output), each wrapper adding the wall
time of its calls (``time.perf_counter_ns``, no system call) to its part's total. The soak reads
the totals before and after each update, and for a call over the budget keeps the difference:
the parts that took the time, and the rest (the update's own lines between them).

The parts nest as the calls do (``refill`` holds ``submit`` and ``poll``, ``poll`` holds
``decode``); ``read_stop`` is a stop read for the first time (``wire.read_stop``). The
wrappers cost the update some microseconds, so a soak with them is a diagnosis, not the
soak of record.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator

from safestop.supervisor import wire

__all__ = ["PARTS", "Phases"]

#: (owner, attribute, part): the owner as a path of attributes from the supervisor ("" itself).
_WRAPPED = (
    ("", "_fast_update", "fast_update"),
    ("", "_update", "python_cycle"),
    ("", "_call_result", "call_result"),
    ("", "_checked_output", "output"),
    ("", "_record_call", "record"),
    ("", "_keep_check", "keep_check"),
    ("", "_fast_brake", "fast_brake"),
    ("", "_fast_rest", "fast_rest"),
    ("_fast", "_entry_point", "compiled_moving"),
    ("_fast", "brake_entry", "compiled_braking"),
    ("_fast", "rest_entry", "compiled_rest"),
    ("_ahead", "refill", "refill"),
    ("_ahead.worker", "submit", "submit"),
    ("_ahead.worker", "poll", "poll"),
    ("_ahead.worker._decoder", "decode", "decode"),
)
#: Every part, in the order of the log.
PARTS = tuple(p for _, _, p in _WRAPPED) + ("read_stop",)


def _owner(obj, path: str):
    for name in path.split(".") if path else ():
        obj = getattr(obj, name, None)
        if obj is None:
            return None
    return obj


class Phases:
    """The totals of the parts' wall times [ns], over every update of the supervisors given to
    :meth:`install`."""

    def __init__(self) -> None:
        #: Wall time of each part so far [ns].
        self.ns: dict[str, int] = dict.fromkeys(PARTS, 0)

    def _timed(self, fn: Callable, part: str) -> Callable:
        ns, clock = self.ns, time.perf_counter_ns

        def timed(*args, **kwargs):
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                ns[part] += clock() - t0

        timed._safestop_part = part  # type: ignore[attr-defined]
        return timed

    def install(self, sup) -> None:
        """Wrap the parts of ``sup`` that exist now and are not wrapped yet (call it before each
        update: the compiled entry points and the worker appear with the first cycles)."""
        for path, attr, part in _WRAPPED:
            owner = _owner(sup, path)
            if owner is None:
                continue
            fn = getattr(owner, attr, None)
            if fn is None or hasattr(fn, "_safestop_part"):
                continue
            setattr(owner, attr, self._timed(fn, part))

    @contextlib.contextmanager
    def stop_reads(self) -> Iterator[None]:
        """Time ``wire.read_stop`` (a stop's first read) while the context lasts."""
        read = wire.read_stop
        wire.read_stop = self._timed(read, "read_stop")
        try:
            yield
        finally:
            wire.read_stop = read

    def since(self, before: dict[str, int]) -> dict[str, float]:
        """The parts' wall times [us] since the copy ``before`` of :attr:`ns`, those that took any."""
        return {k: (v - before[k]) / 1e3 for k, v in self.ns.items() if v != before[k]}
