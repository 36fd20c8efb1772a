"""One line that says what a benchmark ran on, printed first by every benchmark.

Timings, their ratios and even the last digits of some results differ from machine to machine
(docs/performance.md, docs/results.md), so a figure is worth keeping only with this line.
"""

from __future__ import annotations

import contextlib
import os
import platform
import sys
from importlib import metadata
from pathlib import Path


def cpu_model() -> str:
    """The CPU's model name as the kernel reports it, else what ``platform`` knows."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or "CPU model unknown"


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "absent"


def machine_line() -> str:
    """``machine: <CPU>, <n> CPU(s), <OS> <arch>; Python x, NumPy x, Numba x, Pinocchio x``."""
    libs = ", ".join(f"{name} {_version(dist)}" for name, dist in
                     (("NumPy", "numpy"), ("Numba", "numba"), ("Pinocchio", "pin")))
    return (f"machine: {cpu_model()}, {os.cpu_count()} CPU(s), {platform.system()} {platform.machine()}; "
            f"Python {sys.version.split()[0]}, {libs}")


if __name__ == "__main__":
    print(machine_line())
