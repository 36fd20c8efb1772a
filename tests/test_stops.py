"""Stops of both approaches, the stop-time problem and its solvers, and verification."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from safestop.robot.kernels import rnea_workspace
from safestop.stops import (
    ExactSolver,
    PathConsistentStopProblem,
    QuinticStopProblem,
    SolverSettings,
    SQPSolver,
    constraint_set,
    make_planner,
    verify_stop,
)
from safestop.stops._pc_kernel import KERNEL


def _problem(pd, cs, gamma, gd=0.1, gdd=0.0, **kw):
    return PathConsistentStopProblem(pd, cs, 0.0, gamma, gd, gdd, **kw)


def _quintic(pd, cs, gamma, gd=0.1, gdd=0.0):
    return make_planner("quintic", pd, cs).problem(0.0, gamma, gd, gdd)


@pytest.fixture(scope="module", params=["paper", "franka"])
def constraints(request, panda):
    return constraint_set(request.param, panda)


def test_table_torques_match_exact_rnea_along_the_path(panda, sample, path_dynamics):
    from safestop.robot import rnea

    d = panda.create_data()
    rng = np.random.default_rng(0)
    g, gd, gdd = rng.uniform(0, 1, 50), rng.uniform(0, 0.3, 50), rng.normal(size=50)
    tau = path_dynamics.torque(g, gd, gdd)
    p = sample.path
    exact = np.array([rnea(panda, d, p.q(x), p.dq(x) * y, p.dq(x) * z + p.ddq(x) * y * y)
                      for x, y, z in zip(g, gd, gdd)])
    # Linear interpolation on 1000 intervals per segment: error O(h^2), ~1e-5 relative.
    np.testing.assert_allclose(tau, exact, rtol=2e-5, atol=5e-4)


@pytest.mark.skipif(KERNEL is None, reason="numba not installed")
@settings(max_examples=200, deadline=None)
@given(gamma=st.floats(0.0, 1.0), gd=st.floats(0.0, 0.3), gdd=st.floats(-0.5, 0.5), t_s=st.floats(0.01, 2.0))
def test_compiled_kernel_equals_numpy_reference(path_dynamics, panda, gamma, gd, gdd, t_s):
    for name in ("paper", "franka"):
        cs = constraint_set(name, panda)
        a = _problem(path_dynamics, cs, gamma, gd, gdd).violation(t_s)
        b = _problem(path_dynamics, cs, gamma, gd, gdd, use_kernel=False).violation(t_s)
        assert a == pytest.approx(b, abs=1e-11)


@pytest.mark.parametrize("gamma", [0.05, 0.13, 0.3, 0.52, 0.77, 0.91])
def test_exact_solver_returns_the_smallest_feasible_stop_time(path_dynamics, constraints, gamma):
    solver = ExactSolver()
    for make in (_problem, _quintic):
        p = make(path_dynamics, constraints, gamma)
        res = solver.solve(p, 2.0)
        assert res.feasible and not res.flagged
        assert p.violation(res.t_s) <= 0.0
        if res.t_s > solver.settings.t_min + 1e-12:
            assert p.violation(res.t_s - 1e-4) > 0.0
        # Nothing feasible below it on a fine scan either.
        for t in np.linspace(solver.settings.t_min, res.t_s - 1e-4, 40):
            if t >= solver.settings.t_min and res.t_s - 1e-4 > solver.settings.t_min:
                assert p.violation(t) > 0.0


def test_w1_term_is_applied_exactly_when_it_dominates(path_dynamics, panda):
    cs = constraint_set("franka", panda)
    p = _problem(path_dynamics, cs, 0.3)
    t_min = ExactSolver().solve(p, 2.0).t_s
    heavy = ExactSolver(SolverSettings(w0=1.0, w1=2.0))
    # w1 > w0: staying at a feasible t_prev beats moving down to t_min.
    assert heavy.solve(p, t_min + 0.3).t_s == pytest.approx(t_min + 0.3)
    assert heavy.solve(p, t_min * 0.5).t_s == pytest.approx(t_min)


def test_sqp_baseline_never_returns_an_infeasible_stop_silently(path_dynamics, constraints):
    sqp = SQPSolver()
    rng = np.random.default_rng(1)
    for _ in range(15):
        p = _problem(path_dynamics, constraints, rng.uniform(0, 1), rng.uniform(0.0, 0.2))
        res = sqp.solve(p, rng.uniform(0.01, 2.0))
        truly = p.violation(res.t_s) <= 0.0
        assert res.feasible == truly
        assert res.flagged or truly
        if not truly:
            assert res.flagged


def test_infeasible_start_is_flagged_and_uses_the_upper_bound(path_dynamics, panda):
    # A state whose initial torque already breaks the limits cannot be stopped feasibly.
    cs = constraint_set("paper", panda)
    p = _problem(path_dynamics, cs, 0.3, 0.1, 500.0)
    res = ExactSolver().solve(p, 2.0)
    assert res.flagged and res.t_s == 2.0


def test_solver_bounds_in_the_wrong_order_are_rejected():
    with pytest.raises(ValueError, match=r"t_min = 2.0 must be below t_max = 0.5"):
        SolverSettings(t_min=2.0, t_max=0.5)


def test_path_consistent_stop_stays_exactly_on_the_path(panda, sample, path_dynamics):
    cs = constraint_set("paper", panda)
    p = _problem(path_dynamics, cs, 0.3)
    stop = p.stop(ExactSolver().solve(p, 2.0).t_s)
    t = np.linspace(stop.t_start, stop.t_end, 200)
    q, qd, _ = stop.joint_state(t)
    g, _, _ = stop.law.evaluate(t)
    np.testing.assert_allclose(q, sample.path.q(g), atol=1e-14)
    np.testing.assert_allclose(qd[-1], 0.0, atol=1e-12)


def test_quintic_stop_returns_to_its_start_after_overshooting(panda, sample, path_dynamics):
    cs = constraint_set("paper", panda)
    p = _quintic(path_dynamics, cs, 0.3)
    stop = p.stop(ExactSolver().solve(p, 2.0).t_s)
    v = verify_stop(panda, stop, cs, sample.path)
    q, _, _ = stop.joint_state(np.linspace(stop.t_start, stop.t_end, 101))
    np.testing.assert_allclose(q[-1], sample.path.q(0.3), atol=1e-12)
    assert np.max(np.abs(q - q[0])) > 1e-4  # it goes forward, then comes back
    assert v.final_speed < 1e-9
    # The study's path is a polyline in joint space, and the quintic's initial velocity and
    # acceleration are both along the segment: it stays on the line while it overshoots.
    assert v.path_deviation_joint < 1e-9


def test_on_a_curved_path_the_quintic_stop_leaves_it_and_the_cubic_does_not(panda, sample):
    from safestop.paths import SplinePath
    from safestop.paths.path_dynamics import PathDynamics
    from safestop.robot.panda import PANDA_READY

    path = SplinePath(0.5 * sample.path.waypoints + 0.5 * PANDA_READY)
    pd = PathDynamics(panda, path, nodes_per_segment=400)
    cs = constraint_set("franka", panda)
    dev = {}
    for approach in ("path_consistent", "quintic"):
        p = make_planner(approach, pd, cs).problem(0.0, 0.5, 0.1, 0.0)
        stop = p.stop(ExactSolver().solve(p, 2.0).t_s)
        dev[approach] = verify_stop(panda, stop, cs, path)
    assert dev["path_consistent"].path_deviation_joint < 1e-6
    # Measured: ~9e-5 rad in joint space, ~2e-5 m at the TCP for this 0.2 s stop.
    assert dev["quintic"].path_deviation_joint > 3e-5
    assert dev["quintic"].path_deviation_joint > 100 * dev["path_consistent"].path_deviation_joint
    assert dev["quintic"].path_deviation_tcp > 3e-6


def test_verification_of_optimal_stops_finds_them_feasible_and_continuous(panda, sample, path_dynamics,
                                                                          constraints):
    for make in (_problem, _quintic):
        p = make(path_dynamics, constraints, 0.42)
        res = ExactSolver().solve(p, 2.0)
        stop = p.stop(res.t_s)
        q0, dq0, ddq0 = sample.path.state(0.42)
        start = (q0, dq0 * 0.1, ddq0 * 0.01)
        v = verify_stop(panda, stop, constraints, sample.path, start)
        # Dense exact check: within the 20-instant optimum plus the interpolation tolerance.
        assert v.worst_torque_ratio <= 1.0 + 5e-3
        assert v.start_jump < 1e-12
        assert v.final_speed < 1e-9
        if make is _problem:
            assert v.path_deviation_joint < 1e-3 and v.path_deviation_tcp < 1e-3


def test_path_consistent_stops_are_shorter_than_quintic_ones(path_dynamics, constraints):
    solver = ExactSolver()
    for gamma in (0.1, 0.3, 0.5, 0.7):
        t1 = solver.solve(_problem(path_dynamics, constraints, gamma), 2.0).t_s
        t2 = solver.solve(_quintic(path_dynamics, constraints, gamma), 2.0).t_s
        assert t1 <= t2


def test_stopping_distance_of_path_stop_matches_dense_integration(panda, path_dynamics):
    from safestop.robot import end_cap_speed, frame_points_and_velocities

    cs = constraint_set("franka", panda)
    p = _problem(path_dynamics, cs, 0.3)
    stop = p.stop(ExactSolver().solve(p, 2.0).t_s)
    t = np.linspace(stop.t_start, stop.t_end, 2001)
    q, qd, _ = stop.joint_state(t)
    d = panda.create_data()
    v = np.array([end_cap_speed(panda, *frame_points_and_velocities(panda, d, a, b)) for a, b in zip(q, qd)])
    dense = np.trapezoid(v, t, axis=0)
    np.testing.assert_allclose(stop.stopping_distance(), dense, rtol=1e-3, atol=1e-6)


def test_quintic_problem_rejects_nothing_silently(panda, path_dynamics):
    cs = constraint_set("paper", panda)
    p = QuinticStopProblem(panda, cs, 0.0, np.zeros(7), np.zeros(7), np.zeros(7), 0.0)
    # At rest the stop is trivially feasible at the lower bound.
    assert ExactSolver().solve(p, 2.0).t_s == pytest.approx(0.01)


@pytest.mark.skipif(KERNEL is None, reason="numba not installed")
@pytest.mark.parametrize("field", [0, 1, 2])
def test_the_path_consistent_kernel_fails_a_path_state_that_is_not_finite(path_dynamics, panda, field):
    """The kernel itself, below check_path_state: no table lookup at a NaN gamma, no feasible stop."""
    args = list(_problem(path_dynamics, constraint_set("paper", panda), 0.4, 0.1, 0.0)._args())
    args[field] = math.nan
    assert KERNEL.violation(tuple(args), 0.3, False) == math.inf
    assert not KERNEL.first_feasible(tuple(args), ExactSolver().grid, 1e-5)[1]


@pytest.mark.parametrize("field", ["q0", "qd0", "qdd0"])
@pytest.mark.parametrize("compiled", [False, True])
def test_a_quintic_stop_from_a_state_that_is_not_finite_is_never_feasible(panda, field, compiled):
    """A NaN in the state fails every feasibility test (the kernels' max would skip it)."""
    from safestop.stops.planners import default_chain

    if compiled and KERNEL is None:
        pytest.skip("numba not installed")
    state = {"q0": np.zeros(7), "qd0": np.full(7, 0.1), "qdd0": np.zeros(7)}
    state[field][3] = np.nan
    p = QuinticStopProblem(panda, constraint_set("franka", panda), 0.0, state["q0"], state["qd0"], state["qdd0"],
                           0.0, chain=default_chain(panda) if compiled else None)
    assert not p.violation(0.3) <= 0.0
    assert not p.first_feasible(ExactSolver().grid, 1e-5)[1]


@pytest.mark.skipif(KERNEL is None, reason="numba not installed")
def test_compiled_quintic_sampler_equals_numpy_reference(panda, path_dynamics):
    from safestop.stops import _quintic_kernel

    cs = constraint_set("franka", panda)
    p = _quintic(path_dynamics, cs, 0.37, 0.12, 0.05)
    ts = np.array([0.02, 0.1, 0.5, 1.7])
    for a, b in zip(_quintic_kernel.sample_states(p.q0, p.qd0, p.qdd0, ts, p._u), p._sample(ts)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    single = np.array([p.ratios(t).max() - 1 for t in ts])
    np.testing.assert_allclose(p.violation_many(ts), single, atol=1e-9)


def test_batched_path_tables_equal_pinocchio_tables(panda, sample):
    from safestop.paths.path_dynamics import PathDynamics
    from safestop.stops.planners import default_chain

    chain = default_chain(panda)
    if chain is None:
        pytest.skip("numba not installed")
    a = PathDynamics(panda, sample.path, nodes_per_segment=50, chain=chain)
    b = PathDynamics(panda, sample.path, nodes_per_segment=50)
    b._tabulate(panda)
    b.W = np.concatenate([np.zeros((1, 4)), np.cumsum(0.5 * (b.cap_speed[1:] + b.cap_speed[:-1]) * b.h, 0)])
    for name in ("a", "b", "c", "cap_speed", "W"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-10, err_msg=name)


@pytest.mark.skipif(KERNEL is None, reason="numba not installed")
def test_compiled_quintic_stopping_distance_equals_reference(panda, path_dynamics):
    cs = constraint_set("franka", panda)
    p = _quintic(path_dynamics, cs, 0.37, 0.12, 0.05)
    stop = p.stop(0.4)
    fast = stop.stopping_distance()
    stop.chain = None
    np.testing.assert_allclose(fast, stop.stopping_distance(), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize(
    ("kw", "words"),
    [
        ({"gamma": 1.2}, r"gamma must lie in \[0, 1\], got 1.2"),
        ({"gamma": -0.1}, r"gamma must lie in \[0, 1\], got -0.1"),
        ({"gamma_dot": float("nan")}, "gamma_dot must be finite"),
        ({"gamma_ddot": float("inf")}, "gamma_ddot must be finite"),
    ],
)
def test_bad_path_state_is_rejected_by_both_approaches(path_dynamics, panda, kw, words):
    cs = constraint_set("paper", panda)
    state = {"gamma": 0.3, "gamma_dot": 0.1, "gamma_ddot": 0.0} | kw
    for approach in ("path_consistent", "quintic"):
        with pytest.raises(ValueError, match=words):
            make_planner(approach, path_dynamics, cs).problem(0.0, **state)


def test_path_with_waypoints_outside_the_joint_limits_is_rejected(panda):
    from safestop.paths import QuinticPath
    from safestop.paths.path_dynamics import PathDynamics
    from safestop.robot.panda import PANDA_READY

    wp = np.vstack([PANDA_READY, PANDA_READY])
    wp[1, 3] = 0.5  # joint 4 must stay below -0.0698
    with pytest.raises(ValueError, match=r"waypoints\[1\]\[3\] = 0.5 rad is outside the joint limits"):
        PathDynamics(panda, QuinticPath(wp), nodes_per_segment=10)


def test_single_time_fast_path_equals_vectorised_stop(path_dynamics, panda):
    cs = constraint_set("franka", panda)
    for approach in ("path_consistent", "quintic"):
        p = make_planner(approach, path_dynamics, cs).problem(1.0, 0.4, 0.1, 0.02)
        stop = p.stop(0.3)
        for t in (0.9, 1.0, 1.1, 1.3, 1.5):
            a = stop.state_at(t)
            b = stop.joint_state(np.array([t]))
            for x, y in zip(a, b):
                np.testing.assert_allclose(x, y[0], atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.02, 0.95), st.floats(0.05, 0.6), st.floats(-1.0, 1.0), st.floats(-0.5, 0.5),
       st.sampled_from(["paper", "franka"]), st.booleans())
def test_the_warm_start_hint_changes_the_stop_time_by_less_than_the_tolerance(path_dynamics, panda, gamma, gd,
                                                                             gdd, rel, cset, quintic):
    cs = constraint_set(cset, panda)
    p = (_quintic if quintic else _problem)(path_dynamics, cs, gamma, gd, gdd)
    solver = ExactSolver()
    cold = solver.solve(p, 2.0)
    assume(cold.feasible and not cold.flagged)
    # Guesses near the answer (the usual case), off by a lot, and outside the bounds.
    for hint in (cold.t_s * (1 + rel * 1e-3), cold.t_s * (1 + rel), -1.0, 5.0):
        p = (_quintic if quintic else _problem)(path_dynamics, cs, gamma, gd, gdd)
        warm = solver.solve(p, 2.0, hint=hint)
        assert warm.feasible and not warm.flagged
        assert p.violation(warm.t_s) <= 0.0
        assert abs(warm.t_s - cold.t_s) <= solver.tol * (1 + 1e-9)
        if warm.t_s - solver.tol > solver.settings.t_min:
            assert p.violation(warm.t_s - solver.tol) > 0.0


@pytest.mark.parametrize("quintic", [False, True])
@pytest.mark.parametrize("gamma", [0.1, 0.45, 0.8])
def test_the_violation_kept_from_the_search_equals_a_fresh_test(path_dynamics, constraints, gamma, quintic):
    make = _quintic if quintic else _problem
    p = make(path_dynamics, constraints, gamma, 0.15, 0.05)
    t, ok, _ = p.first_feasible(ExactSolver().grid, 1e-5, 0.05)
    assert ok
    fresh = make(path_dynamics, constraints, gamma, 0.15, 0.05)
    assert p.violation(t) == pytest.approx(fresh.violation(t), rel=0, abs=1e-14)
    assert p.violation(t) <= 0.0


def _eager_search(p, grid, tol, hint):
    """The quintic search with every feasibility test evaluated in full: the specification that
    the compiled search, with its sign-only early tests and lazy regula falsi values, must equal."""
    from safestop.stops.quintic import _coarse

    def full(t):
        return float(p.violation_many(np.array([t]))[0])

    grid = _coarse(grid)
    for idx, g in enumerate(grid):
        v = full(g)
        if v > 0.0:
            continue
        if idx == 0:
            return g
        lo, vlo, hi, vhi = grid[idx - 1], None, g, v
        if lo < hint < hi:
            d, a, below = tol, hint - tol, False
            while a > lo:
                va = full(a)
                if va > 0.0:
                    lo, vlo, below = a, va, d == tol
                    break
                hi, vhi = a, va
                d *= 4.0
                a = hint - d
            if below:
                d, b = tol, hint + tol
                while b < hi:
                    vb = full(b)
                    if vb <= 0.0:
                        hi, vhi = b, vb
                        break
                    lo, vlo = b, vb
                    d *= 4.0
                    b = hint + d
        if vlo is None and hi - lo > tol:
            vlo = full(lo)
        side = 0
        while hi - lo > tol:
            w = hi - lo
            if w > 4 * tol and vhi != vlo:
                t = min(max(hi - vhi * w / (vhi - vlo), lo + 0.1 * w), hi - 0.1 * w)
            else:
                t = 0.5 * (lo + hi)
            vt = full(t)
            if vt <= 0.0:
                hi, vhi = t, vt
                if side == 1:
                    vlo *= 0.5
                side = 1
            else:
                lo, vlo = t, vt
                if side == -1:
                    vhi *= 0.5
                side = -1
        return hi
    return None


@pytest.mark.skipif(KERNEL is None, reason="numba not installed")
@settings(max_examples=80, deadline=None)
@given(st.floats(0.02, 0.95), st.floats(0.0, 0.6), st.floats(-1.0, 1.0), st.floats(-0.3, 0.3),
       st.sampled_from(["paper", "franka"]))
def test_the_compiled_quintic_search_equals_the_search_with_every_test_in_full(path_dynamics, panda, gamma, gd,
                                                                              gdd, rel, cset):
    cs = constraint_set(cset, panda)
    grid = ExactSolver().grid
    cold = _quintic(path_dynamics, cs, gamma, gd, gdd).first_feasible(grid, 1e-5)[0]
    # A hint near the answer (the closed loop's case, bracketed in steps of tol), one off by a
    # lot (a wide bracket: regula falsi needs the lazily computed values), and none.
    for hint in (cold * (1 + rel * 1e-3), cold * (1 + rel), 0.0):
        p = _quintic(path_dynamics, cs, gamma, gd, gdd)
        t, ok, _ = p.first_feasible(grid, 1e-5, hint)
        ref = _eager_search(_quintic(path_dynamics, cs, gamma, gd, gdd), grid, 1e-5, hint)
        assert ok == (ref is not None)
        if ok:
            assert t == ref


@pytest.mark.skipif(KERNEL is None, reason="numba not installed")
@settings(max_examples=40, deadline=None)
@given(st.floats(0.02, 0.95), st.floats(0.0, 0.6), st.floats(-1.0, 1.0), st.floats(-0.3, 0.3),
       st.sampled_from(["paper", "franka"]))
def test_the_quintic_search_gives_the_same_result_for_every_block_size_screened_or_not(path_dynamics, panda, gamma,
                                                                                      gd, gdd, rel, cset):
    """The instants per batched RNEA and the screening are speed parameters: t_s, feasibility,
    number of tests and the violation kept are the same bit for bit for any block size, with the
    screened tests (vectorised sine and cosine, exact ratios of the candidates) or without."""
    from safestop.stops import _quintic_kernel as qk
    from safestop.stops.quintic import _coarse

    p = _quintic(path_dynamics, constraint_set(cset, panda), gamma, gd, gdd)
    grid = _coarse(ExactSolver().grid)
    cold = qk.first_feasible(p.chain, p.q0, p.qd0, p.qdd0, p.constraints.tau_max, p.constraints.qdd_max, p._u,
                             grid, 1e-5)[0]
    for hint in (cold * (1 + rel * 1e-3), cold * (1 + rel), 0.0):
        args = (p.chain, p.q0, p.qd0, p.qdd0, p.constraints.tau_max, p.constraints.qdd_max, p._u, grid, 1e-5, hint)
        ref = qk.first_feasible(*args, block=qk._BLOCK, screen=False)
        for block in (1, 3, 5, 10, 19, 20, 32):
            for screen in (False, True):
                got = qk.first_feasible(*args, block=block, screen=screen)
                assert np.array_equal(got, ref, equal_nan=True), (block, screen)


@pytest.mark.skipif(KERNEL is None, reason="numba not installed")
@settings(max_examples=150, deadline=None)
@given(st.floats(0.02, 0.95), st.floats(0.0, 0.6), st.floats(-1.0, 1.0), st.floats(0.005, 0.5),
       st.integers(0, 19), st.sampled_from(["paper", "franka"]))
def test_an_early_quintic_test_has_the_sign_of_the_full_one_and_bounds_it_from_below(path_dynamics, panda, gamma,
                                                                                    gd, gdd, t_s, first, cset):
    """Also with the start's torque ratio given (``worst0``): the same full value bit for bit."""
    from safestop.stops import _quintic_kernel as qk

    p = _quintic(path_dynamics, constraint_set(cset, panda), gamma, gd, gdd)
    nq = p.q0.size
    b = [np.empty((qk._BLOCK, nq)) for _ in range(5)]
    work = rnea_workspace(nq)
    args = (p.chain._table, p.chain.gravity, p.q0, p.qd0, p.qdd0, p.constraints.tau_max, p.constraints.qdd_max,
            p._u, t_s)
    c = np.empty((3, nq))
    # The first instant evaluated by the test itself, or once beforehand as a search does.
    start = qk._start_ratio(*args[:6], p._u, t_s, *b, work, *c)
    assert start >= 0.0
    want = float(p.violation_many(np.array([t_s]))[0])
    for worst0 in (-1.0, start):
        for screen in (qk.UNSCREENED, qk.SCREENED):
            probe = np.full(3 * qk._BLOCK + 1, first, dtype=np.int64)
            early = qk._violation_probed(*args, True, *b, probe, work, *c, worst0, screen)
            full = qk._violation_probed(*args, False, *b, probe, work, *c, worst0, screen)
            assert full == want  # any evaluation order, screened or not: the same max
            assert (early > 0.0) == (full > 0.0)
            assert early <= full
            if full <= 0.0:
                assert early == full


def test_a_quintic_stops_dense_state_is_its_joint_state_and_coulomb_sign_bit_for_bit(path_dynamics, panda):
    """The compiled Horner of the dense verifier against the NumPy one, and the sign from its qd."""
    cs = constraint_set("franka", panda)
    stop = make_planner("quintic", path_dynamics, cs).problem(1.0, 0.4, 0.1, 0.02).stop(0.3)
    t = stop.t_start + np.linspace(-0.01, stop.t_s + 0.01, 3001)
    q, qd, qdd, sign = stop.dense_state(t)
    tau = np.clip(t - stop.t_start, 0.0, stop.t_s)[:, None]
    for got, want in zip((q, qd, qdd), stop._horner(tau)):
        assert np.array_equal(got, want)
    want_sign = np.where((t >= stop.t_end)[:, None], stop._final_sign, np.sign(stop._horner(tau)[1]))
    assert np.array_equal(sign, want_sign)


@pytest.mark.skipif(KERNEL is None, reason="numba not installed")
@pytest.mark.parametrize("name", ["panda", "ur5", "xarm7"])
def test_the_screened_torque_ratios_are_far_inside_the_screens_tolerance(name):
    """The screen of approach (2)'s test (``_quintic_kernel._SCREEN_TOL``) assumes that a torque
    ratio with the vectorised sine and cosine is within _SCREEN_TOL (1 + r) of the exact one. On
    random states, with accelerations up to 20 times the limits (a too-short stop), the error is
    below a thousandth of it."""
    from safestop.robot import kernels
    from safestop.robot.bundled import load_robot
    from safestop.robot.chain import SerialChain
    from safestop.stops import _quintic_kernel as qk

    robot = load_robot(name)
    chain = SerialChain.from_robot(robot)
    lim = robot.limits
    rng = np.random.default_rng(7)
    n = 4000
    q = rng.uniform(lim.q_min, lim.q_max, (n, robot.nq))
    qd = rng.uniform(-lim.qd_max, lim.qd_max, (n, robot.nq))
    qdd = rng.uniform(-20 * lim.qdd_max, 20 * lim.qdd_max, (n, robot.nq))
    sign = np.sign(rng.uniform(-1.0, 1.0, (n, robot.nq)))
    exact, screened = np.empty((n, robot.nq)), np.empty((n, robot.nq))
    for out, trig in ((exact, kernels.SINCOS_LIBRARY), (screened, kernels.SINCOS_VECTOR)):
        kernels.rnea_batch(chain._table, chain.gravity, q, qd, qdd, sign, kernels.FRICTION_GIVEN_SIGN, out, trig)
    r = np.abs(exact) / lim.tau_max
    err = np.abs(np.abs(screened) / lim.tau_max - r) / (1.0 + r)
    assert 0.0 < err.max() < 1e-3 * qk._SCREEN_TOL
