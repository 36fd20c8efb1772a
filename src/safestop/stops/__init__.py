"""Stops and the stop-time problem (5)-(6): approaches, constraint sets, solvers, verification."""

from safestop.stops.base import Stop, StopProblem
from safestop.stops.constraints import (
    CONSTRAINT_SET_NAMES,
    ConstraintSet,
    JointAccelerationLimit,
    TorqueLimit,
    constraint_set,
)
from safestop.stops.path_consistent import PathConsistentStop, PathConsistentStopProblem
from safestop.stops.planners import APPROACHES, StopPlanner, approach_name, make_planner
from safestop.stops.quintic import QuinticStop, QuinticStopProblem
from safestop.stops.solvers import ExactSolver, SolveResult, SolverSettings, SQPSolver, make_solver
from safestop.stops.verify import StopVerification, verify_stop

__all__ = [
    "APPROACHES", "CONSTRAINT_SET_NAMES", "ConstraintSet", "ExactSolver", "JointAccelerationLimit",
    "PathConsistentStop", "PathConsistentStopProblem", "QuinticStop", "QuinticStopProblem",
    "SQPSolver", "SolveResult", "SolverSettings", "Stop", "StopPlanner", "StopProblem",
    "StopVerification", "TorqueLimit", "approach_name", "constraint_set", "make_planner",
    "make_solver", "verify_stop",
]
