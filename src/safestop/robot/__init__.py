"""Robot models: what a robot is (kinematics, inertia, friction, limits, SSLs)."""

from safestop.robot.dynamics import aba, crba, gravity, nonlinear_effects, rnea, rnea_many
from safestop.robot.friction import FrictionModel
from safestop.robot.kinematics import (
    end_cap_speed,
    end_cap_velocities,
    frame_points,
    frame_points_and_velocities,
    ssl_segments,
)
from safestop.robot.model import JointLimits, RobotModel, SSLSpec
from safestop.robot.panda import PANDA_READY, PANDA_SSLS, build_panda

__all__ = [
    "PANDA_READY", "PANDA_SSLS", "FrictionModel", "JointLimits", "RobotModel", "SSLSpec",
    "aba", "build_panda", "crba", "end_cap_speed", "end_cap_velocities", "frame_points",
    "frame_points_and_velocities", "gravity", "nonlinear_effects", "rnea", "rnea_many",
    "ssl_segments",
]
