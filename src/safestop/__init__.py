"""safestop: path-consistent safety stops for collaborative robots (ISO/TS 15066 SSM).

The short public API::

    import safestop

    robot = safestop.load_robot("ur5")                     # or "panda", "xarm7", "my_robot.yaml"
    path = safestop.load_path("my_path.csv", robot)        # waypoints, or a t, q1..qn trajectory
    sup = safestop.make_supervisor(robot, path, constraints="paper")
    out = sup.update(t, safestop.HumanObservation(a, b, radius, stamp), q_measured)   # every 1 ms
    out.command.q, out.command.qd, out.command.qdd         # the reference for your controller

Names are imported on first use, so ``import safestop`` stays light.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from safestop.factory import make_supervisor
    from safestop.paths.path_file import LoadedPath, PathFileError
    from safestop.robot.bundled import BUNDLED, load_robot
    from safestop.robot.description import DescriptionError
    from safestop.supervisor import HumanObservation, State, Supervisor

_NAMES = {
    "load_robot": "safestop.robot.bundled",
    "BUNDLED": "safestop.robot.bundled",
    "DescriptionError": "safestop.robot.description",
    "LoadedPath": "safestop.paths.path_file",
    "PathFileError": "safestop.paths.path_file",
    "make_supervisor": "safestop.factory",
    "HumanObservation": "safestop.supervisor",
    "State": "safestop.supervisor",
    "Supervisor": "safestop.supervisor",
}

__all__ = ["BUNDLED", "DescriptionError", "HumanObservation", "LoadedPath", "PathFileError", "State",
           "Supervisor", "load_path", "load_robot", "make_supervisor"]


def load_path(file, robot, *, kind: str = "auto", segment_time: float = 2.0):
    """A nominal path from a CSV file (:func:`safestop.paths.path_file.load_path`).

    ``robot`` is a :class:`~safestop.robot.model.RobotModel` or the name of a bundled robot.
    Returns a :class:`~safestop.paths.path_file.LoadedPath` (the path and its duration t_n).
    """
    from safestop.paths.path_file import load_path as _load

    if isinstance(robot, str):
        from safestop.robot.bundled import load_robot as _robot

        robot = _robot(robot)
    return _load(file, robot, kind=kind, segment_time=segment_time)


def __getattr__(name: str):
    if name in _NAMES:
        value = getattr(import_module(_NAMES[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'safestop' has no attribute {name!r}")
