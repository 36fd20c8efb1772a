"""Fault injection: what the supervisor does when its inputs, its model or its solver fail.

Each module is one kind of fault:

- :mod:`~safestop.faults.dropout`: human data lost (the supervisor sees ``None``);
- :mod:`~safestop.faults.corrupt`: NaN or infinite human data;
- :mod:`~safestop.faults.delay`: late human data (stale, or a latency below the limit);
- :mod:`~safestop.faults.jump`: tracking lost and re-found closer to the robot;
- :mod:`~safestop.faults.fast_person`: a person faster than the assumed v_h;
- :mod:`~safestop.faults.noise`: noisy human tracking;
- :mod:`~safestop.faults.offset`: measured joint positions off the command (a tracking offset);
- :mod:`~safestop.faults.drives`: drives that deliver less torque than planned with;
- :mod:`~safestop.faults.solver`: a stop-time solver that raises or returns garbage;

plus :mod:`~safestop.faults.schedule` (when a fault strikes), :mod:`~safestop.faults.catalogue`
(the campaign's faults), :mod:`~safestop.faults.campaign` (running them),
:mod:`~safestop.faults.report` (tables and figures) and :mod:`~safestop.faults.command`
(``safestop faults``). A plant whose masses differ from the model needs no module:
``SimulationOptions(plant_robot=make_robot(cfg, mass_scale))``.
"""

from safestop.faults.catalogue import FAULT_NAMES, FAULTS, Fault, Injection, World, get_fault
from safestop.faults.corrupt import NonFinite
from safestop.faults.delay import Delayed
from safestop.faults.drives import DriveLimit
from safestop.faults.dropout import Dropout
from safestop.faults.fast_person import faster_walk
from safestop.faults.jump import TrackJump
from safestop.faults.noise import TrackingNoise
from safestop.faults.offset import MeasurementOffset
from safestop.faults.schedule import Windows, always, pass_times, pass_windows
from safestop.faults.solver import FaultySolver, InjectedSolverError

__all__ = ["FAULT_NAMES", "FAULTS", "Delayed", "DriveLimit", "Dropout", "Fault", "FaultySolver", "Injection",
           "InjectedSolverError", "MeasurementOffset", "NonFinite", "TrackJump", "TrackingNoise", "Windows", "World",
           "always", "faster_walk", "get_fault", "pass_times", "pass_windows"]
