"""Geometric paths q(gamma) and the generator of random nominal trajectories."""

from safestop.paths.quintic_path import QuinticPath, smoothstep5
from safestop.paths.random_trajectory import RandomTrajectoryGenerator, TrajectorySample

__all__ = ["QuinticPath", "RandomTrajectoryGenerator", "TrajectorySample", "smoothstep5"]
