"""Approach (3): time-optimal braking along the path, and its smooth variant."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from safestop.paths.path_dynamics import PathDynamics
from safestop.robot import build_panda
from safestop.stops import ExactSolver, constraint_set, make_planner, verify_stop
from safestop.stops.time_optimal import INADMISSIBLE, TimeOptimalStopProblem

GAMMAS = (0.05, 0.15, 0.3, 0.5, 0.77, 0.93)


@pytest.fixture(scope="module", params=["paper", "franka"])
def cs(request, panda):
    return constraint_set(request.param, panda)


@pytest.mark.parametrize("gamma", GAMMAS)
def test_braking_lies_on_the_path_ends_at_rest_and_passes_dense_verification(panda, sample, path_dynamics,
                                                                             cs, gamma):
    p = TimeOptimalStopProblem(path_dynamics, cs, 0.0, gamma, 0.1, 0.0)
    stop = p.braking
    assert p.fallback is None
    t = np.linspace(stop.t_start, stop.t_end, 300)
    q, _, _ = stop.joint_state(t)
    g, _, _ = stop._path_state(t)
    np.testing.assert_allclose(q, sample.path.q(g), atol=1e-14)
    v = verify_stop(panda, stop, cs, sample.path)
    # Integration tolerance of the braking law (steps of constant acceleration): 1e-3.
    assert v.worst_torque_ratio <= 1.0 + 1e-3
    if cs.acceleration is not None:
        assert v.worst_acceleration_ratio <= 1.0 + 1e-3
    assert v.final_speed < 1e-9
    assert v.path_deviation_joint < 1e-6


@pytest.mark.parametrize("gamma", GAMMAS)
def test_no_other_approach_stops_sooner_than_the_time_optimal_braking(path_dynamics, cs, gamma):
    t_opt = TimeOptimalStopProblem(path_dynamics, cs, 0.0, gamma, 0.1, 0.0).braking.t_s
    for approach in ("path_consistent", "quintic"):
        p = make_planner(approach, path_dynamics, cs).problem(0.0, gamma, 0.1, 0.0)
        t_s = ExactSolver().solve(p, 2.0).t_s
        assert t_s >= t_opt * (1 - 1e-3) or t_s == pytest.approx(0.01)


def test_smooth_braking_respects_the_torque_rate_limit(panda, sample, path_dynamics):
    cs = constraint_set("franka", panda)
    rate = panda.limits.tau_dot_max
    for gamma in GAMMAS:
        p = TimeOptimalStopProblem(path_dynamics, cs, 0.0, gamma, 0.1, 0.0, smooth=True)
        stop = p.braking
        v = verify_stop(panda, stop, cs, sample.path, path_deviation=False)
        assert v.worst_torque_ratio <= 1.0 + 1e-3 and v.final_speed < 1e-6
        # Torque rate at 0.1 ms resolution. The Coulomb term is left out: it jumps by 2 f_c
        # wherever a joint reverses (q' changes sign along the path), for every timing law.
        t = np.arange(stop.t_start, stop.t_end, 1e-4)
        g, gd, gdd = stop._path_state(t)
        tau = path_dynamics.torque(g, gd, gdd, np.ones_like(g))
        tau -= path_dynamics.fc * np.sign(path_dynamics.interpolate(path_dynamics.dq, g))
        tau_rate = np.abs(np.diff(tau, axis=0)) / 1e-4
        assert np.all(tau_rate <= rate * (1 + 1e-2)), tau_rate.max(axis=0)

    # Smooth start: no jump at t*, whatever the path acceleration there. The stop starts from
    # the reference (q, qd, qdd) of the state it brakes from, and its first step's acceleration
    # is that state's gamma_ddot.
    for gamma in GAMMAS:
        for gdd0 in (0.0, 0.05, -0.05):
            p = TimeOptimalStopProblem(path_dynamics, cs, 0.0, gamma, 0.1, gdd0, smooth=True)
            stop = p.braking
            assert stop._a[0] == gdd0
            start = sample.path.joint_reference(gamma, 0.1, gdd0)
            v = verify_stop(panda, stop, cs, sample.path, start_state=start, path_deviation=False)
            assert v.start_jump <= 1e-9


def test_smooth_braking_is_slower_than_the_bang_bang_one(path_dynamics, cs):
    for gamma in GAMMAS[:3]:
        hard = TimeOptimalStopProblem(path_dynamics, cs, 0.0, gamma, 0.1, 0.0).braking.t_s
        smooth = TimeOptimalStopProblem(path_dynamics, cs, 0.0, gamma, 0.1, 0.0, smooth=True).braking.t_s
        assert smooth >= hard


def test_unstoppable_state_is_reported_and_falls_back_to_the_cubic_stop(panda, path_dynamics):
    cs = constraint_set("paper", panda, tau_scale=0.02)  # below gravity: nothing is admissible
    p = TimeOptimalStopProblem(path_dynamics, cs, 0.0, 0.3, 0.1, 0.0)
    assert p.status == INADMISSIBLE
    assert "no admissible deceleration" in p.fallback_reason
    assert p.fallback is not None and p.stop(0.5).approach == "path_consistent"


def test_supervisor_can_use_the_time_optimal_approach(panda, path_dynamics):
    from safestop.supervisor import HumanObservation, State, Supervisor

    cs = constraint_set("franka", panda)
    sup = Supervisor(path_dynamics, make_planner("time_optimal", path_dynamics, cs), ExactSolver(), worker="inline")
    near = HumanObservation(np.array([[0.3, 0.0, 0.9]]), np.array([[0.3, 0.0, 1.5]]), np.array([0.2]), 0.0)
    far = HumanObservation(np.array([[5.0, 5.0, 0.9]]), np.array([[5.0, 5.0, 1.5]]), np.array([0.2]), 0.0)
    states = []
    for k in range(1500):
        t = k * 1e-3
        h = far if k < 1200 else near
        h.stamp = t
        states.append(sup.update(t, h).diagnostics.state)
    assert State.STOPPED in states and sup.stops[0].approach == "time_optimal"


def test_toppra_agrees_on_where_the_braking_comes_to_rest(sample):
    toppra = pytest.importorskip("toppra")
    import pinocchio as pin
    from toppra import constraint as tc
    from toppra.interpolator import AbstractGeometricPath

    robot = build_panda(friction="none")
    pd = PathDynamics(robot, sample.path, nodes_per_segment=2000)
    cs = constraint_set("paper", robot)
    g0, gd0 = 0.3, 0.1
    braking = TimeOptimalStopProblem(pd, cs, 0.0, g0, gd0, 0.0).braking
    g_end = braking.gamma_end

    class Segment(AbstractGeometricPath):
        def __init__(self, lo, hi):
            self.lo, self.hi = lo, hi

        def __call__(self, s, order=0):
            return sample.path.evaluate(np.asarray(s), order)

        def eval(self, s):
            return self(s, 0)

        def evald(self, s):
            return self(s, 1)

        def evaldd(self, s):
            return self(s, 2)

        @property
        def dof(self):
            return 7

        @property
        def path_interval(self):
            return np.array([self.lo, self.hi])

    data = robot.create_data()

    def inv_dyn(q, v, a):
        return pin.rnea(robot.pin_model, data, q, v, a).copy()

    lim = np.column_stack([-robot.limits.tau_max, robot.limits.tau_max])

    def feasible(end):
        path = Segment(g0, end)
        con = tc.JointTorqueConstraint(inv_dyn, lim, np.zeros(7),
                                       discretization_scheme=tc.DiscretizationType.Interpolation)
        algo = toppra.algorithm.TOPPRA([con], path, gridpoints=np.linspace(g0, end, 301), solver_wrapper="seidel")
        algo.compute_parameterization(gd0, 0.0)
        return algo.problem_data.return_code == toppra.algorithm.ParameterizationReturnCode.Ok

    travel = g_end - g0
    assert feasible(g0 + travel * 1.02)
    assert not feasible(g0 + travel * 0.9)


@pytest.mark.parametrize("smooth", [False, True])
def test_braking_at_a_waypoint_where_no_joint_moves_ends_at_once(path_dynamics, panda, smooth):
    cs = constraint_set("paper", panda)
    p = TimeOptimalStopProblem(path_dynamics, cs, 0.0, 0.2, 0.1, 0.0, smooth=smooth)
    stop = p.braking
    assert np.isfinite(stop.t_s) and np.isfinite(stop.gamma_end)
    assert stop.gamma_end == pytest.approx(0.2, abs=1e-3)
    assert np.all(np.isfinite(p.ratios(0.1)))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@example(gamma=0.15, speed=0.28125, u=0.99609375)  # qdd about -8300 rad/s^2 near the end: round-off of 2e-12
@given(gamma=st.sampled_from(GAMMAS), speed=st.floats(0.02, 0.3), u=st.floats(-0.2, 1.3))
def test_the_stop_at_one_time_is_its_dense_state_to_the_bit(path_dynamics, gamma, speed, u):
    # path_state / state_at are the supervisor's per-cycle calls (scalar); _path_state the dense one.
    cs = constraint_set("franka", path_dynamics.robot)
    stop = TimeOptimalStopProblem(path_dynamics, cs, 0.25, gamma, speed, 0.0).braking
    t = stop.t_start + u * stop.t_s
    one = stop.path_state(t)
    dense = stop._path_state(np.array([t]))
    assert [np.float64(v).tobytes() for v in one] == [d[0].tobytes() for d in dense]
    q, qd, qdd = stop.state_at(t)
    jq, jqd, jqdd = stop.joint_state(t)
    # (state_at and joint_state evaluate the path by two forms of one formula: to round-off)
    np.testing.assert_allclose(np.stack([q, qd, qdd]), np.stack([jq[0], jqd[0], jqdd[0]]), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("gamma", [0.20223489341467446, 0.4016870828324316, 0.6011906337887594])
def test_braking_that_reaches_rest_near_a_waypoint_meets_the_limits_at_rest(gamma):
    """Near a waypoint (q' -> 0: the segments are rest-to-rest quintics) the plain law brakes
    from the nominal speed in one step shorter than dt. Its end is at rest, where the limits
    differ from those at its start by more than the law's tolerance: the law must meet them
    there too. These states, on the Panda with ``franka``, are ones at which the supervisor
    found the law 2.4-2.6 % over a joint acceleration limit and made a fail-safe stop. Checked
    independently: the joint acceleration q'(gamma_end) gamma_ddot and Pinocchio's torque at
    rest against the limits."""
    import pinocchio as pin

    from safestop.config import default_config
    from safestop.factory import make_generator
    from safestop.robot.bundled import load_robot
    from safestop.stops.time_optimal import PLAIN_TOLERANCE

    cfg = default_config()
    robot = load_robot("panda")
    path = make_generator(cfg, robot).sample(0).path
    pd = PathDynamics(robot, path)
    cs = constraint_set("franka", robot)
    p = TimeOptimalStopProblem(pd, cs, 0.0, gamma, 0.1, 0.0)
    st = p.braking
    assert p.fallback is None and st.t_s < 1e-3
    assert p.violation(st.t_s) <= 0.0  # what the solver's answer is re-checked with
    g_end = st._s[-1] + st._x[-1] * st._dt[-1] + 0.5 * st._a[-1] * st._dt[-1] ** 2
    gdd_end = st._a[-1] + st._j[-1] * st._dt[-1]
    q, dq = path.q(g_end), path.dq(g_end)
    qdd = dq * gdd_end  # at rest: q'' gamma_dot^2 = 0
    assert np.all(np.abs(qdd) <= cs.qdd_max * (1.0 + PLAIN_TOLERANCE))
    data = robot.pin_model.createData()
    tau = pin.rnea(robot.pin_model, data, q, np.zeros(robot.nq), qdd)
    assert np.all(np.abs(tau) <= cs.tau_max * (1.0 + PLAIN_TOLERANCE))
