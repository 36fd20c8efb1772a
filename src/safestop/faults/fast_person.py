"""A person faster than the supervisor assumes.

The supervisor's human term S_h = v_h (t_r + t_s) assumes nobody moves faster than v_h
(1.6 m/s, ISO 13855's walking speed). :func:`faster_walk` makes the true person walk the
same path with a higher peak speed while the supervisor keeps the configured v_h, so the
guarantee no longer holds; the campaign measures how much margin is left.
"""

from __future__ import annotations

from dataclasses import replace

from safestop.human import WalkingMotion


def faster_walk(base: WalkingMotion, v_peak: float) -> WalkingMotion:
    """``base`` walked at peak speed ``v_peak`` [m/s]: the same path and profile shape.

    The acceleration and cruise phases are shortened by ``base.v_peak / v_peak`` (so the
    path length stays the same, as :class:`WalkingMotion` requires); the turns keep their
    duration.

    Parameters
    ----------
    base
        The nominal walk (its ``v_peak``, ``t_accel`` and ``t_cruise`` are rescaled).
    v_peak
        The true peak speed [m/s], > 0.
    """
    if not v_peak > 0:
        raise ValueError(f"faster_walk: v_peak must be > 0, got {v_peak!r}")
    k = base.v_peak / float(v_peak)
    return replace(base, v_peak=float(v_peak), t_accel=base.t_accel * k, t_cruise=base.t_cruise * k)
