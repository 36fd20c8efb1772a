"""Timing laws gamma(t): nominal, the cubic stop of Section 3, the resume blend, hold."""

from safestop.timing.laws import CubicStopLaw, HoldLaw, NominalLaw, ResumeLaw, TimingLaw

__all__ = ["CubicStopLaw", "HoldLaw", "NominalLaw", "ResumeLaw", "TimingLaw"]
