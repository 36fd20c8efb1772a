"""Tests of the human model: body geometry, walking motion and CSV replay."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safestop.human import (
    SSL_NAMES,
    HumanBody,
    HumanMotion,
    HumanSSLs,
    ReplayMotion,
    WalkingMotion,
)

CHEST, HEAD, UA_L, UA_R, FA_L, FA_R = range(6)

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
headings = st.floats(-4 * math.pi, 4 * math.pi, allow_nan=False, allow_infinity=False)
times = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)


@pytest.fixture(scope="module")
def walk() -> WalkingMotion:
    return WalkingMotion()


# -- body geometry -----------------------------------------------------------


def test_names_and_radii_follow_the_spec_order() -> None:
    body = HumanBody()
    assert (
        body.names
        == SSL_NAMES
        == (
            "chest",
            "head",
            "upper_arm_left",
            "upper_arm_right",
            "forearm_left",
            "forearm_right",
        )
    )
    np.testing.assert_array_equal(body.radii, [0.20, 0.12, 0.06, 0.06, 0.06, 0.06])
    assert body.radii.shape == (6,)


def test_radii_cannot_be_mutated_through_the_property() -> None:
    with pytest.raises(ValueError):
        HumanBody().radii[0] = 1.0


def test_chest_is_the_body_axis_from_pelvis_to_neck() -> None:
    a, b = HumanBody().ssl_endpoints(0.3, -0.4, 0.7)
    np.testing.assert_allclose(a[CHEST], [0.3, -0.4, 0.95], atol=1e-15)
    np.testing.assert_allclose(b[CHEST], [0.3, -0.4, 1.45], atol=1e-15)


def test_head_is_a_sphere_on_the_body_axis() -> None:
    a, b = HumanBody().ssl_endpoints(0.3, -0.4, 0.7)
    np.testing.assert_array_equal(a[HEAD], b[HEAD])
    np.testing.assert_allclose(a[HEAD], [0.3, -0.4, 1.62], atol=1e-15)


def test_arms_hang_down_on_both_sides_when_facing_plus_y() -> None:
    # Facing +y, "left" (counter-clockwise +90 deg) is -x.
    a, b = HumanBody().ssl_endpoints(0.5, 0.0, math.pi / 2)
    np.testing.assert_allclose(a[UA_L], [0.3, 0.0, 1.40], atol=1e-12)
    np.testing.assert_allclose(b[UA_L], [0.3, 0.0, 1.10], atol=1e-12)
    np.testing.assert_allclose(a[FA_L], [0.3, 0.0, 1.10], atol=1e-12)
    np.testing.assert_allclose(b[FA_L], [0.3, 0.0, 0.74], atol=1e-12)
    np.testing.assert_allclose(a[UA_R], [0.7, 0.0, 1.40], atol=1e-12)
    np.testing.assert_allclose(b[UA_R], [0.7, 0.0, 1.10], atol=1e-12)
    np.testing.assert_allclose(a[FA_R], [0.7, 0.0, 1.10], atol=1e-12)
    np.testing.assert_allclose(b[FA_R], [0.7, 0.0, 0.74], atol=1e-12)


def test_left_arm_is_counter_clockwise_from_facing_direction_at_heading_zero() -> None:
    a, _ = HumanBody().ssl_endpoints(0.0, 0.0, 0.0)
    np.testing.assert_allclose(a[UA_L], [0.0, 0.2, 1.4], atol=1e-15)
    np.testing.assert_allclose(a[UA_R], [0.0, -0.2, 1.4], atol=1e-15)


def test_segment_lengths_match_the_dimensions() -> None:
    a, b = HumanBody().ssl_endpoints(1.0, 2.0, 0.3)
    lengths = np.linalg.norm(b - a, axis=1)
    np.testing.assert_allclose(lengths, [0.50, 0.0, 0.30, 0.30, 0.36, 0.36], atol=1e-12)
    # The forearm starts at the elbow.
    np.testing.assert_array_equal(b[UA_L], a[FA_L])
    np.testing.assert_array_equal(b[UA_R], a[FA_R])


@given(x=finite, y=finite, heading=headings)
def test_heading_rotates_the_arms_about_the_body_axis(x: float, y: float, heading: float) -> None:
    a, b = HumanBody().ssl_endpoints(x, y, heading)
    left = np.array([-math.sin(heading), math.cos(heading)])  # facing rotated by +90 deg
    for i, side in ((UA_L, 1.0), (FA_L, 1.0), (UA_R, -1.0), (FA_R, -1.0)):
        for p in (a[i], b[i]):
            np.testing.assert_allclose(p[:2] - (x, y), side * 0.2 * left, atol=1e-9)
    # Heights do not depend on the pose.
    np.testing.assert_allclose(a[:, 2], [0.95, 1.62, 1.40, 1.40, 1.10, 1.10], atol=1e-12)
    np.testing.assert_allclose(b[:, 2], [1.45, 1.62, 1.10, 1.10, 0.74, 0.74], atol=1e-12)


@given(
    poses=st.lists(st.tuples(finite, finite, headings), min_size=1, max_size=20),
)
def test_ssl_endpoints_many_matches_the_scalar_version(
    poses: list[tuple[float, float, float]],
) -> None:
    body = HumanBody()
    x, y, h = (np.array(c) for c in zip(*poses, strict=True))
    a, b = body.ssl_endpoints_many(x, y, h)
    assert a.shape == b.shape == (len(poses), 6, 3)
    for k, pose in enumerate(poses):
        a1, b1 = body.ssl_endpoints(*pose)
        np.testing.assert_allclose(a[k], a1, atol=1e-9)
        np.testing.assert_allclose(b[k], b1, atol=1e-9)


def test_custom_dimensions_are_used() -> None:
    body = HumanBody(shoulder_offset=0.25, r_head=0.1, z_head=1.7)
    a, _ = body.ssl_endpoints(0.0, 0.0, 0.0)
    assert a[UA_L, 1] == pytest.approx(0.25)
    assert a[HEAD, 2] == pytest.approx(1.7)
    assert body.radii[HEAD] == 0.1
    assert body.horizontal_reach == pytest.approx(0.25)


def test_body_is_frozen_and_compares_by_value() -> None:
    body = HumanBody()
    with pytest.raises(dataclasses.FrozenInstanceError):
        body.r_head = 0.2  # type: ignore[misc]
    assert body == HumanBody(z_head=1.62)
    assert hash(body) == hash(HumanBody(z_pelvis=0.95))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"r_chest": 0.0}, "HumanBody.r_chest must be > 0, got 0.0"),
        ({"r_head": -0.1}, "HumanBody.r_head must be > 0, got -0.1"),
        ({"upper_arm_length": -0.3}, "HumanBody.upper_arm_length must be >= 0, got -0.3"),
        ({"z_head": math.nan}, "HumanBody.z_head must be finite, got nan"),
        ({"z_neck": 0.9}, "z_neck must be >= HumanBody.z_pelvis"),
        ({"forearm_length": 1.5}, "hands would be below the floor"),
    ],
)
def test_body_rejects_invalid_dimensions_naming_them(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        HumanBody(**kwargs)


def test_body_rejects_non_numbers() -> None:
    with pytest.raises(TypeError, match="HumanBody.r_chest must be a real number, got 'big'"):
        HumanBody(r_chest="big")  # type: ignore[arg-type]


def test_ssl_endpoints_reject_non_finite_pose() -> None:
    with pytest.raises(ValueError, match="heading=nan"):
        HumanBody().ssl_endpoints(0.0, 0.0, math.nan)
    with pytest.raises(ValueError, match="HumanBody.ssl_endpoints_many.x must be finite"):
        HumanBody().ssl_endpoints_many([0.0, math.inf], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="same shape"):
        HumanBody().ssl_endpoints_many([0.0, 1.0], [0.0], [0.0])


# -- walking motion ----------------------------------------------------------


def test_walking_is_a_human_motion_with_body_names_and_radii(walk: WalkingMotion) -> None:
    assert isinstance(walk, HumanMotion)
    assert walk.names == SSL_NAMES
    np.testing.assert_array_equal(walk.radii, HumanBody().radii)
    assert walk.period == 5.0
    assert walk.walk_duration == 2.0
    assert walk.path_length == 2.0


def test_walking_starts_at_y_start_at_rest_facing_plus_y(walk: WalkingMotion) -> None:
    assert walk.pose(0.0) == (0.5, -1.0, math.pi / 2)
    np.testing.assert_array_equal(walk.velocity(0.0), [0.0, 0.0])
    # About to walk towards +y.
    assert walk.velocity(0.1)[1] > 0.0


def test_walking_reaches_y_end_at_two_seconds_with_zero_speed(walk: WalkingMotion) -> None:
    x, y, h = walk.pose(2.0)
    assert (x, y) == (0.5, 1.0)
    assert h == pytest.approx(math.pi / 2)
    np.testing.assert_array_equal(walk.velocity(2.0), [0.0, 0.0])
    # Arrives smoothly: approaching from below, speed goes to zero.
    assert walk.pose(2.0 - 1e-9)[1] == pytest.approx(1.0, abs=1e-12)
    assert np.linalg.norm(walk.velocity(2.0 - 1e-9)) < 1e-6


def test_walking_follows_the_trapezoidal_profile(walk: WalkingMotion) -> None:
    # After acceleration: 0.5 * 1.6 * 0.75 = 0.6 m; after cruise: 0.6 + 0.8 = 1.4 m.
    assert walk.pose(0.75)[1] == pytest.approx(-0.4, abs=1e-12)
    assert walk.pose(1.25)[1] == pytest.approx(0.4, abs=1e-12)
    assert walk.pose(1.0)[1] == pytest.approx(0.0, abs=1e-12)
    # Constant acceleration 1.6 / 0.75 m/s^2.
    assert walk.velocity(0.375)[1] == pytest.approx(0.8)
    assert walk.velocity(1.625)[1] == pytest.approx(0.8)


def test_peak_speed_is_exactly_v_peak_while_cruising(walk: WalkingMotion) -> None:
    v = walk.velocity(np.linspace(0.75, 1.25, 51))
    assert np.all(v[:, 1] == 1.6)
    v = walk.velocity(np.linspace(3.25, 3.75, 51))
    assert np.all(v[:, 1] == -1.6)
    assert np.abs(walk.velocity(np.linspace(0, 10, 10001))).max() == 1.6


@given(t=times)
def test_speed_never_exceeds_v_peak(walk: WalkingMotion, t: float) -> None:
    v = walk.velocity(t)
    assert v[0] == 0.0
    assert abs(v[1]) <= walk.v_peak


@given(t=times, dt=st.floats(1e-6, 0.05))
def test_position_is_continuous_in_time(walk: WalkingMotion, t: float, dt: float) -> None:
    x0, y0, h0 = walk.pose(t)
    x1, y1, h1 = walk.pose(t + dt)
    assert abs(y1 - y0) <= walk.v_peak * dt + 1e-9
    assert abs(h1 - h0) <= math.pi / walk.t_turn * dt + 1e-9
    assert x0 == x1 == 0.5


@pytest.mark.parametrize("t", [0.0, 0.75, 1.25, 2.0, 2.5, 3.25, 3.75, 4.5, 5.0, 10.0])
def test_position_has_no_jump_at_phase_boundaries(walk: WalkingMotion, t: float) -> None:
    eps = 1e-9
    before = np.array(walk.pose(t - eps))
    after = np.array(walk.pose(t + eps))
    np.testing.assert_allclose(before, after, atol=1e-7)
    a0, b0 = walk.ssls(t - eps).a, walk.ssls(t - eps).b
    a1, b1 = walk.ssls(t + eps).a, walk.ssls(t + eps).b
    np.testing.assert_allclose(a0, a1, atol=1e-7)
    np.testing.assert_allclose(b0, b1, atol=1e-7)


@pytest.mark.parametrize(("t0", "new_direction"), [(2.0, -1.0), (4.5, 1.0), (7.0, -1.0)])
def test_heading_flips_by_pi_over_each_turn(
    walk: WalkingMotion, t0: float, new_direction: float
) -> None:
    _, y_start, h_start = walk.pose(t0)
    _, y_end, h_end = walk.pose(t0 + 0.5)
    assert abs(h_end - h_start) == pytest.approx(math.pi)
    # Turning on the spot: same y; new heading points in the new walking direction.
    assert y_start == y_end
    np.testing.assert_allclose([math.cos(h_end), math.sin(h_end)], [0, new_direction], atol=1e-12)
    assert math.copysign(1.0, walk.velocity(t0 + 0.6)[1]) == new_direction
    # Linear turn: half-way through, a quarter turn, facing -x.
    _, _, h_mid = walk.pose(t0 + 0.25)
    np.testing.assert_allclose([math.cos(h_mid), math.sin(h_mid)], [-1, 0], atol=1e-12)


def test_heading_faces_walking_direction_while_walking(walk: WalkingMotion) -> None:
    t = np.concatenate([np.linspace(0.01, 1.99, 50), np.linspace(2.51, 4.49, 50)])
    _, _, h = walk.pose_many(t)
    v = walk.velocity(t)
    facing = np.stack([np.cos(h), np.sin(h)], axis=-1)
    unit_v = v / np.linalg.norm(v, axis=1, keepdims=True)
    np.testing.assert_allclose(facing, unit_v, atol=1e-12)


@given(t=st.floats(-20.0, 20.0), k=st.integers(-3, 3))
def test_walking_is_periodic_with_five_seconds(walk: WalkingMotion, t: float, k: int) -> None:
    p0 = np.array(walk.pose(t))
    p1 = np.array(walk.pose(t + 5.0 * k))
    np.testing.assert_allclose(p1, p0, atol=1e-9)


def test_walking_is_valid_long_after_the_first_periods(walk: WalkingMotion) -> None:
    assert walk.pose(1000.0) == walk.pose(0.0)
    assert walk.pose(12.0)[1] == pytest.approx(1.0)
    assert walk.pose(13.0) == pytest.approx(walk.pose(3.0))


@given(t=times)
def test_x_is_always_x_path(walk: WalkingMotion, t: float) -> None:
    assert walk.pose(t)[0] == 0.5
    x, _, _ = walk.pose_many(np.array([t]))
    assert x[0] == 0.5


@given(ts=st.lists(times, min_size=1, max_size=30))
def test_pose_many_matches_pose(walk: WalkingMotion, ts: list[float]) -> None:
    x, y, h = walk.pose_many(np.array(ts))
    for k, t in enumerate(ts):
        np.testing.assert_allclose([x[k], y[k], h[k]], walk.pose(t), atol=1e-12)


def test_velocity_is_the_derivative_of_position(walk: WalkingMotion) -> None:
    t = np.linspace(0.0, 10.0, 2001)
    dt = 1e-6
    _, y_plus, _ = walk.pose_many(t + dt)
    _, y_minus, _ = walk.pose_many(t - dt)
    np.testing.assert_allclose(walk.velocity(t)[:, 1], (y_plus - y_minus) / (2 * dt), atol=1e-3)
    assert walk.velocity(t.reshape(3, -1)).shape == (3, 667, 2)


def test_ssls_places_the_body_at_the_pose(walk: WalkingMotion) -> None:
    s = walk.ssls(1.3)
    assert isinstance(s, HumanSSLs)
    a, b = walk.body.ssl_endpoints(*walk.pose(1.3))
    np.testing.assert_array_equal(s.a, a)
    np.testing.assert_array_equal(s.b, b)
    assert s.names == SSL_NAMES
    np.testing.assert_array_equal(s.radius, walk.body.radii)


def test_ssls_many_matches_ssls(walk: WalkingMotion) -> None:
    t = np.linspace(-1.0, 11.0, 97)
    s = walk.ssls_many(t)
    assert s.a.shape == s.b.shape == (97, 6, 3)
    for k, tk in enumerate(t):
        one = walk.ssls(tk)
        np.testing.assert_allclose(s.a[k], one.a, atol=1e-12)
        np.testing.assert_allclose(s.b[k], one.b, atol=1e-12)


@given(t=times, dt=st.floats(1e-4, 0.05))
@settings(max_examples=200)
def test_no_ssl_point_moves_faster_than_the_speed_bound(
    walk: WalkingMotion, t: float, dt: float
) -> None:
    s0, s1 = walk.ssls(t), walk.ssls(t + dt)
    step = max(np.linalg.norm(s1.a - s0.a, axis=1).max(), np.linalg.norm(s1.b - s0.b, axis=1).max())
    assert step <= walk.speed_bound * dt + 1e-9


def test_speed_bound_is_v_peak_by_default_and_grows_for_fast_turns() -> None:
    assert WalkingMotion().speed_bound == 1.6
    fast_turn = WalkingMotion(t_turn=0.2)
    assert fast_turn.speed_bound == pytest.approx(math.pi / 0.2 * 0.2)


def test_walking_can_run_from_high_to_low_y() -> None:
    m = WalkingMotion(y_start=1.0, y_end=-1.0)
    assert m.pose(0.0) == (0.5, 1.0, -math.pi / 2)
    assert m.pose(2.0)[1] == -1.0
    assert m.velocity(1.0)[1] == -1.6


def test_consistent_custom_profile_is_accepted() -> None:
    m = WalkingMotion(y_start=0.0, y_end=3.0, v_peak=1.0, t_accel=1.0, t_cruise=2.0, t_turn=1.0)
    assert m.period == 10.0
    assert m.pose(4.0)[1] == 3.0


def test_inconsistent_profile_names_the_parameters() -> None:
    with pytest.raises(ValueError, match="inconsistent speed profile") as info:
        WalkingMotion(t_cruise=0.6)
    for part in ("v_peak=1.6", "t_accel=0.75", "t_cruise=0.6", "y_start=-1.0", "y_end=1.0"):
        assert part in str(info.value)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"v_peak": -1.0}, "WalkingMotion.v_peak must be > 0, got -1.0"),
        ({"t_accel": 0.0}, "WalkingMotion.t_accel must be > 0, got 0.0"),
        ({"t_cruise": -0.5}, "WalkingMotion.t_cruise must be >= 0, got -0.5"),
        ({"t_turn": 0.0}, "WalkingMotion.t_turn must be > 0, got 0.0"),
        ({"x_path": math.inf}, "WalkingMotion.x_path must be finite, got inf"),
        ({"y_end": -1.0}, "y_start and WalkingMotion.y_end must differ"),
    ],
)
def test_walking_rejects_invalid_parameters_naming_them(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        WalkingMotion(**kwargs)


def test_walking_rejects_non_finite_time(walk: WalkingMotion) -> None:
    with pytest.raises(ValueError, match="t must be finite, got nan"):
        walk.ssls(math.nan)
    with pytest.raises(ValueError, match="WalkingMotion.pose_many.t must be finite"):
        walk.pose_many(np.array([0.0, math.inf]))
    with pytest.raises(ValueError, match="WalkingMotion.velocity: t must be finite"):
        walk.velocity([0.0, math.nan])
    with pytest.raises(TypeError, match="WalkingMotion.body must be a HumanBody"):
        WalkingMotion(body=None)  # type: ignore[arg-type]


# -- replay ------------------------------------------------------------------


@pytest.fixture
def walk_csv(tmp_path: Path, walk: WalkingMotion) -> Path:
    path = tmp_path / "walk.csv"
    ReplayMotion.to_csv(path, walk, np.arange(0.0, 5.0 + 1e-9, 0.05))
    return path


def test_csv_has_header_radius_line_and_one_row_per_sample(walk_csv: Path) -> None:
    lines = walk_csv.read_text().splitlines()
    header = lines[0].split(",")
    assert header[:7] == [
        "t",
        "chest_ax",
        "chest_ay",
        "chest_az",
        "chest_bx",
        "chest_by",
        "chest_bz",
    ]
    assert header[-1] == "forearm_right_bz"
    assert len(header) == 1 + 6 * 6
    assert lines[1] == "# radius: 0.2,0.12,0.06,0.06,0.06,0.06"
    assert len(lines) == 2 + 101


def test_csv_round_trip_reproduces_walking_at_the_samples(
    walk_csv: Path, walk: WalkingMotion
) -> None:
    replay = ReplayMotion.from_csv(walk_csv)
    assert replay.names == SSL_NAMES
    np.testing.assert_array_equal(replay.radii, walk.radii)
    samples = np.arange(0.0, 5.0 + 1e-9, 0.05)
    np.testing.assert_array_equal(replay.times, samples)
    expected, got = walk.ssls_many(samples), replay.ssls_many(samples)
    np.testing.assert_array_equal(got.a, expected.a)
    np.testing.assert_array_equal(got.b, expected.b)
    for k in (0, 17, 40, 100):
        one = replay.ssls(samples[k])
        np.testing.assert_array_equal(one.a, expected.a[k])
        np.testing.assert_array_equal(one.b, expected.b[k])


def test_replay_interpolates_linearly_between_samples(walk_csv: Path, walk: WalkingMotion) -> None:
    replay = ReplayMotion.from_csv(walk_csv)
    t0, t1 = 1.0, 1.05  # cruising: walking is linear here, so interpolation is exact
    s0, s1 = walk.ssls(t0), walk.ssls(t1)
    for w in (0.25, 0.5, 0.9):
        s = replay.ssls(t0 + w * (t1 - t0))
        np.testing.assert_allclose(s.a, (1 - w) * s0.a + w * s1.a, atol=1e-12)
        np.testing.assert_allclose(s.b, (1 - w) * s0.b + w * s1.b, atol=1e-12)
        np.testing.assert_allclose(s.a, walk.ssls(t0 + w * (t1 - t0)).a, atol=1e-12)
    # During acceleration the interpolation error stays small (quadratic in the step).
    t = np.linspace(0.0, 5.0, 777)
    np.testing.assert_allclose(replay.ssls_many(t).a, walk.ssls_many(t).a, atol=2e-2)


@pytest.fixture(scope="module")
def coarse_replay(tmp_path_factory: pytest.TempPathFactory) -> ReplayMotion:
    path = tmp_path_factory.mktemp("replay") / "coarse.csv"
    ReplayMotion.to_csv(path, WalkingMotion(), np.linspace(0.0, 5.0, 41))
    return ReplayMotion.from_csv(path)


@given(t=st.floats(-2.0, 7.0))
def test_replay_ssls_many_matches_ssls(coarse_replay: ReplayMotion, t: float) -> None:
    many = coarse_replay.ssls_many(np.array([t]))
    one = coarse_replay.ssls(t)
    np.testing.assert_allclose(many.a[0], one.a, atol=1e-12)
    np.testing.assert_allclose(many.b[0], one.b, atol=1e-12)


def test_replay_holds_first_and_last_sample(walk_csv: Path, walk: WalkingMotion) -> None:
    replay = ReplayMotion.from_csv(walk_csv)
    np.testing.assert_array_equal(replay.ssls(-3.0).a, walk.ssls_many(np.array([0.0])).a[0])
    np.testing.assert_array_equal(replay.ssls(99.0).b, walk.ssls_many(np.array([5.0])).b[0])
    many = replay.ssls_many(np.array([-3.0, 99.0]))
    np.testing.assert_array_equal(many.a[0], replay.ssls(0.0).a)
    np.testing.assert_array_equal(many.a[1], replay.ssls(5.0).a)


def test_replay_results_do_not_alias_the_recording(walk_csv: Path) -> None:
    replay = ReplayMotion.from_csv(walk_csv)
    s = replay.ssls(-1.0)
    s.a[:] = 0.0
    assert replay.ssls(-1.0).a[0, 2] == pytest.approx(0.95)


def test_replay_speed_bound_is_close_to_the_walking_peak(walk_csv: Path) -> None:
    bound = ReplayMotion.from_csv(walk_csv).speed_bound
    assert 1.5 < bound <= 1.6 + 1e-9


def test_replay_with_one_sample_is_constant(tmp_path: Path, walk: WalkingMotion) -> None:
    path = tmp_path / "one.csv"
    ReplayMotion.to_csv(path, walk, [1.0])
    replay = ReplayMotion.from_csv(path)
    np.testing.assert_array_equal(replay.ssls(-5.0).a, replay.ssls(5.0).a)
    assert replay.ssls_many(np.array([0.0, 2.0])).a.shape == (2, 6, 3)
    assert replay.speed_bound == 0.0


def test_from_csv_selects_and_reorders_ssls_by_name(walk_csv: Path) -> None:
    replay = ReplayMotion.from_csv(walk_csv, names=["head", "chest"])
    assert replay.names == ("head", "chest")
    np.testing.assert_array_equal(replay.radii, [0.12, 0.2])
    full = ReplayMotion.from_csv(walk_csv)
    np.testing.assert_array_equal(replay.ssls(1.0).a, full.ssls(1.0).a[[HEAD, CHEST]])


def test_explicit_radii_take_precedence_over_the_file(walk_csv: Path) -> None:
    replay = ReplayMotion.from_csv(walk_csv, radii=[0.3, 0.2, 0.1, 0.1, 0.1, 0.1])
    np.testing.assert_array_equal(replay.radii, [0.3, 0.2, 0.1, 0.1, 0.1, 0.1])


def test_radius_line_is_optional_when_radii_are_given(walk_csv: Path, tmp_path: Path) -> None:
    lines = walk_csv.read_text().splitlines()
    path = tmp_path / "no_radius.csv"
    path.write_text("\n".join([lines[0], *lines[2:]]) + "\n")
    replay = ReplayMotion.from_csv(path, radii=HumanBody().radii)
    np.testing.assert_array_equal(replay.times, ReplayMotion.from_csv(walk_csv).times)
    with pytest.raises(ValueError, match=r"no_radius\.csv: no SSL radii"):
        ReplayMotion.from_csv(path)


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return path


_HEAD = "t,s_ax,s_ay,s_az,s_bx,s_by,s_bz"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            f"{_HEAD}\n# radius: 0.1\n0,0,0,0,0,0,1\n0.2,0,0,0,0,0,1\n0.1,0,0,0,0,0,1\n",
            r"line 5, column 1 \('t'\): time must be strictly increasing, got 0.1 after 0.2",
        ),
        (
            f"{_HEAD}\n# radius: 0.1\n0,0,0,0,0,0,1\n0,0,0,0,0,0,1\n",
            r"line 4, column 1 \('t'\): time must be strictly increasing, got 0.0 after 0.0",
        ),
        (
            "t,s_ax,s_ay,s_az,s_bx,s_by\n# radius: 0.1\n0,0,0,0,0,0\n",
            r"line 1: missing column 's_bz' of SSL 's'",
        ),
        (
            f"{_HEAD}\n# radius: 0.1\n0,0,0,abc,0,0,1\n",
            r"line 3, column 4 \('s_az'\): not a number: 'abc'",
        ),
        (
            f"{_HEAD}\n# radius: 0.1\n0,0,0,0,0, NaN,1\n",
            r"line 3, column 6 \('s_by'\): value must be finite, got 'NaN'",
        ),
        (
            f"{_HEAD}\n# radius: 0.1\n0,0,0,0,0,0,inf\n",
            r"line 3, column 7 \('s_bz'\): value must be finite, got 'inf'",
        ),
        (f"{_HEAD}\n# radius: 0.1\n0,0,0,0,0,0\n", r"line 3: expected 7 fields, got 6"),
        (
            "time,s_ax,s_ay,s_az,s_bx,s_by,s_bz\n# radius: 0.1\n",
            r"line 1, column 1: first column must be 't', got 'time'",
        ),
        ("t,s_ax,s_ay,s_az,s_bx,s_by,s_bz,s_c\n", r"line 1, column 8: unexpected column 's_c'"),
        ("t,s_ax,s_ay,s_az,s_bx,s_by,s_bz,s_ax\n", r"line 1, column 8: duplicate column 's_ax'"),
        (
            f"{_HEAD}\n# radius: -0.1\n0,0,0,0,0,0,1\n",
            r"line 2, radius 1 \('s'\): must be finite and > 0, got '-0.1'",
        ),
        (f"{_HEAD}\n# radius: 0.1,0.2\n0,0,0,0,0,0,1\n", r"line 2: expected 1 radii"),
        (f"{_HEAD}\n# radius: wide\n0,0,0,0,0,0,1\n", r"line 2, radius 1 \('s'\): not a number"),
        (f"{_HEAD}\n# note\n0,0,0,0,0,0,1\n", r"line 2: the only comment line allowed"),
        (f"{_HEAD}\n# radius: 0.1\n", r"no samples after the header"),
        ("", r"line 1: expected a header row"),
        ("t\n# radius: 0.1\n0\n", r"line 1: no SSL columns"),
    ],
)
def test_from_csv_errors_name_file_location_and_value(
    tmp_path: Path, text: str, message: str
) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ValueError, match=r"bad\.csv: " + message) as info:
        ReplayMotion.from_csv(path)
    assert str(path) in str(info.value)


def test_from_csv_rejects_unknown_names_and_bad_radii(walk_csv: Path) -> None:
    with pytest.raises(ValueError, match="no columns for SSL 'leg'"):
        ReplayMotion.from_csv(walk_csv, names=["chest", "leg"])
    with pytest.raises(ValueError, match=r"radii must have shape \(6,\)"):
        ReplayMotion.from_csv(walk_csv, radii=[0.1, 0.2])
    with pytest.raises(ValueError, match=r"radii\[1\] must be > 0, got 0.0"):
        ReplayMotion.from_csv(walk_csv, radii=[0.1, 0.0, 0.1, 0.1, 0.1, 0.1])
    with pytest.raises(ValueError, match="names must be distinct"):
        ReplayMotion.from_csv(walk_csv, names=["chest", "chest"])


def test_blank_lines_in_csv_are_ignored(tmp_path: Path) -> None:
    path = _write(tmp_path, f"{_HEAD}\n# radius: 0.1\n0,0,0,0,0,0,1\n\n1,1,0,0,1,0,1\n\n")
    replay = ReplayMotion.from_csv(path)
    np.testing.assert_allclose(replay.ssls(0.5).a, [[0.5, 0.0, 0.0]])
    assert replay.speed_bound == pytest.approx(1.0)


def test_to_csv_rejects_bad_times(tmp_path: Path, walk: WalkingMotion) -> None:
    with pytest.raises(ValueError, match=r"strictly increasing, got times\[1\]=1.0 then"):
        ReplayMotion.to_csv(tmp_path / "x.csv", walk, [0.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="at least one sample"):
        ReplayMotion.to_csv(tmp_path / "x.csv", walk, [])
    with pytest.raises(ValueError, match="times must be finite, got nan"):
        ReplayMotion.to_csv(tmp_path / "x.csv", walk, [0.0, math.nan])


def test_replay_constructor_validates_arrays() -> None:
    a = np.zeros((2, 1, 3))
    with pytest.raises(ValueError, match=r"ReplayMotion\.b must have shape"):
        ReplayMotion([0.0, 1.0], a, np.zeros((2, 2, 3)), [0.1], ["s"])
    with pytest.raises(ValueError, match=r"ReplayMotion\.times must be strictly increasing"):
        ReplayMotion([1.0, 0.0], a, a, [0.1], ["s"])
    with pytest.raises(ValueError, match=r"ReplayMotion\.a must be finite, got nan"):
        ReplayMotion([0.0, 1.0], np.full((2, 1, 3), np.nan), a, [0.1], ["s"])
    with pytest.raises(NotImplementedError, match="ReplayMotion has no planar pose"):
        ReplayMotion([0.0, 1.0], a, a, [0.1], ["s"]).pose(0.0)


def test_replay_copies_its_inputs() -> None:
    times, a = np.array([0.0, 1.0]), np.zeros((2, 1, 3))
    replay = ReplayMotion(times, a, a, [0.1], ["s"])
    times[1] = 5.0  # still writeable, and the replay is unaffected
    a[1] = 1.0
    assert replay.times[1] == 1.0
    np.testing.assert_array_equal(replay.ssls(1.0).a, [[0.0, 0.0, 0.0]])


def test_human_ssls_checks_shapes() -> None:
    with pytest.raises(ValueError, match="inconsistent shapes"):
        HumanSSLs(np.zeros((6, 3)), np.zeros((5, 3)), np.zeros(6), SSL_NAMES)
