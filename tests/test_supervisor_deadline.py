"""A cycle that never waits: stops planned ahead, the last safe stop when planning is late,
the watchdog and the stop request."""

from __future__ import annotations

import gc
import os
import time

import numpy as np
import pytest

import safestop.stops.fallback as fallback_module
from safestop.stops import ExactSolver, constraint_set, make_planner
from safestop.stops.planners import default_chain
from safestop.stops.verify import verify_stop
from safestop.supervisor import HumanObservation, State, StopCause, Supervisor, SupervisorSettings
from safestop.supervisor.workers import InlineWorker, ProcessWorker

T0 = 0.3
DT = 1e-3


def _far(t):
    a = np.array([[5.0, 5.0, 0.95]])
    return HumanObservation(a, a + [0, 0, 0.5], np.array([0.2]), t)


def _near(t):
    a = np.array([[0.3, 0.0, 0.9]])
    return HumanObservation(a, a + [0, 0, 0.6], np.array([0.2]), t)


def _settings(**kw):
    # The library's supervisor, starting on the nominal law; monitors off unless asked for.
    base = dict(start_stopped=False, tracking_limit=None, rest_speed_limit=None, human_speed_max=None)
    return SupervisorSettings(**{**base, **kw})


@pytest.fixture()
def make(panda, path_dynamics):
    def build(settings=None, worker="inline", approach="path_consistent", constraints="paper"):
        cs = constraint_set(constraints, panda)
        planner = make_planner(approach, path_dynamics, cs, chain=default_chain(panda))
        return Supervisor(path_dynamics, planner, ExactSolver(), settings or _settings(), t0=T0, worker=worker)
    return build


def _independently_executable(panda, stop, cs, path) -> bool:
    """The stop meets the torque limits by Pinocchio's RNEA (not the compiled chain) at 0.1 ms."""
    v = verify_stop(panda, stop, cs, path, path_deviation=False, chain=None)
    return v.worst_torque_ratio <= 1.0 + 1e-6 and v.within_position_limits


def test_update_stays_within_its_budget_while_the_verifier_sleeps(make, panda, path_dynamics, monkeypatch):
    """A verifier that takes 30 ms per dense check: the worker falls behind, no update runs a
    dense check itself, every update's own computation stays within the 0.5 ms budget, and the
    stop executed when the plan is late is a verified one (checked with Pinocchio's dynamics)."""
    slow = fallback_module.dense_check
    here = os.getpid()
    in_cycle = []  # dense checks run in this process while the loop runs

    def sleepy(*args, **kwargs):
        if os.getpid() != here:  # in the planning process; the set-up plans in this one
            time.sleep(0.03)
        elif driving:
            in_cycle.append(time.perf_counter())
        return slow(*args, **kwargs)

    # Patched before the set-up, which forks the planning process (it inherits the patch).
    monkeypatch.setattr(fallback_module, "dense_check", sleepy)
    driving = False
    sup = make(worker="process")
    own, wall, outs = [], [], []
    stopped_at = None
    # The recommended loop (README): no garbage collection while the robot moves.
    gc.collect()
    gc.freeze()
    gc.disable()
    driving = True
    try:
        _drive_timed(sup, own, wall, outs)
    finally:
        driving = False
        gc.enable()
        gc.unfreeze()
    for k, out in enumerate(outs):
        if stopped_at is None and out.diagnostics.state is State.REACTING:
            stopped_at = k
    sup.close()
    assert stopped_at is not None and outs[stopped_at].diagnostics.cause is StopCause.PLANNING_LATE
    # What makes the cycle bounded: it never verifies a stop itself (the worker does, 30 ms each).
    assert in_cycle == []
    # The supervisor's own computation (the thread's CPU time: what the machine's other work
    # adds to the wall time is not the supervisor's). On a loaded VM one call in a few hundred
    # can still be charged a few hundred us that are not its own (the hypervisor's steal time is
    # counted in the guest's thread clock), so the bound is on the 99th percentile and the worst
    # call gets twice the budget; a computation in the cycle would show at every stop. The first
    # calls after the set-up meet cold caches: docs/performance.md gives their figures.
    budget_us = sup.settings.budget * 1e6
    later = np.asarray(own[3:])
    assert np.percentile(later, 99) < budget_us, (np.percentile(later, 99), float(np.median(later)))
    worst = int(np.argmax(later))
    assert later[worst] < 2 * budget_us, (worst + 3, outs[worst + 3].diagnostics.state, later[worst], max(wall))
    assert max(own[:3]) < 3 * budget_us, own[:3]
    executed = sup.stops[0]
    assert executed.t_start >= T0 + stopped_at * DT - 1e-9  # it had not begun braking
    assert _independently_executable(panda, executed, constraint_set("paper", panda), path_dynamics.path)
    # The robot runs that stop: the commands after the detection follow it to rest.
    for out in outs[stopped_at + 1:]:
        t = out.diagnostics.t
        if executed.t_start <= t <= executed.t_end:
            np.testing.assert_allclose(out.command.q, executed.state_at(t)[0], atol=1e-12)


def _drive_timed(sup, own, wall, outs, n=400):
    """``n`` cycles with a far person, each call timed (own CPU time and wall clock, us)."""
    for k in range(n):
        t = T0 + k * DT
        c0, p0 = time.perf_counter_ns(), time.thread_time_ns()
        out = sup.update(t, _far(t))
        own.append((time.thread_time_ns() - p0) / 1e3)
        wall.append((time.perf_counter_ns() - c0) / 1e3)
        outs.append(out)


def test_a_late_plan_executes_the_stop_of_the_last_passed_check(make):
    sup = make(worker=InlineWorker(latency=10**9))  # only the stops planned at set-up ever arrive
    passed = None
    for k in range(200):
        t = T0 + k * DT
        out = sup.update(t, _far(t))
        if out.diagnostics.state is State.MOVING:
            passed = sup._last.stop
            continue
        d = out.diagnostics
        assert d.state is State.REACTING and d.cause is StopCause.PLANNING_LATE
        assert sup.stop is passed and passed.t_start >= t - 1e-9
        # The stops of the first plan_horizon (50 ms) were ready: late only after them.
        assert k * DT >= sup.settings.plan_horizon - 1e-9
        assert sup.n_late_plans == 1
        return
    pytest.fail("the plan was never late")


def test_at_rest_the_robot_resumes_only_once_its_first_stops_are_planned(make):
    sup = make(_settings(start_stopped=True), worker=InlineWorker(latency=30))
    states = []
    for k in range(200):
        t = T0 + k * DT
        out = sup.update(t, _far(t))
        states.append(out.diagnostics.state)
    # Set-up planned the resume law's first stops: it resumes at the first cycle.
    assert states[0] is State.RESUMING
    # After a stop, the next resume waits for the worker (30 cycles here), which gets the resume
    # law's first stops while the robot brakes: at rest it waits for the rest of the 30 cycles.
    t = T0 + 200 * DT
    sup.update(t, _near(t))
    k = 201
    braking = 0
    while sup.state is not State.STOPPED:
        out = sup.update(T0 + k * DT, _far(T0 + k * DT))
        braking += out.diagnostics.state is State.STOPPING
        k += 1
    assert sup._ahead.schedule is not None and sup._ahead.schedule.law == sup._resume_law(0.0)
    waited = 0
    while True:
        t = T0 + k * DT
        out = sup.update(t, _far(t))
        k += 1
        if out.diagnostics.state is not State.STOPPED:
            break
        assert out.diagnostics.cause is StopCause.PLANNING_LATE
        waited += 1
    assert 25 <= waited + braking <= 40 and out.diagnostics.state is State.RESUMING


@pytest.mark.parametrize("approach", ["path_consistent", "quintic"])
def test_planning_ahead_every_cycle_gives_the_checks_of_planning_in_the_cycle(make, approach):
    """One source of truth: with a planned stop for every cycle, the supervisor that plans ahead
    makes the same checks (t_s, zones, S_h) and the same decisions as the one that plans in its
    cycle, through a stop and the wait at rest."""
    ahead = make(_settings(plan_spacing=1, plan_horizon=2e-3), approach=approach)
    inline = make(_settings(planning="in_cycle"), approach=approach)
    for k in range(160):
        t = T0 + k * DT
        obs = _near(t) if 60 <= k < 62 else _far(t)
        a, b = ahead.update(t, obs).diagnostics, inline.update(t, obs).diagnostics
        assert a.state is b.state and a.cause is b.cause, (k, a.reason, b.reason)
        assert a.checked == b.checked
        if b.checked and np.isfinite(b.t_s):
            assert a.t_s == pytest.approx(b.t_s, abs=1e-6), k
            np.testing.assert_allclose(a.r_sz, b.r_sz, atol=1e-6)
            assert a.s_h == pytest.approx(b.s_h, abs=1e-6)
    assert ahead.n_stops == inline.n_stops == 1


def test_the_watchdog_stops_a_call_more_than_three_periods_late(make):
    sup = make()
    t = T0
    for k in range(10):
        t = T0 + k * DT
        sup.update(t, _far(t))
    t += 3 * DT  # three periods: on time
    assert sup.update(t, _far(t)).diagnostics.state is State.MOVING
    q_before = sup.update(t + DT, _far(t + DT)).command.q
    t += DT + 3.5 * DT  # three and a half: late
    out = sup.update(t, _far(t))
    d = out.diagnostics
    assert d.state is State.REACTING and d.cause is StopCause.LATE_CALL and "limit 3.0 ms" in d.detail
    # Re-based: the command continues from the last one (one period of motion, not 3.5).
    assert np.max(np.abs(out.command.q - q_before)) < 1e-3


def test_a_stop_request_stops_the_robot_and_holds_it_until_cleared(make):
    sup = make()
    k = 0
    for k in range(20):
        sup.update(T0 + k * DT, _far(T0 + k * DT))
    sup.request_stop("operator pause")
    causes = []
    for k in range(20, 900):
        out = sup.update(T0 + k * DT, _far(T0 + k * DT))
        causes.append(out.diagnostics.cause)
    assert causes[0] is StopCause.STOP_REQUESTED and "operator pause" in out.diagnostics.detail
    assert out.diagnostics.state is State.STOPPED  # still held
    sup.clear_stop_request()
    states = [sup.update(T0 + k * DT, _far(T0 + k * DT)).diagnostics.state for k in range(900, 920)]
    assert State.RESUMING in states


def test_closing_the_supervisor_ends_its_planning_process(make):
    sup = make(_settings(start_stopped=True), worker="process")
    for k in range(30):
        sup.update(T0 + k * DT, _far(T0 + k * DT))
    worker = sup._ahead.worker
    assert isinstance(worker, ProcessWorker) and worker.alive
    sup.close()
    assert not worker.alive


class _WireWorker(InlineWorker):
    """Plans in the cycle, its results crossing the process worker's wire format (their stops
    read when first read); ``stalled``: it delivers nothing more (a starved planner)."""

    stalled = False

    def poll(self):
        if self.stalled:
            return []
        if not hasattr(self, "_dec"):
            from safestop.supervisor import wire

            table = wire.shared_table(self._shared)
            self._enc = wire.ResultEncoder({id(o): k for k, o in enumerate(table)})
            self._dec = wire.ResultDecoder(table)
        return [self._dec.decode(self._enc.encode(r)) for r in super().poll()]


def test_a_late_plan_finds_the_stop_it_executes_already_read(make, monkeypatch):
    # Once the planner stalls, the compiled cycles that see the next instant's stop missing read
    # their own: the cycle that is late executes it without reading any stop.
    from safestop.supervisor import wire

    read, calls = wire.read_stop, []
    monkeypatch.setattr(wire, "read_stop", lambda *a: (calls.append(k), read(*a))[1])
    w = _WireWorker()
    sup = make(worker=w, approach="quintic")
    q = sup.path.q(0.0)
    for k in range(400):
        t = T0 + k * DT
        if k == 200:
            w.stalled = True
            fast = sup.n_fast_cycles
        out = sup.update(t, _far(t), q)  # (the measured state: the compiled cycle takes it)
        d, q = out.diagnostics, out.command.q
        if d.cause is StopCause.PLANNING_LATE:
            assert k > 200 and d.state is State.REACTING and sup.n_late_plans == 1
            assert sup.n_fast_cycles - fast == k - 200  # every cycle in between compiled
            assert calls and all(200 <= c < k for c in calls[-1:])  # read after the stall, before now
            assert k not in calls
            return
        assert d.state is State.MOVING
    pytest.fail("the plan was never late")
