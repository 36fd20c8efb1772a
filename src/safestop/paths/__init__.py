"""Geometric paths q(gamma) and the generator of random nominal trajectories."""

from safestop.paths.quintic_path import QuinticPath, smoothstep5
from safestop.paths.random_trajectory import RandomTrajectoryGenerator, TrajectorySample
from safestop.paths.spline_path import SplinePath

__all__ = ["QuinticPath", "RandomTrajectoryGenerator", "SplinePath", "TrajectorySample", "smoothstep5"]
