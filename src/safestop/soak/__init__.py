"""The soak test: hours of simulated continuous operation (``safestop soak``).

See :mod:`safestop.soak.runner`. The names below load lazily, so that building the
command line (:mod:`safestop.soak.command`) does not import the simulation.
"""

from __future__ import annotations

__all__ = ["Soak", "SoakResult", "plot_soak", "rss_bytes", "run_soak", "write_soak"]


def __getattr__(name: str):
    if name in __all__:
        from safestop.soak import runner

        return getattr(runner, name)
    raise AttributeError(f"module 'safestop.soak' has no attribute {name!r}")
