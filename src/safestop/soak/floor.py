"""The machine's noise floor: a fixed computation, timed beside the supervisor's update.

A call of ``Supervisor.update`` is timed on the calling thread's CPU clock, which leaves out
the time the thread waits preempted. On a virtual machine that clock still takes in what the
thread cannot help: interrupts served on its processor, time the hypervisor does not
account as stolen, cache and TLB refills after another tenant ran. To tell such tails apart
from the supervisor's own, the soak and the latency table can time this kernel in the same
loop, right after each update: the same arithmetic on the same preallocated array every
call, no allocation, no branch that depends on data. Its CPU time can only vary with the
machine, so the calls in which it exceeds a bound measure how often the machine alone
puts a call of that size over the bound.
"""

from __future__ import annotations

import time

import numpy as np

from safestop.numba_support import njit_or_plain

#: Length of the kernel's array: 8 kB of doubles, which stays in the first-level cache.
_N = 1000


@njit_or_plain(cache=True)
def fixed_work(a: np.ndarray, repeats: int) -> float:
    """``repeats`` passes of a multiply-add over ``a``: the same operations on every call."""
    s = 0.0
    for _ in range(repeats):
        for i in range(a.size):
            s += a[i] * 1.0000001
    return s


class NoiseFloor:
    """The fixed kernel, sized to take about ``target_us`` of CPU time a call.

    Parameters
    ----------
    target_us
        CPU time of one call [us] that the kernel is sized to: take the median of the call it
        stands beside, so that both expose the same window to the machine's interruptions.
    """

    def __init__(self, target_us: float = 20.0) -> None:
        if not (np.isfinite(target_us) and target_us > 0):
            raise ValueError(f"target_us must be a positive number, got {target_us!r}")
        self.target_us = float(target_us)
        self._a = np.random.default_rng(0).random(_N)
        fixed_work(self._a, 1)  # compile (or load from the cache) before the first timed call
        # The cost of one pass, from calls long enough that the clock's own cost does not count.
        per = self._median_us(32) / 32
        self.repeats = max(int(round(self.target_us / max(per, 1e-3))), 1)
        self.median_us = self._median_us(self.repeats)

    def _median_us(self, repeats: int, calls: int = 201) -> float:
        x = np.empty(calls)
        for k in range(calls):
            t0 = time.thread_time_ns()
            fixed_work(self._a, repeats)
            x[k] = (time.thread_time_ns() - t0) / 1e3
        return float(np.median(x))

    def own_seconds(self) -> float:
        """Run the kernel once; its CPU time on the calling thread [s]."""
        t0 = time.thread_time_ns()
        fixed_work(self._a, self.repeats)
        return (time.thread_time_ns() - t0) / 1e9
