"""ISO/TS 15066 protective separation distance and the intersection test."""

from safestop.separation.protective_distance import DangerTest, SeparationParameters, danger_test

__all__ = ["DangerTest", "SeparationParameters", "danger_test"]
