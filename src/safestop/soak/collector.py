"""What a timed loop does about Python's garbage collector.

A collection runs inside whichever call allocated the object that crossed the collector's
threshold: in a control loop, inside ``Supervisor.update``. docs/integration.md measures each
choice; the recommended one, and the default of ``safestop latency`` and ``safestop soak``, is
``"freeze"``.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

#: ``"default"``: Python's collector as it comes. ``"freeze"``: ``gc.freeze()`` after the
#: set-up, so that the objects built so far are never scanned again. ``"off"``:
#: ``gc.disable()`` during the loop (its cyclic garbage waits for the collection after it).
GC_MODES = ("default", "freeze", "off")


def check_gc_mode(mode: str, field: str = "gc_mode") -> str:
    """``mode`` if it is one of :data:`GC_MODES`; else a ValueError that names ``field``."""
    if mode not in GC_MODES:
        raise ValueError(f"{field} must be one of {GC_MODES}, got {mode!r}")
    return mode


def collect_at_rest(mode: str) -> None:
    """What a loop in ``mode`` does while the robot rests (between tasks): collect, where a
    late cycle costs nothing, rather than inside the next ``update``. ``"freeze"``: the frozen
    objects are thawed first, so that the garbage of the last task is collected too, and the
    survivors frozen again; ``"off"``: one collection, the collector left disabled;
    ``"default"``: nothing (Python's collector decides)."""
    check_gc_mode(mode)
    if mode == "freeze":
        gc.unfreeze()
        gc.collect()
        gc.freeze()
    elif mode == "off":
        gc.collect()


class Collections:
    """Counts the garbage collections that run, through ``gc.callbacks``, while registered.

    A loop compares :attr:`count` before and after a call to know whether a collection ran
    inside it: in a control loop, inside ``Supervisor.update``, which then pays for it.
    Use as a context manager (registered inside the block only).
    """

    def __init__(self) -> None:
        self.count = 0
        #: Collections per generation (0, 1, 2).
        self.by_generation = [0, 0, 0]

    def _callback(self, phase: str, info: dict) -> None:
        if phase == "stop":
            self.count += 1
            g = info.get("generation", 2)
            self.by_generation[min(max(int(g), 0), 2)] += 1

    def __enter__(self) -> Collections:
        gc.callbacks.append(self._callback)
        return self

    def __exit__(self, *exc) -> None:
        gc.callbacks.remove(self._callback)


@contextmanager
def collector(mode: str) -> Iterator[None]:
    """Collect once, then run the block with the collector in ``mode``; restore it after."""
    check_gc_mode(mode)
    gc.collect()
    if mode == "freeze":
        gc.freeze()
    elif mode == "off":
        gc.disable()
    try:
        yield
    finally:
        if mode == "off":
            gc.enable()
        elif mode == "freeze":
            gc.unfreeze()
