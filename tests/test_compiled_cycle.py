"""The compiled cycle runs the same simulation as the Python cycle, to round-off and event by event.

Each run is simulated twice on the same (compiled) plant and controller: once with the
uneventful cycles in :func:`safestop.simulation.compiled_cycle.run_cycles` (``compiled=None``)
and once with every cycle through ``Supervisor.update`` (``compiled=False``). The recorded
state trajectories must agree to 1e-12 and the stop events (state sequence, reasons, stop
counts) exactly. The seeds go through stops, resumes and, with lost human data, fail-safe
stops. Approach (3) is not compiled: its runs must say so and still match.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from safestop.config import default_config
from safestop.factory import (
    make_constraints,
    make_generator,
    make_human,
    make_options,
    make_robot,
    make_solver_from,
    make_supervisor_settings,
)
from safestop.faults.catalogue import World, get_fault
from safestop.paths.path_dynamics import PathDynamics
from safestop.robot.bundled import load_robot
from safestop.simulation import compiled_cycle as cc
from safestop.simulation.run import simulate
from safestop.stops.planners import default_chain
from safestop.supervisor.supervisor import STATE_CODES, State

pytestmark = pytest.mark.skipif(not cc.available(), reason="the compiled cycle needs Numba")

CFG = default_config()
ROBOT = make_robot(CFG)
GEN = make_generator(CFG, ROBOT)
CHAIN = default_chain(ROBOT)
SEEDS = (0, 1, 2, 3, 4, 5)
#: Approach (3) takes the reference path in both runs (it is not compiled): one short run shows
#: that it says so; longer ones would repeat the same code.
REFERENCE_SEED = 0
# Floats of the recorded series that must agree to 1e-12 (the plant's state and everything the
# supervisor computed); solve_us is a timing.
STATE_KEYS = ("q", "qd", "q_ref", "qd_ref", "tau", "gamma", "t_s", "r_sz", "s_h", "margin", "distance",
              "clearance")
_PD: dict[int, PathDynamics] = {}


def _pd(seed: int):
    if seed not in _PD:
        _PD[seed] = PathDynamics(ROBOT, GEN.sample(seed).path, chain=CHAIN)
    return _PD[seed]


def _run(seed: int, approach: str, constraints: str, compiled: bool | None, time_cap: float, injection=None,
         **option_changes):
    opts = make_options(CFG)
    opts.time_cap = time_cap
    opts.record = True
    opts.compiled = compiled
    opts.plant_kernels = True  # the same plant and controller arithmetic on both paths
    for k, v in option_changes.items():
        setattr(opts, k, v)
    human = make_human(CFG)
    human_filter = None
    solver = make_solver_from(CFG)
    if injection is not None:
        human = injection.human or human
        human_filter = injection.human_filter
        opts.drive_limit = injection.drive_limit
        if injection.mass_scale != 1.0:
            opts.plant_robot = load_robot("panda", mass_scale=injection.mass_scale)
    pd = _pd(seed)
    return simulate(ROBOT, pd.path, make_constraints(CFG, ROBOT, constraints), approach, solver, human=human,
                    settings=make_supervisor_settings(CFG), options=opts, pd=pd, chain=CHAIN,
                    human_filter=human_filter)


def _assert_same_run(a, b) -> None:
    sa, sb = a.series, b.series
    assert np.array_equal(sa["state"], sb["state"]), "state sequence"
    assert list(sa["reason"]) == list(sb["reason"]), "reasons"
    assert np.array_equal(sa["flagged"], sb["flagged"])
    for key in STATE_KEYS:
        x, y = np.asarray(sa[key], float), np.asarray(sb[key], float)
        assert x.shape == y.shape, key
        assert np.array_equal(np.isnan(x), np.isnan(y)), key
        fin = np.isfinite(x)
        if fin.any():
            assert np.max(np.abs(x[fin] - y[fin])) <= 1e-12, key
    assert a.stop_reasons == b.stop_reasons
    for key, want in b.summary.items():
        if key in ("wall_seconds", "verify_seconds", "median_solve_us", "compiled_cycles", "cycle_path"):
            continue
        have = a.summary[key]
        if isinstance(want, float) and math.isnan(want):
            assert isinstance(have, float) and math.isnan(have), key
        elif isinstance(want, float):
            assert have == pytest.approx(want, rel=1e-12, abs=1e-12), key
        else:
            assert have == want, key


@pytest.mark.parametrize("constraints", ["paper", "franka"])
@pytest.mark.parametrize("approach", ["path_consistent", "quintic", "time_optimal"])
def test_compiled_and_python_cycles_give_the_same_runs(approach, constraints):
    stops = resumes = 0
    if approach == "time_optimal":
        # Not compiled: both runs take the reference path, so one short run of each says so (the
        # runs themselves are the same code; the other approaches' runs compare two codes).
        a = _run(REFERENCE_SEED, approach, constraints, None, 1.0)
        b = _run(REFERENCE_SEED, approach, constraints, False, 1.0)
        assert a.summary["cycle_path"].startswith("reference (approach 'time_optimal'")
        assert a.summary["compiled_cycles"] == 0
        _assert_same_run(a, b)
        return
    for seed in SEEDS:
        a = _run(seed, approach, constraints, None, 6.0)
        b = _run(seed, approach, constraints, False, 6.0)
        assert a.summary["cycle_path"] == "compiled"
        # Nearly all cycles ran compiled (the others: decisions and the timed samples).
        assert a.summary["compiled_cycles"] > 0.9 * a.summary["cycles"]
        _assert_same_run(a, b)
        states = b.series["state"]
        stops += b.summary["r_stops"]
        resumes += int(np.count_nonzero((states[1:] == 4) & (states[:-1] == 3)))
    assert stops > 0 and resumes > 0  # the seeds go through stops and resumes


@pytest.mark.parametrize("approach", ["path_consistent", "quintic"])
@pytest.mark.parametrize("fault", ["dropout_50ms", "latency_15ms", "noise_1cm", "drives_60", "mass_+10"])
def test_the_compiled_cycle_takes_the_fault_hooks_and_fail_safe_stops(approach, fault):
    world = World(CFG, ROBOT, make_human(CFG))
    results = [_run(seed, approach, "paper", compiled, 6.0, injection=get_fault(fault).inject(world))
               for seed in (0, 1) for compiled in (None, False)]
    for a, b in zip(results[::2], results[1::2]):
        assert a.summary["cycle_path"] == "compiled"
        _assert_same_run(a, b)
    if fault == "dropout_50ms":
        assert sum(b.summary["stops_fail_safe"] for b in results[1::2]) > 0



def test_the_injected_count_covers_the_simulated_cycles_only():
    # The compiled loop's observations are prepared a chunk ahead, so the filter also sees cycles
    # beyond the end of a run that completes; the simulation counts only the cycles it ran.
    world = World(CFG, ROBOT, make_human(CFG))
    runs = [_run(0, "path_consistent", "paper", compiled, 60.0, injection=get_fault("latency_15ms").inject(world))
            for compiled in (None, False)]
    for r in runs:
        assert r.summary["completed"]
        assert r.summary["human_filter_cycles"] == r.summary["cycles"]  # a constant latency: every cycle
    assert runs[0].summary["cycle_path"] == "compiled"

def test_a_measurement_filter_falls_back_to_the_python_cycle_and_says_why():
    world = World(CFG, ROBOT, make_human(CFG))
    inj = get_fault("tracking_offset").inject(world)
    res = _run(0, "path_consistent", "paper", None, 1.0, measurement_filter=inj.measurement_filter)
    assert res.summary["compiled_cycles"] == 0
    assert "measurement filter" in res.summary["cycle_path"]
    with pytest.raises(ValueError, match="measurement filter"):
        _run(0, "path_consistent", "paper", True, 1.0, measurement_filter=inj.measurement_filter)


def test_a_faulty_solver_falls_back_to_the_python_cycle():
    from safestop.faults.solver import FaultySolver

    opts = dataclasses.replace(make_options(CFG), time_cap=0.5, record=False)
    pd = _pd(0)
    res = simulate(ROBOT, pd.path, make_constraints(CFG, ROBOT, "paper"), "path_consistent",
                   FaultySolver(make_solver_from(CFG), "nan", every=100), human=make_human(CFG),
                   settings=make_supervisor_settings(CFG), options=opts, pd=pd, chain=CHAIN)
    assert res.summary["compiled_cycles"] == 0 and "solver" in res.summary["cycle_path"]
    assert res.summary["solver_faults"] > 0


def test_the_reference_configuration_runs_every_cycle_in_python_on_pinocchio():
    cfg = CFG.model_copy(update={"simulation": CFG.simulation.model_copy(update={"cycle": "reference"})})
    opts = make_options(cfg)
    assert opts.compiled is False and opts.plant_kernels is False
    assert make_options(CFG).compiled is None


def test_a_study_run_twice_gives_the_same_rows_apart_from_timings(tmp_path):
    from safestop.config import parse_config
    from safestop.study.runner import run_study

    d = CFG.model_dump(mode="json")
    d["study"].update(n_simulations=2, approaches=["path_consistent", "quintic"], constraint_sets=["paper", "franka"])
    d["simulation"]["time_cap"] = 8.0
    cfg = parse_config(d)
    timings = {"wall_seconds", "verify_seconds", "median_solve_us"}

    def rows(folder):
        got = run_study(cfg, tmp_path / folder, workers=2, progress=False)
        return sorted(({k: v for k, v in r.items() if k not in timings} for r in got),
                      key=lambda r: (r["seed"], r["approach"], r["constraints"]))

    first, second = rows("a"), rows("b")
    assert len(first) == 8 and all(r["cycle_path"] == "compiled" for r in first)
    assert first == second or [
        {k for k in a if not (a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]))} for a, b in zip(first, second)
    ] == [set()] * 8


def test_a_scalar_drive_limit_runs_compiled_as_on_the_python_cycle():
    # The controller broadcasts a scalar limit to every joint; the compiled loop must too.
    runs = [_run(0, "path_consistent", "paper", compiled, 2.0, drive_limit=lambda t: 30.0)
            for compiled in (None, False)]
    assert runs[0].summary["cycle_path"] == "compiled"
    _assert_same_run(*runs)
    assert runs[1].summary["saturated_cycles"] > 0  # the limit binds


@pytest.mark.parametrize("approach", ["path_consistent", "quintic"])
def test_a_repeated_resume_check_reuses_the_last_search_and_changes_nothing(approach, monkeypatch):
    # Held at rest, the robot's resume check has the same inputs every cycle; the loop takes its
    # search (and approach (2)'s swept distance) from the last check. The run must be the Python
    # cycle's, which searches every time, and the reuse must have happened.
    loops = []
    init = cc.CompiledCycle.__init__

    def spy(self, *args, **kwargs):
        init(self, *args, **kwargs)
        loops.append(self)

    monkeypatch.setattr(cc.CompiledCycle, "__init__", spy)
    a = _run(1, approach, "franka", None, 20.0)
    monkeypatch.undo()
    b = _run(1, approach, "franka", False, 20.0)
    _assert_same_run(a, b)
    stopped = int(np.sum(a.series["state"] == STATE_CODES[State.STOPPED]))
    assert len(loops) == 1
    assert stopped > 100
    # Every held cycle but the first two of each stay at rest repeats (a few more miss at the
    # loop's returns to Python).
    assert 0.5 * stopped < loops[0].repeated_checks < stopped


def test_a_cycle_the_loop_gives_back_goes_to_python_without_calling_the_loop_again(monkeypatch):
    # A call that ends on a cycle needing a decision gives that cycle to Python; calling the
    # loop on it again would repeat its check only to give it back. Every call must start on a
    # cycle no earlier call gave back, and the run must be the Python cycle's.
    calls = []
    run = cc.CompiledCycle.run

    def spy(self, k0, k_end, cs):
        k, needs_python = run(self, k0, k_end, cs)
        calls.append((k0, k, needs_python))
        return k, needs_python

    monkeypatch.setattr(cc.CompiledCycle, "run", spy)
    a = _run(1, "quintic", "franka", None, 10.0)
    monkeypatch.undo()
    b = _run(1, "quintic", "franka", False, 10.0)
    _assert_same_run(a, b)
    given_back = {k for _, k, needs_python in calls if needs_python}
    assert len(given_back) > 10  # stops, rests and resumes: many decisions
    assert not given_back & {k0 for k0, _, _ in calls}


# --- the other robots and the branches the study does not take --------------------------------
def _run_variant(robot, seed: int, approach: str, constraints: str, compiled: bool | None, time_cap: float,
                 settings=None, solver_settings=None):
    """One run of ``robot`` with the study's configuration apart from ``settings`` / ``solver_settings``."""
    from safestop.stops.solvers import ExactSolver

    opts = make_options(CFG)
    opts.time_cap, opts.record, opts.compiled, opts.plant_kernels = time_cap, True, compiled, True
    solver = make_solver_from(CFG)
    if solver_settings is not None:
        solver = ExactSolver(solver_settings, n_grid=solver.grid.size, tol=solver.tol)
    chain = default_chain(robot)
    path = make_generator(CFG, robot).sample(seed).path
    pd = PathDynamics(robot, path, chain=chain)
    return simulate(robot, path, make_constraints(CFG, robot, constraints), approach, solver, human=make_human(CFG),
                    settings=settings or make_supervisor_settings(CFG), options=opts, pd=pd, chain=chain)


def _both(*args, compiled_share: float = 0.5, **kwargs):
    a = _run_variant(*args[:4], None, *args[4:], **kwargs)
    b = _run_variant(*args[:4], False, *args[4:], **kwargs)
    assert a.summary["cycle_path"] == "compiled", a.summary["cycle_path"]
    assert a.summary["compiled_cycles"] > compiled_share * a.summary["cycles"]
    _assert_same_run(a, b)
    return b


def _resumes(run) -> np.ndarray:
    """The cycles at which the robot resumes (a stop and a resume may fall in one cycle)."""
    s = run.series["state"]
    return np.nonzero((s[1:] == STATE_CODES[State.RESUMING]) & (s[:-1] != STATE_CODES[State.RESUMING]))[0] + 1


@pytest.mark.parametrize("name", ["ur5", "xarm7"])
@pytest.mark.parametrize("approach", ["path_consistent", "quintic"])
def test_the_compiled_cycle_gives_the_python_runs_on_the_other_bundled_robots(name, approach):
    robot = load_robot(name)
    run = _both(robot, 1, approach, "franka" if name != "xarm7" else "paper", 6.0)
    assert run.summary["r_stops"] > 0


def test_the_compiled_cycle_keeps_a_feasible_longer_t_prev_when_w1_exceeds_w0():
    from safestop.stops.solvers import SolverSettings

    # t_max = 0.3 s: t_s,prev starts there, and a t_s that stays there lets the robot move.
    base = dataclasses.replace(make_solver_from(CFG).settings, t_max=0.3)
    sticky = dataclasses.replace(base, w0=0.1, w1=1.0)
    runs = {w: _both(ROBOT, 1, "quintic", "franka", 4.0, solver_settings=s) for w, s in (("w1>w0", sticky),
                                                                                        ("w0>w1", base))}
    assert isinstance(sticky, SolverSettings) and sticky.w1 > sticky.w0

    def repeats(run):
        # Consecutive checks on the nominal law with the same t_s: w1 > w0 keeps t_s,prev while it is feasible.
        ts = run.series["t_s"][run.series["state"] == STATE_CODES[State.MOVING]]  # checked every cycle
        assert ts.size > 100
        return float(np.mean(ts[1:] == ts[:-1]))

    assert repeats(runs["w1>w0"]) > 0.5 > repeats(runs["w0>w1"])


def test_the_compiled_cycle_gives_the_python_runs_with_the_capsule_speed_bound():
    robot = load_robot("panda", cap_speed="capsule")
    assert robot.cap_speed == "capsule"
    run = _both(robot, 1, "quintic", "franka", 4.0)
    assert run.summary["r_stops"] > 0


@pytest.mark.parametrize("change", [{"resume_hysteresis": 0.05}, {"resume_dwell": 0.03}])
def test_the_compiled_cycle_gives_the_python_runs_with_a_resume_hysteresis_or_dwell(change):
    settings = dataclasses.replace(make_supervisor_settings(CFG), **change)
    run = _both(ROBOT, 1, "path_consistent", "franka", 8.0, settings=settings)
    plain = _run_variant(ROBOT, 1, "path_consistent", "franka", False, 8.0)
    mine, before = _resumes(run), _resumes(plain)
    assert mine.size > 0
    # The branch changes the run: the first resume that moves, moves later (the robot rests longer).
    n = min(mine.size, before.size)
    differ = np.nonzero(mine[:n] != before[:n])[0]
    assert differ.size > 0 and mine[differ[0]] > before[differ[0]]
    stopped = STATE_CODES[State.STOPPED]
    assert np.sum(run.series["state"] == stopped) > np.sum(plain.series["state"] == stopped)


def test_the_compiled_cycle_gives_the_python_runs_with_the_braking_fallback_and_the_monitors_off():
    settings = dataclasses.replace(make_supervisor_settings(CFG), fallback="braking")
    assert settings.tracking_limit is None and settings.rest_speed_limit is None and settings.human_speed_max is None
    # A t_max below many checks' first feasible t_s: those solves are flagged and the fallback plans braking.
    solver_settings = dataclasses.replace(make_solver_from(CFG).settings, t_max=0.12)
    # (The braking law is kept, in Python, until the robot rests: fewer cycles run compiled.)
    run = _both(ROBOT, 1, "path_consistent", "franka", 6.0, settings=settings, solver_settings=solver_settings,
                compiled_share=0.2)
    assert run.summary["infeasible_cycles"] > 0 and run.summary["fallback_braking"] > 0
    assert run.summary["fallback_stops"] > 0 and _resumes(run).size > 0  # executed, and resumed after it


def test_the_compiled_cycle_gives_the_python_runs_with_iso_13855_approach_speeds():
    sep = dataclasses.replace(make_supervisor_settings(CFG).separation, speed_model="iso13855")
    settings = dataclasses.replace(make_supervisor_settings(CFG), separation=sep)
    run = _both(ROBOT, 1, "path_consistent", "franka", 6.0, settings=settings)
    sr = run.series
    # Every cycle on the law runs a check (a danger's cycle is reacting already).
    moving = np.isin(sr["state"], [STATE_CODES[State.MOVING], STATE_CODES[State.RESUMING]])
    assert moving.sum() > 1000 and run.summary["r_stops"] > 0
    # ISO 13855 written out (fresh data: no age term): 2.0 m/s up to 0.5 m, else 1.6 m/s and >= 0.5 m.
    time = 0.005 + sr["t_s"][moving]
    want = np.where(2.0 * time <= 0.5, 2.0 * time, np.maximum(1.6 * time, 0.5))
    assert np.max(np.abs(sr["s_h"][moving] - want)) <= 1e-12
