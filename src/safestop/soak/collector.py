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
