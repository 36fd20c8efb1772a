"""The Panda model against the reference values computed with Pinocchio (same parameters)."""

from __future__ import annotations

import numpy as np
import pytest

from safestop.robot import (
    SSLSpec,
    aba,
    build_panda,
    crba,
    end_cap_speed,
    frame_points,
    frame_points_and_velocities,
    gravity,
    nonlinear_effects,
    rnea,
)


@pytest.fixture(scope="module")
def panda_at_origin():
    # The reference values have the base at the world origin.
    return build_panda(base_position=(0.0, 0.0, 0.0))


def _configs(reference_values):
    for c in reference_values["configurations"]:
        yield c["name"], np.array(c["q"]), np.array(c["dq"]), np.array(c["ddq"]), c["pinocchio_phat"]


def test_gravity_mass_matrix_and_torques_match_reference(panda_at_origin, reference_values):
    r = panda_at_origin
    d = r.create_data()
    for name, q, dq, ddq, ref in _configs(reference_values):
        np.testing.assert_allclose(gravity(r, d, q), ref["g_g0_9.81"], atol=1e-9, err_msg=name)
        np.testing.assert_allclose(crba(r, d, q), np.array(ref["M"]), atol=1e-9, err_msg=name)
        np.testing.assert_allclose(nonlinear_effects(r, d, q, dq) - gravity(r, d, q), ref["c_times_dq"],
                                   atol=1e-9, err_msg=name)
        np.testing.assert_allclose(rnea(r, d, q, dq, ddq, friction=False), ref["tau_rnea_g0_9.81"],
                                   atol=1e-9, err_msg=name)


def test_sigmoid_friction_matches_reference(reference_values):
    r = build_panda(friction="sigmoid")
    for name, _, dq, _, ref in _configs(reference_values):
        np.testing.assert_allclose(r.friction.torque(dq), ref["tau_friction"], atol=1e-9, err_msg=name)


def test_flange_position_matches_reference(reference_values):
    r = build_panda(base_position=(0.0, 0.0, 0.0), ssls=(SSLSpec("f", "flange", "flange", 0.0),))
    d = r.create_data()
    for name, q, _, _, ref in _configs(reference_values):
        p = frame_points(r, d, q)[r.point_frames.index("flange")]
        np.testing.assert_allclose(p, ref["flange_position"], atol=1e-9, err_msg=name)


def test_linear_friction_is_eq7_viscous_plus_coulomb(panda):
    qd = np.array([0.5, -0.2, 0.0, 1.0, -1.0, 0.3, -0.1])
    f = panda.friction
    np.testing.assert_allclose(f.torque(qd), f.viscous * qd + f.coulomb * np.sign(qd))
    # The Coulomb sign can be overridden (final instant of a stop).
    np.testing.assert_allclose(f.torque(np.zeros(7), np.ones(7)), f.coulomb)


def test_aba_inverts_rnea_with_friction(panda):
    rng = np.random.default_rng(0)
    d = panda.create_data()
    for _ in range(20):
        q = rng.uniform(panda.limits.q_min, panda.limits.q_max)
        qd, qdd = rng.normal(size=7), rng.normal(size=7)
        tau = rnea(panda, d, q, qd, qdd)
        np.testing.assert_allclose(aba(panda, d, q, qd, tau), qdd, atol=1e-8)


def test_base_placement_shifts_every_frame(panda, panda_at_origin):
    q = np.array([0.3, -0.4, 0.2, -2.0, 0.1, 1.5, 0.5])
    a = frame_points(panda, panda.create_data(), q)
    b = frame_points(panda_at_origin, panda_at_origin.create_data(), q)
    np.testing.assert_allclose(a - b, np.tile([0.0, 0.0, 0.8], (a.shape[0], 1)), atol=1e-12)


def test_end_cap_speed_matches_finite_differences(panda):
    rng = np.random.default_rng(3)
    d = panda.create_data()
    radii = panda.ssl_radii
    idx = panda.ssl_point_index
    for _ in range(10):
        q = rng.uniform(panda.limits.q_min, panda.limits.q_max)
        qd = rng.normal(size=7)
        pos, vel = frame_points_and_velocities(panda, d, q, qd)
        speed = end_cap_speed(panda, pos, vel)
        h = 1e-6

        def caps(qq):
            p = frame_points(panda, d, qq)
            a, b = p[idx[:, 0]], p[idx[:, 1]]
            u = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
            return a - radii[:, None] * u, b + radii[:, None] * u

        ap, bp = caps(q + h * qd)
        am, bm = caps(q - h * qd)
        fd = np.maximum(np.linalg.norm(ap - am, axis=1), np.linalg.norm(bp - bm, axis=1)) / (2 * h)
        np.testing.assert_allclose(speed, fd, rtol=1e-6, atol=1e-8)


def test_ssl_table_naming_a_missing_frame_is_rejected():
    with pytest.raises(ValueError, match="'elbow_frame' is not a frame"):
        build_panda(ssls=(SSLSpec("bad", "link0", "elbow_frame", 0.1),))


def test_negative_ssl_radius_is_rejected():
    with pytest.raises(ValueError, match="radius"):
        SSLSpec("bad", "link0", "link2", -0.1)


def test_configuration_check_names_argument_and_value(panda):
    with pytest.raises(ValueError, match=r"q\[3\] must be finite"):
        panda.check_configuration("q", [0, 0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match=r"start\[3\] = 0.5 rad is outside the joint limits"):
        panda.check_configuration("start", [0, 0, 0, 0.5, 0, 1, 0], within_limits=True)
    with pytest.raises(ValueError, match=r"shape"):
        panda.check_configuration("q", [0, 0, 0])
