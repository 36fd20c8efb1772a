"""The supervisor's compiled ordinary cycle gives the Python cycle's results, bit for bit.

Two supervisors of the same robot, path and settings, one with the fast path
(``fast_cycle=True``, the default) and one without, get the same inputs cycle by cycle: the
walking person of the default configuration (who comes close enough for stops and resumes),
and bad data, late calls and a tracking fault at chosen cycles. Every cycle's command and
diagnostics must have the same bits, and the counters the same values. The reference is the
Python cycle (the supervisor as it runs without the fast path), not the kernel's own code.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from safestop.numba_support import optional_njit
from safestop.separation import SeparationParameters
from safestop.supervisor import HumanObservation, State, Supervisor, SupervisorSettings
from safestop.supervisor import fast_cycle as fc
from safestop.supervisor.causes import StopCause

pytestmark = pytest.mark.skipif(optional_njit() is None, reason="the fast path needs Numba")

PERIOD = 1e-3


@pytest.fixture(scope="module")
def world():
    """The default configuration's generator and walking person."""
    from safestop.config import default_config
    from safestop.factory import make_generator, make_human

    cfg = default_config()
    return cfg, make_generator, make_human(cfg)


def _pair(world, robot="panda", approach="path_consistent", seed=0, constraints="paper", **supervisor_settings):
    """The same supervisor twice: with the fast path and without (the planning inline, reproducible)."""
    from safestop.factory import make_constraints, make_supervisor
    from safestop.robot.bundled import load_robot

    cfg, make_generator, _ = world
    model = load_robot(robot)
    path = make_generator(cfg, model).sample(seed).path
    cs = make_constraints(cfg, model, constraints)
    out = []
    for fast in (True, False):
        sup = make_supervisor(model, path, cs, approach=approach, config=cfg, worker="inline", fast_cycle=fast)
        if supervisor_settings:  # (the settings are read at construction: build it again with them)
            s = dataclasses.replace(sup.settings, **supervisor_settings)
            sup.close()
            sup = Supervisor(sup.pd, sup.planner, sup.solver, s, worker="inline", fast_cycle=fast)
        out.append(sup)
    assert out[0].fast_cycle_refusal == "", out[0].fast_cycle_refusal
    assert out[1].fast_cycle_refusal.startswith("switched off")
    return out


def _bits(x) -> bytes:
    return np.asarray(x, dtype=float).tobytes()


def _same_output(a, b, k: int) -> None:
    """Command and diagnostics of one cycle: the same bits (NaN and the sign of zero included)."""
    for name in ("q", "qd", "qdd", "gamma"):
        assert _bits(getattr(a.command, name)) == _bits(getattr(b.command, name)), (k, "command", name)
    for f in dataclasses.fields(a.diagnostics):
        x, y = getattr(a.diagnostics, f.name), getattr(b.diagnostics, f.name)
        if isinstance(x, (float, np.ndarray)) or isinstance(y, (float, np.ndarray)):
            assert _bits(x) == _bits(y), (k, f.name, x, y)
        else:
            assert x == y and type(x) is type(y), (k, f.name, x, y)


def _counters(sup) -> dict:
    c = sup.counters()
    del c["verify_seconds"]  # (wall time)
    return {**c, "stops": sup.n_stops, "late": sup.n_late_plans, "flagged": sup.n_flagged,
            "speed_checks": sup.n_speed_checks, "checks": sup._n_checks, "fault": sup.fault.text,
            "starts": [s.t_start for s in sup.stops], "human_speed": _bits(sup.human_speed)}


#: What can go wrong in a cycle's inputs, as a function of (t, observation, q) -> the same, changed.
def _nan_human(t, obs, q):
    a = obs.a.copy()
    a[0, 1] = math.nan
    return t, HumanObservation(a, obs.b, obs.radius, obs.stamp), q


def _stale(t, obs, q):
    return t, HumanObservation(obs.a, obs.b, obs.radius, t - 0.05), q


def _future(t, obs, q):
    return t, HumanObservation(obs.a, obs.b, obs.radius, t + 0.01), q


def _missing(t, obs, q):
    return t, None, q


def _negative_radius(t, obs, q):
    r = obs.radius.copy()
    r[-1] = -0.1
    return t, HumanObservation(obs.a, obs.b, r, obs.stamp), q


def _huge_human(t, obs, q):
    a = obs.a.copy()
    a[0, 0] = 1e200  # finite, but the Python cycle's sum of the data may overflow: the fast path leaves it
    return t, HumanObservation(a, obs.b, obs.radius, obs.stamp), q


def _nan_q(t, obs, q):
    q = q.copy()
    q[1] = math.nan
    return t, obs, q


def _list_q(t, obs, q):
    return t, obs, list(q)


def _tracking(t, obs, q):
    return t, obs, q + 0.05


def _creep(t, obs, q):
    return t, obs, q + 0.005  # 5 rad/s for a cycle: above rest_speed_limit, within tracking_limit


def _numpy_time(t, obs, q):
    return np.float64(t), obs, q


def _malformed(t, obs, q):
    return t, HumanObservation(obs.a[:, :2], obs.b[:, :2], obs.radius, obs.stamp), q


def _nan_q_and_malformed_human(t, obs, q):
    # Both at once: the robot's state is reported first, as the Python cycle does.
    return _malformed(*_nan_q(t, obs, q))


def _strided(t, obs, q):
    qq = np.empty(2 * q.shape[0])
    qq[::2] = q
    a = np.asfortranarray(obs.a)
    return t, HumanObservation(a, obs.b, obs.radius, obs.stamp), qq[::2]


FAULTS = {f.__name__[1:]: f for f in (_nan_human, _stale, _future, _missing, _negative_radius, _huge_human, _nan_q,
                                        _list_q, _tracking, _creep, _numpy_time, _malformed,
                                        _nan_q_and_malformed_human, _strided)}
#: Faults of the clock: the call comes this many periods late (a jump), or at the same time again.
LATE, REPEAT = "late", "repeat"


def _drive(pair, person, n: int, events: dict | None = None, qd: bool = False) -> list:
    """Run both supervisors ``n`` cycles with ideal tracking (each measures its own last command);
    ``events`` maps a cycle to a fault of :data:`FAULTS`, :data:`LATE` or :data:`REPEAT`, or
    ``"reset"`` (an operator's acknowledgement of a latched fault). Returns the fast side's states."""
    events = events or {}
    qs = [np.asarray(s.path.q(0.0), dtype=float) for s in pair]
    t_shift = 0.0
    states = []
    for k in range(n):
        ev = events.get(k)
        if ev == LATE:
            t_shift += 4 * PERIOD
        t = k * PERIOD + t_shift
        if ev == REPEAT:
            t -= PERIOD
            t_shift -= PERIOD
        h = person.ssls(t)
        outs = []
        for sup, q in zip(pair, qs, strict=True):
            if ev == "reset":
                sup.reset_faults()
            tt, obs, qq = t, HumanObservation(h.a, h.b, h.radius, t), q
            if ev in FAULTS:
                tt, obs, qq = FAULTS[ev](tt, obs, qq)
            outs.append(sup.update(tt, obs, qq, np.zeros_like(q) if qd else None))
        _same_output(outs[0], outs[1], k)
        qs = [o.command.q for o in outs]
        states.append(outs[0].diagnostics.state)
        if outs[0].diagnostics.state is State.DONE:
            break
    assert _counters(pair[0]) == _counters(pair[1])
    return states


def _stops_and_resumes(states) -> tuple[int, int]:
    s = [x.value for x in states]
    stops = sum(a != "reacting" and b == "reacting" for a, b in zip(s, s[1:]))
    resumes = sum(a == "stopped" and b == "resuming" for a, b in zip(s, s[1:]))
    return stops, resumes


@pytest.mark.parametrize(("robot", "approach", "seed"), [
    ("panda", "path_consistent", 0), ("panda", "quintic", 1), ("ur5", "path_consistent", 2), ("xarm7", "quintic", 0),
    ("panda", "time_optimal", 0), ("ur5", "time_optimal", 1),
])
def test_the_fast_path_gives_the_python_cycles_results_through_stops_and_resumes(world, robot, approach, seed):
    pair = _pair(world, robot, approach, seed)
    try:
        states = _drive(pair, world[2], 6000)
        f = pair[0]._fast
        moving = sum(s in (State.MOVING, State.RESUMING) for s in states)
        assert f.n_cycles > 0.9 * moving  # most cycles of the motion ran compiled ...
        braking = sum(s in (State.REACTING, State.STOPPING) for s in states)
        # ... and of the stops (but the cycle that commits and the one that comes to rest) ...
        assert f.n_brake_cycles > 0.75 * braking
        at_rest = sum(s is State.STOPPED for s in states)
        assert f.n_rest_cycles > 0.75 * at_rest  # ... and at rest (but the cycles that resume)
        stops, resumes = _stops_and_resumes(states)
        assert stops > 0 and resumes > 0  # ... through stops and resumes
        # The decisions to stop and to resume were made after the compiled call, in the cycle's
        # time: of those, a few went to the Python cycle (which takes the call's check).
        assert f.n_decisions > 0.75 * stops and f.n_resumes > 0.75 * resumes
    finally:
        for s in pair:
            s.close()


def test_bad_data_late_calls_and_a_tracking_fault_give_the_python_cycles_results(world):
    pair = _pair(world, "panda", "path_consistent", 0)
    try:
        start = 1500  # moving by then
        events = {start + 40 * i: name for i, name in enumerate(FAULTS)}
        events.update({start + 700: LATE, start + 760: REPEAT, start + 900: "tracking", start + 1300: "reset"})
        _drive(pair, world[2], start + 2500, events)
        f = pair[0]._fast
        assert f.n_python[fc.HUMAN_DATA] > 0 and f.n_python[fc.TRACKING] > 0 and f.n_python[fc.ROBOT_STATE] > 0
        assert pair[0].n_tracking_faults == 1
    finally:
        for s in pair:
            s.close()


def test_an_arm_that_moves_at_rest_latches_the_rest_fault_as_the_python_cycle_does(world):
    # The rest monitor of the compiled cycle at rest: a joint speed above rest_speed_limit (but a
    # position within tracking_limit, so that only the rest monitor can see it) latches a rest fault.
    first = _pair(world, "panda", "path_consistent", 0)
    try:
        states = _drive(first, world[2], 6000)
    finally:
        for s in first:
            s.close()
    k = next(k for k in range(len(states) - 10) if all(x is State.STOPPED for x in states[k:k + 10]))
    pair = _pair(world, "panda", "path_consistent", 0)
    try:
        _drive(pair, world[2], k + 60, {k + 5: "creep"})
        fast, python = pair
        assert fast._fast.n_rest_cycles > 0  # the rest before the creep ran compiled
        assert fast.n_rest_faults == python.n_rest_faults == 1
        assert fast.fault.cause is StopCause.REST_FAULT and fast.state is State.STOPPED
    finally:
        for s in pair:
            s.close()


@pytest.mark.parametrize("fault", ["nan_q_and_malformed_human", "nan_q", "malformed"])
def test_bad_data_while_moving_gives_the_python_cycles_cause(world, fault):
    # The faults above after the first find the robot stopped (each stops it), where the fast
    # path does not run; here each comes while it moves and the compiled call sees it first.
    pair = _pair(world, "panda", "path_consistent", 0)
    try:
        states = _drive(pair, world[2], 1520, {1500: fault})
        assert states[1499] in (State.MOVING, State.RESUMING) and states[1500] is State.REACTING
        assert sum(pair[0]._fast.n_python) > 0
    finally:
        for s in pair:
            s.close()


def test_a_measured_joint_speed_and_the_monitors_off_give_the_python_cycles_results(world):
    pair = _pair(world, "ur5", "quintic", 3, tracking_limit=None, rest_speed_limit=None, human_speed_max=None,
                 separation=SeparationParameters(speed_model="constant"))
    try:
        states = _drive(pair, world[2], 4000, qd=True)
        assert pair[0]._fast.n_cycles > 0.5 * sum(s in (State.MOVING, State.RESUMING) for s in states)
    finally:
        for s in pair:
            s.close()


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(events=st.dictionaries(st.integers(1000, 3500), st.sampled_from([*FAULTS, LATE, REPEAT, "reset"]),
                              max_size=25))
def test_any_schedule_of_faults_gives_the_python_cycles_results(world, events):
    pair = _pair(world, "panda", "quintic", 0)
    try:
        _drive(pair, world[2], 3600, events)
    finally:
        for s in pair:
            s.close()


def test_with_the_planning_process_the_moving_cycles_run_compiled(world):
    # The bit-for-bit tests plan inline; the library's default plans in a process, whose results
    # come back unpickled (arrays with their own dtype instances, for one): the fast path must run
    # on those too. Paced at the period, so that the worker keeps up as in a control loop.
    import time

    from safestop.factory import make_constraints, make_supervisor
    from safestop.robot.bundled import load_robot

    cfg, make_generator, person = world
    model = load_robot("panda")
    path = make_generator(cfg, model).sample(0).path
    sup = make_supervisor(model, path, make_constraints(cfg, model, "paper"), approach="path_consistent",
                          config=cfg, worker="process")
    try:
        q = np.asarray(path.q(0.0), dtype=float)
        moving = 0
        t0 = time.perf_counter()
        for k in range(1500):
            t = k * PERIOD
            h = person.ssls(t)
            out = sup.update(t, HumanObservation(h.a, h.b, h.radius, t), q)
            q = out.command.q
            moving += out.diagnostics.state in (State.MOVING, State.RESUMING)
            time.sleep(max(t0 + (k + 1) * PERIOD - time.perf_counter(), 0.0))
        assert moving > 500
        assert sup.n_fast_cycles > 0.5 * moving, (sup.n_fast_cycles, moving, sup._fast.n_python)
    finally:
        sup.close()


def test_the_first_call_of_a_run_is_compiled_and_gives_the_python_cycles_results(world):
    # A run starts at rest with an empty speed window: the call sizes the window and takes the
    # first sample itself (it used to leave the first cycle, cold, to Python).
    for approach in ("path_consistent", "quintic"):
        pair = _pair(world, "panda", approach, 0)
        try:
            _drive(pair, world[2], 1)
            assert pair[0].n_fast_cycles == 1 and pair[1].n_fast_cycles == 0
            _drive(pair, world[2], 50)  # (and the cycles after it, the same again from the start)
        finally:
            for s in pair:
                s.close()


class _Far:
    """A person far from the robot: a run without stops, to the end of its path."""

    def ssls(self, t):
        a = np.array([[8.0, 8.0, 0.9], [8.0, 8.0, 1.55]])
        return type("SSLs", (), {"a": a, "b": a + [0.0, 0.0, 0.5], "radius": np.array([0.2, 0.12])})


def test_the_cycle_that_reaches_the_paths_end_reads_no_stop(world, monkeypatch):
    # With the planning process, a planned stop is read from its bytes when first read. The cycle that
    # reaches the end runs in Python and reports the last check, with its stop: the cycles
    # before it read that stop already, so that this cycle does not pay for it.
    import time

    from safestop.factory import make_constraints, make_supervisor
    from safestop.robot.bundled import load_robot
    from safestop.supervisor import wire

    cfg, make_generator, _ = world
    model = load_robot("panda")
    path = make_generator(cfg, model).sample(0).path
    sup = make_supervisor(model, path, make_constraints(cfg, model, "paper"), config=cfg, worker="process")
    calls = []
    real = wire.read_stop
    monkeypatch.setattr(wire, "read_stop", lambda *a: calls.append(1) or real(*a))
    try:
        q = np.asarray(path.q(0.0), dtype=float)
        person = _Far()
        t0 = time.perf_counter()
        for k in range(30000):  # (t_n = 10 s, and the rests of any late plan)
            t = k * PERIOD
            h = person.ssls(t)
            n_before = len(calls)
            out = sup.update(t, HumanObservation(h.a, h.b, h.radius, t), q)
            q = out.command.q
            if out.diagnostics.state is State.DONE:
                break
            # The person is far: the only stops a run may make come from a planning process that fell
            # behind on a loaded machine (a fail-safe stop, then a rest and a resume).
            assert out.diagnostics.cause in (StopCause.NONE, StopCause.PLANNING_LATE), out.diagnostics
            time.sleep(max(t0 + (k + 1) * PERIOD - time.perf_counter(), 0.0))
        assert out.diagnostics.state is State.DONE
        assert len(calls) == n_before, "the cycle that reached the end read a stop"
        assert calls  # (the process worker's stops do come pickled)
        assert np.array_equal(out.command.q, path.q(1.0)) and np.array_equal(out.command.qd, np.zeros(model.nq))
        assert sup.n_fast_cycles > 0.9 * k
    finally:
        sup.close()


# --- deny by default ------------------------------------------------------------------------
def test_every_field_of_the_settings_is_classified_for_the_fast_path():
    for cls in (SupervisorSettings, SeparationParameters):
        fields = {f.name for f in dataclasses.fields(cls)}
        assert fields == set(fc.SUPPORTED[cls.__name__]), cls.__name__


def test_a_new_setting_planning_in_the_cycle_and_a_subclass_run_every_cycle_in_python(panda, path_dynamics):
    from safestop.stops import ExactSolver, constraint_set, make_planner

    planner = make_planner("path_consistent", path_dynamics, constraint_set("paper", panda))
    new = dataclasses.make_dataclass("SupervisorSettings", [("new_knob", float, 0.0)], bases=(SupervisorSettings,),
                                     frozen=True)
    sup = Supervisor(path_dynamics, planner, ExactSolver(), new(), worker="inline")
    assert sup.fast_cycle_refusal == "SupervisorSettings.new_knob is not classified for the supervisor's fast path"
    assert sup._fast is None
    sup.close()
    sup = Supervisor(path_dynamics, planner, ExactSolver(), SupervisorSettings(planning="in_cycle"))
    assert "planning" in sup.fast_cycle_refusal and sup._fast is None

    class Mine(Supervisor):
        pass

    sup = Mine(path_dynamics, planner, ExactSolver(), SupervisorSettings(), worker="inline")
    assert "subclass" in sup.fast_cycle_refusal and sup._fast is None
    sup.close()
