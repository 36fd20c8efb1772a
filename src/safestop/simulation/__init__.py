"""Closed-loop simulation: plant, controller, and one run."""

from safestop.simulation.plant import ComputedTorqueController, ControllerGains, Plant
from safestop.simulation.run import RunResult, SimulationOptions, simulate

__all__ = ["ComputedTorqueController", "ControllerGains", "Plant", "RunResult", "SimulationOptions",
           "simulate"]
