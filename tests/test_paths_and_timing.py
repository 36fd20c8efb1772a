"""Paths q(gamma), the trajectory generator, and the timing laws."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safestop.paths import QuinticPath, RandomTrajectoryGenerator
from safestop.robot.panda import PANDA_READY
from safestop.timing import CubicStopLaw, NominalLaw, ResumeLaw


def test_path_derivatives_match_finite_differences(sample):
    p = sample.path
    g = np.linspace(0.01, 0.99, 97)
    h = 1e-6
    np.testing.assert_allclose(p.dq(g), (p.q(g + h) - p.q(g - h)) / (2 * h), atol=1e-5)
    np.testing.assert_allclose(p.ddq(g), (p.dq(g + h) - p.dq(g - h)) / (2 * h), atol=1e-3)


def test_path_passes_waypoints_at_rest(sample):
    p = sample.path
    for k, g in enumerate(p.waypoint_gammas()):
        np.testing.assert_allclose(p.q(g), p.waypoints[k], atol=1e-12)
        np.testing.assert_allclose(p.dq(g), 0.0, atol=1e-12)


def test_path_is_held_outside_unit_interval(sample):
    p = sample.path
    np.testing.assert_allclose(p.q(1.3), p.waypoints[-1])
    np.testing.assert_allclose(p.dq(-0.2), 0.0)


@given(st.floats(-0.5, 1.5))
def test_scalar_fast_path_equals_vectorised_path(gamma):
    p = QuinticPath(np.linspace(0, 1, 18).reshape(6, 3) ** 2)
    q, dq, ddq = p.state(gamma)
    np.testing.assert_allclose(q, p.q(gamma), atol=1e-12)
    np.testing.assert_allclose(dq, p.dq(gamma), atol=1e-12)
    np.testing.assert_allclose(ddq, p.ddq(gamma), atol=1e-12)


def test_generator_is_reproducible_and_respects_limits(panda):
    gen = RandomTrajectoryGenerator(panda, PANDA_READY)
    a, b = gen.sample(7), gen.sample(7)
    np.testing.assert_array_equal(a.path.waypoints, b.path.waypoints)
    assert a.rejected == b.rejected
    wp = a.path.waypoints
    assert np.all(wp >= panda.limits.q_min) and np.all(wp <= panda.limits.q_max)
    g = np.linspace(0, 1, 5001)
    assert np.all(np.abs(a.path.dq(g) / a.duration) <= panda.limits.qd_max + 1e-12)
    np.testing.assert_allclose(wp[0], PANDA_READY)


def test_generator_rejects_bad_arguments(panda):
    with pytest.raises(ValueError, match="duration"):
        RandomTrajectoryGenerator(panda, PANDA_READY, duration=-1.0)
    with pytest.raises(ValueError, match=r"start\[3\]"):
        RandomTrajectoryGenerator(panda, np.zeros(7))
    with pytest.raises(ValueError, match="seed"):
        RandomTrajectoryGenerator(panda, PANDA_READY).sample(-1)
    with pytest.raises(ValueError, match="waypoints"):
        QuinticPath(np.array([[0.0, np.inf]]))


@settings(max_examples=300, deadline=None)
@given(
    gd0=st.floats(0.0, 0.5),
    gdd0=st.floats(-1.0, 1.0),
    t_s=st.floats(0.01, 2.0),
)
def test_cubic_stop_meets_its_four_boundary_conditions(gd0, gdd0, t_s):
    law = CubicStopLaw(1.0, 0.3, gd0, gdd0, t_s)
    g, gd, gdd = law.state(1.0)
    assert (g, gd, gdd) == pytest.approx((0.3, gd0, gdd0), abs=1e-12)
    # Speed zero at t* + t_s (limit from inside) and at rest after it.
    tau = np.array([t_s * (1 - 1e-9)])
    _, gd_end, _ = law.evaluate(1.0 + tau)
    assert abs(gd_end[0]) < 1e-6 * (1 + gd0 + abs(gdd0))
    assert law.state(1.0 + t_s + 0.1)[1] == 0.0
    assert law.evaluate(1.0 + t_s + 0.1)[0] == pytest.approx(law.gamma_end)


@settings(max_examples=200, deadline=None)
@given(gd0=st.floats(0.01, 0.5), gdd0=st.floats(-1.0, 1.0), t_s=st.floats(0.01, 2.0))
def test_cubic_stop_is_c2_continuous_with_the_law_before(gd0, gdd0, t_s):
    law = CubicStopLaw(0.0, 0.5, gd0, gdd0, t_s)
    # Derivatives by finite differences match the analytic ones inside the stop.
    t = np.linspace(0.0, t_s, 11)[1:-1]
    h = 1e-7 * t_s
    g, gd, gdd = law.evaluate(t)
    gp, gdp, _ = law.evaluate(t + h)
    gm, gdm, _ = law.evaluate(t - h)
    np.testing.assert_allclose(gd, (gp - gm) / (2 * h), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(gdd, (gdp - gdm) / (2 * h), rtol=1e-4, atol=1e-5)


def test_final_motion_sign_is_the_limit_from_inside():
    law = CubicStopLaw(0.0, 0.5, 0.1, 0.0, 0.3)
    assert law.final_motion_sign() == 1.0
    _, gd, _ = law.evaluate(np.array([0.3 - 1e-6]))
    assert gd[0] > 0


def test_resume_law_ramps_to_nominal_rate_smoothly():
    law = ResumeLaw(2.0, 0.4, 0.1, 0.5)
    assert law.state(2.0) == pytest.approx((0.4, 0.0, 0.0))
    g, gd, gdd = law.state(2.5)
    assert gd == pytest.approx(0.1) and gdd == pytest.approx(0.0, abs=1e-12)
    assert g == pytest.approx(0.4 + 0.1 * 0.25)
    nominal = NominalLaw(2.5, g, 0.1)
    assert law.state(3.7)[0] == pytest.approx(nominal.state(3.7)[0])
    t = np.linspace(2.0, 3.0, 1001)
    gv, gdv, _ = law.evaluate(t)
    assert np.all(np.diff(gv) >= 0) and np.all(gdv <= 0.1 + 1e-15)
    for tt in (2.1, 2.3, 2.9):
        assert np.allclose(law.state(tt), [x.item() for x in law.evaluate(tt)])


def test_cubic_stop_rejects_non_positive_stop_time():
    with pytest.raises(ValueError, match="t_s"):
        CubicStopLaw(0.0, 0.0, 0.1, 0.0, 0.0)
    with pytest.raises(ValueError, match="gamma_dot0"):
        CubicStopLaw(0.0, 0.0, float("nan"), 0.0, 0.1)


@settings(max_examples=100, deadline=None)
@given(st.floats(-0.2, 1.2), st.floats(-0.2, 1.2))
def test_compiled_swept_distance_equals_the_numpy_interpolation(path_dynamics, g0, g1):
    from safestop.paths import path_dynamics as mod

    if mod._swept is None:
        pytest.skip("Numba not available")
    ref = np.abs(path_dynamics._w_at(g1) - path_dynamics._w_at(g0))
    np.testing.assert_allclose(mod._swept(path_dynamics.W, path_dynamics.h, g0, g1), ref, rtol=1e-13, atol=1e-15)


@settings(max_examples=100, deadline=None)
@given(st.floats(-0.1, 1.1), st.floats(-2.0, 2.0), st.floats(-5.0, 5.0))
def test_compiled_joint_reference_equals_the_chain_rule_on_the_path(sample, gamma, gd, gdd):
    from safestop.paths import quintic_path as mod

    if mod._reference is None:
        pytest.skip("Numba not available")
    path = sample.path
    q, dq, ddq = path.state(gamma)
    got = mod._reference(path.waypoints, path.delta, gamma, gd, gdd)
    for a, b in zip(got, (q, dq * gd, dq * gdd + ddq * gd * gd)):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13)
