"""The caller's clock and the person's data over time: gaps, repeats, loss, tracker rates.

Issue 29, defects 1-3: one gap in the clock used to freeze the supervisor for good; the
human-speed window counted samples instead of seconds; a loss of the person's data while
stopped did not reset that window.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from safestop.stops import ExactSolver, constraint_set, make_planner
from safestop.supervisor import HumanObservation, State, StopCause, Supervisor, SupervisorSettings
from safestop.supervisor.monitors import HumanSpeedMonitor

DT = 1e-3


def _far(t):
    a = np.array([[5.0, 5.0, 0.95]])
    return HumanObservation(a, a + [0, 0, 0.5], np.array([0.2]), t)


@pytest.fixture()
def paper_supervisor(panda, path_dynamics):
    cs = constraint_set("paper", panda)
    return Supervisor(path_dynamics, make_planner("path_consistent", path_dynamics, cs), ExactSolver(),
                      SupervisorSettings.paper(), worker="inline")


def _drive(sup, times):
    return [sup.update(t, _far(t)) for t in times]


def _max_step(outs):
    """The largest change of the commanded q between successive calls [rad]."""
    q = np.array([o.command.q for o in outs])
    return float(np.abs(np.diff(q, axis=0)).max())


def test_a_30_ms_gap_stops_the_robot_once_and_it_then_follows_real_time(paper_supervisor, path_dynamics):
    sup = paper_supervisor
    before = _drive(sup, [k * DT for k in range(101)])  # up to t = 0.1 s, moving
    assert before[-1].diagnostics.state is State.MOVING
    after_times = [0.13 + k * DT for k in range(3001)]  # a 30 ms gap, then 3 s at 1 kHz
    after = _drive(sup, after_times)
    first = after[0].diagnostics
    assert first.state is State.REACTING
    assert first.cause is StopCause.LATE_CALL and first.detail.startswith("30.0 ms since the last cycle")
    # Every later cycle reports the caller's time: the supervisor follows it.
    assert [o.diagnostics.t for o in after] == after_times
    states = [o.diagnostics.state for o in after]
    # One stop, executed to its end; the person is far, so the robot then moves on (it
    # resumes on the cycle its stop ends).
    assert sup.n_stops == 1
    assert State.STOPPING in states
    assert states[-1] is State.MOVING
    # No jump of the reference at the gap: the command continues from the last one. The
    # nominal law moves q by at most max|qd| * period per cycle.
    qd_max = max(float(np.abs(o.command.qd).max()) for o in before)
    assert _max_step([before[-1], after[0]]) <= 1.5 * qd_max * DT
    # The moving command before the gap would have gone on 30 ms further without the re-basing.
    skipped = path_dynamics.path.q(0.13 * sup.settings.nominal_rate)
    assert np.abs(after[0].command.q - skipped).max() > 10 * qd_max * DT * 0.1


def test_a_late_call_the_robot_extrapolated_is_a_stop_on_the_callers_clock(panda, path_dynamics):
    # A robot that bridges up to 19 missed cycles (a Franka): a 4 ms gap is a fail-safe stop,
    # but the motion is not re-based: the command at t is what a supervisor called at every
    # period commands at t, and braking starts t_r after the late call.
    def supervisor():
        cs = constraint_set("paper", panda)
        return Supervisor(path_dynamics, make_planner("path_consistent", path_dynamics, cs), ExactSolver(),
                          SupervisorSettings.paper(extrapolated_cycles=19), worker="inline")

    gapped, steady = supervisor(), supervisor()
    times = [k * DT for k in range(101)] + [0.104 + k * DT for k in range(10)]
    out = _drive(gapped, times)
    ref = {round(o.diagnostics.t, 6): o for o in _drive(steady, [k * DT for k in range(115)])}
    first = out[101].diagnostics
    assert first.cause is StopCause.LATE_CALL and first.state is State.REACTING
    assert first.detail.endswith("not re-based: the robot extrapolated the missed cycles")
    t_r = gapped.settings.separation.reaction_time
    for o in out[101:]:
        t = round(o.diagnostics.t, 6)
        if t <= 0.104 + t_r - 1e-9:  # reacting: still the nominal motion
            np.testing.assert_allclose(o.command.q, ref[t].command.q, atol=1e-12)
    assert gapped.stop.t_start == pytest.approx(0.104 + t_r, abs=1e-9)
    # A gap longer than the robot bridges (30 ms > 20 periods) is re-based as before.
    long = supervisor()
    before = _drive(long, [k * DT for k in range(101)])
    after = long.update(0.13, _far(0.13))
    assert after.diagnostics.cause is StopCause.LATE_CALL and "not re-based" not in after.diagnostics.detail
    np.testing.assert_allclose(after.command.q, before[-1].command.q, atol=2e-3)


@pytest.mark.parametrize(("t_next", "cause", "detail"), [(0.1, StopCause.TIME_DID_NOT_ADVANCE, ""),
                                                         (0.05, StopCause.TIME_WENT_BACKWARDS,
                                                          "50.0 ms before the last cycle")])
def test_a_repeated_or_earlier_time_stops_the_robot_and_the_new_clock_is_followed(paper_supervisor, t_next, cause,
                                                                                 detail):
    sup = paper_supervisor
    before = _drive(sup, [k * DT for k in range(101)])
    times = [t_next + k * DT for k in range(2500)]
    after = _drive(sup, times)
    assert after[0].diagnostics.state is State.REACTING
    assert after[0].diagnostics.cause is cause and after[0].diagnostics.detail == detail
    assert [o.diagnostics.t for o in after] == times
    states = [o.diagnostics.state for o in after]
    assert sup.n_stops == 1 and State.STOPPING in states and states[-1] is State.MOVING
    qd_max = max(float(np.abs(o.command.qd).max()) for o in before)
    assert _max_step([before[-1], after[0]]) <= 1.5 * qd_max * DT


def test_a_time_that_is_not_finite_counts_as_one_period_and_stops_the_robot(paper_supervisor):
    sup = paper_supervisor
    _drive(sup, [k * DT for k in range(101)])
    out = sup.update(math.nan, _far(0.101))
    assert out.diagnostics.state is State.REACTING
    assert out.diagnostics.cause is StopCause.TIME_NOT_FINITE
    assert out.diagnostics.t == pytest.approx(0.101, abs=1e-12)
    # The next finite time one period later is an ordinary cycle: the stop goes on, with no
    # new clock fault.
    nxt = sup.update(0.102, _far(0.102))
    assert nxt.diagnostics.t == 0.102
    assert nxt.diagnostics.reason == out.diagnostics.reason and sup.n_stops == 1


def test_an_ordinary_clock_with_jitter_below_the_limit_raises_nothing(paper_supervisor):
    rng = np.random.default_rng(0)
    # From t = 0 (one period after the supervisor's start), 0.6 to 2.9 ms per cycle: below the
    # watchdog's 3 periods.
    times = np.concatenate([[0.0], np.cumsum(DT + rng.uniform(-0.4, 1.9, 2000) * DT)])
    outs = _drive(paper_supervisor, times.tolist())
    assert all(o.diagnostics.state is State.MOVING for o in outs)
    assert all(o.diagnostics.cause is StopCause.NONE for o in outs)


# --- the human-speed window, in seconds of the data's stamps -----------------------------------

def _walker(v_of_t):
    """A one-SSL person walking along x with speed v(t), position integrated exactly."""
    ts = np.arange(0.0, 2.0, 1e-4)
    x = np.concatenate([[0.0], np.cumsum(v_of_t(ts[:-1]) * 1e-4)])

    def at(t):
        xi = float(np.interp(t, ts, x))
        a = np.array([[xi, 2.0, 0.9]])
        return a, a + [0.0, 0.0, 0.6]
    return at


@pytest.mark.parametrize("rate", [30.0, 50.0, 100.0, 1000.0])
def test_the_speed_estimate_follows_a_speed_up_at_every_tracker_rate(rate):
    """1.0 m/s, then 3.0 m/s from t = 1 s: within the window plus one sample the estimate
    reads 3.0 m/s (never NaN, never stuck at 1.0), whatever the tracker's rate."""
    window = 0.1
    person = _walker(lambda t: np.where(t < 1.0, 1.0, 3.0))
    mon = HumanSpeedMonitor(window=window, period=DT)
    est = {}
    for k in range(int(1.6 / DT)):
        t = k * DT
        stamp = math.floor(t * rate + 1e-9) / rate  # the tracker's last sample, held
        a, b = person(stamp)
        est[k] = mon.update(a, b, stamp)
    settle = 1.0 + window + 1.0 / rate + 2 * DT
    late = [v for k, v in est.items() if settle <= k * DT < 1.6]
    assert late and all(v == pytest.approx(3.0, rel=0.02) for v in late)
    steady = [v for k, v in est.items() if 0.5 <= k * DT < 1.0]
    assert all(v == pytest.approx(1.0, rel=0.02) for v in steady)


def test_the_window_holds_only_the_last_window_seconds_of_samples():
    mon = HumanSpeedMonitor(window=0.1, period=DT)
    person = _walker(lambda t: np.where(t < 1.0, 1.0, 3.0))
    for k in range(1000):  # 100 Hz for 10 s would need a 1000-sample window counting samples
        stamp = k / 100.0
        a, b = person(min(stamp, 1.99))
        mon.update(a, b, stamp)
    assert mon.samples <= 0.1 * 100 + 1


@pytest.mark.parametrize("sized", [(1,), (2,), (1, 2)])
def test_a_window_sized_before_its_samples_gives_the_same_estimates(sized):
    """The compiled cycle sizes the window for the person's SSLs before its first sample
    (``size_for``), where ``update`` would size it: any sizing of an empty window, even for
    another number of SSLs, leaves every estimate and noise figure as without it."""
    person = _walker(lambda t: np.where(t < 0.3, 1.0, 2.0))
    plain, ahead = HumanSpeedMonitor(window=0.1, period=DT), HumanSpeedMonitor(window=0.1, period=DT)
    for m in sized:
        ahead.size_for(m)
        assert math.isnan(ahead.estimate()) and math.isnan(ahead.noise()) and ahead.samples == 0
    for k in range(600):
        a, b = person(k * DT)
        assert repr((plain.update(a, b, k * DT), plain.noise())) == repr((ahead.update(a, b, k * DT), ahead.noise()))
    assert plain.samples == ahead.samples > 0


def test_losing_the_person_while_stopped_resets_the_speed_window(panda, path_dynamics):
    """After a 0.5 s loss while stopped, the first observation has no estimate: S_h uses the
    monitored maximum (the documented worst case after a loss), not a speed from stale
    samples."""
    cs = constraint_set("paper", panda)
    sup = Supervisor(path_dynamics, make_planner("path_consistent", path_dynamics, cs), ExactSolver(), worker="inline")

    def near(t):  # standing still beside the arm: the library supervisor stays at rest
        a = np.array([[0.3, 0.0, 0.9]])
        return HumanObservation(a, a + [0, 0, 0.6], np.array([0.2]), t)

    for k in range(300):
        out = sup.update(k * DT, near(k * DT))
    assert out.diagnostics.state is State.STOPPED
    assert out.diagnostics.human_speed == pytest.approx(0.0, abs=1e-6)
    for k in range(300, 800):  # 0.5 s without the person, still at rest
        assert sup.update(k * DT, None).diagnostics.state is State.STOPPED
    out = sup.update(0.8, near(0.8))
    d = out.diagnostics
    assert math.isnan(d.human_speed)
    assert d.checked
    v_max = sup.settings.human_speed_max
    assert d.s_h >= v_max * (sup.settings.separation.reaction_time + d.t_s) - 1e-12
