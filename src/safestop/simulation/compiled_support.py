"""Which runs the compiled cycle implements: an explicit list, and every other run is refused.

:mod:`safestop.simulation.compiled_cycle` computes the supervisor's no-decision cycles with the
supervisor's own formulas, but it carries only part of its state: a setting that changes what
such a cycle does (a monitor, the verified stops) would be ignored by the loop, and the run
would drift from the Python cycle's silently. So the loop runs only what :data:`COMPILED` lists,
field by field: every field of the settings and options a run is configured with
(:class:`~safestop.supervisor.supervisor.SupervisorSettings`,
:class:`~safestop.separation.protective_distance.SeparationParameters`,
:class:`~safestop.stops.solvers.SolverSettings`, :class:`~safestop.simulation.run.SimulationOptions`,
:class:`~safestop.simulation.plant.ControllerGains`) with the values it supports. A field that is
not on the list (a new one) refuses the run, and ``tests/test_compiled_support.py`` fails until
it is classified. :func:`refusal` also refuses the parts of a run that are not settings (the
solver's, approach's, path's and reference planner's types, the compiled chains).
"""

from __future__ import annotations

from safestop.supervisor.support_rules import Rule
from safestop.supervisor.support_rules import any_value as _any
from safestop.supervisor.support_rules import field_refusal as _field_refusal
from safestop.supervisor.support_rules import one_of as _one_of
from safestop.supervisor.support_rules import only as _only

#: Read by the loop as a number, or by the Python cycles that take every decision.
_NUMBER = "a number the loop reads as it is"
_PYTHON = "used by the Python cycles only (the start, the decisions), which run on both paths"
_IDLE = "no effect with the human-speed monitor off (which the loop requires)"

#: For each settings class, every field and the values the compiled cycle implements.
COMPILED: dict[str, dict[str, Rule]] = {
    "SupervisorSettings": {
        "period": _any(_NUMBER),
        "separation": _any("checked field by field (SeparationParameters)"),
        "nominal_rate": _any(_NUMBER),
        "resume_blend": _any(_NUMBER),
        "max_data_age": _any("stale data is found before the loop (accepts_human_data) and goes to Python"),
        "resume_hysteresis": _any(_NUMBER),
        "resume_dwell": _any("every passed resume check goes to Python, which counts the dwell"),
        "start_stopped": _any(_PYTHON),
        "fallback": _one_of(("t_max", "braking"), "a flagged solve goes to Python; a kept braking law is "
                            "not carried on in the loop (CycleState.braking_kept)"),
        "verified_stops": _only(False, "the zone of a verified stop comes from its dense verification"),
        "tracking_limit": _only(None, "the tracking monitor"),
        "rest_speed_limit": _only(None, "the rest monitor"),
        "human_speed_max": _only(None, "the human-speed monitor"),
        "human_speed_window": _any(_IDLE),
        "human_speed_memory": _any(_IDLE),
        "human_noise_factor": _any(_IDLE),
        "planning": _only("in_cycle", "the stops planned ahead of time (a worker, outside the loop)"),
        "plan_spacing": _any("used only when the stops are planned ahead, which the loop refuses"),
        "plan_horizon": _any("used only when the stops are planned ahead, which the loop refuses"),
        "watchdog_periods": _any("the loop calls at every period: its clock never jumps"),
        "rest_in_period": _only("stop", "the command of a stop's last period"),
        "extrapolated_cycles": _any("the loop calls at every period: its clock never jumps"),
        "budget": _any("counted by the latency measures, not by the cycle"),
    },
    "SeparationParameters": {
        "reaction_time": _any(_NUMBER),
        "human_speed": _any(_NUMBER),
        "xi": _any(_NUMBER),
        "speed_model": _one_of(("constant", "iso13855"), "the loop takes its code (human_separation)"),
    },
    "SolverSettings": {
        "w0": _any("only whether w1 > w0 matters to the exact solver, which the loop reads"),
        "w1": _any("only whether w1 > w0 matters to the exact solver, which the loop reads"),
        "t_min": _any(_NUMBER),
        "t_max": _any(_NUMBER),
    },
    "SimulationOptions": {
        "time_cap": _any(_PYTHON),
        "ideal_tracking": _only(False, "ideal tracking (no plant)"),
        "plant_robot": _any("the plant's own compiled chain is checked apart"),
        "gains": _any("checked field by field (ControllerGains)"),
        "verify_stops": _any("after the run"),
        "record": _any("the loop writes the time series"),
        "optimal_reference_every": _any(_NUMBER),
        "drive_limit": _any("prepared a chunk ahead, in cycle order"),
        "measurement_filter": _only(None, "a measurement filter (what the supervisor measures is computed at run "
                                    "time)"),
        "compiled": _one_of((None, True), "the reference path was asked for"),
        "plant_kernels": _one_of((None, True), "the compiled loop steps the compiled plant"),
        "validity_tracking_limit": _any("read after the run, by the validity verdict"),
    },
    "ControllerGains": {
        "kp": _any(_NUMBER),
        "kd": _any(_NUMBER),
    },
}


def field_refusal(obj) -> str:
    """'' when every field of the settings object ``obj`` has a value :data:`COMPILED` lists,
    else why not (an unlisted class, an unclassified field, or a value the loop does not implement)."""
    return _field_refusal(obj, COMPILED, "compiled cycle")


def refusal(sup, options, plant, ctrl) -> str:
    """Why the compiled cycle does not implement this run ('' when it does); see the module."""
    from safestop.paths.quintic_path import QuinticPath
    from safestop.stops.solvers import ExactSolver

    s = sup.settings
    for obj in (s, s.separation, options, options.gains):
        why = field_refusal(obj)
        if why:
            return why
    if type(sup.solver) is not ExactSolver:
        return f"solver {getattr(sup.solver, 'name', type(sup.solver).__name__)!r} (only the exact solver is compiled)"
    why = field_refusal(sup.solver.settings)
    if why:
        return why
    if getattr(sup.planner.constraints, "commands", None) is not None:
        return "command-rate limits (the executable set's 1 kHz command check runs in Python)"
    if getattr(sup.planner.constraints, "robust", False):
        return "robust constraints (the loop's tests read the nominal path tables and torques)"
    if sup.planner.name not in ("path_consistent", "quintic"):
        return f"approach {sup.planner.name!r} (approaches (1) and (2) are compiled)"
    if type(sup.path) is not QuinticPath:
        return f"path type {type(sup.path).__name__} (the compiled loop evaluates QuinticPath's quintic segments)"
    if sup.chain is None or (sup.planner.name == "quintic" and getattr(sup.planner, "chain", None) is None):
        return "no compiled kinematic chain for this robot"
    if sup.reference is not None and sup.reference.name != "time_optimal":
        return f"reference planner {sup.reference.name!r}"
    if getattr(plant, "chain", None) is None or getattr(ctrl, "chain", None) is None:
        return "no compiled plant or controller for this robot"
    return ""
