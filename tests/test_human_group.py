"""Several people: identities, entry and exit, nobody present, the truth a simulation measures,
a tracker over a group, and their configuration (``human.people``, entry times, the latency
check against ``supervisor.max_data_age``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safestop.config import ConfigError, parse_config
from safestop.factory import make_human
from safestop.human import HumanBody, WalkingMotion
from safestop.human.clips import BvhMotion
from safestop.human.group import OUTSIDE, GroupMotion, Person
from safestop.human.tracker import TrackedMotion

WALK = WalkingMotion()
OTHER = WalkingMotion(HumanBody(), x_path=-0.7, y_start=1.0, y_end=-1.0)


def group() -> GroupMotion:
    """Person 4 from the start, person 9 from 2 s until 5 s."""
    return GroupMotion([Person(4, WALK), Person(9, OTHER, enter=2.0, leave=5.0)])


# --- the observation ----------------------------------------------------------------------
def test_observation_concatenates_the_present_people_with_their_identities():
    g = group()
    obs = g.observation(3.0)
    assert obs.a.shape == (12, 3) and obs.radius.shape == (12,)
    assert obs.person.dtype == np.int64
    np.testing.assert_array_equal(obs.person, [4] * 6 + [9] * 6)
    # Each person's SSLs are their own motion's, person 9 on the clock that started when they entered.
    np.testing.assert_array_equal(obs.a[:6], WALK.ssls(3.0).a)
    np.testing.assert_array_equal(obs.b[6:], OTHER.ssls(1.0).b)
    np.testing.assert_array_equal(obs.radius[6:], OTHER.radii)
    assert obs.names[6] == "person_9_chest" and obs.stamp == 3.0
    assert g.observation(3.0, stamp=2.5).stamp == 2.5


@pytest.mark.parametrize(("t", "who"), [(1.999, [4]), (2.0, [4, 9]), (4.999, [4, 9]), (5.0, [4])])
def test_a_person_is_observed_from_entering_until_leaving(t, who):
    obs = group().observation(t)
    assert list(dict.fromkeys(obs.person.tolist())) == who
    assert len(obs.names) == obs.a.shape[0] == 6 * len(who)


def test_nobody_present_is_an_observation_without_ssls_and_with_an_empty_identity_array():
    g = GroupMotion([Person(1, WALK, enter=3.0)])
    obs = g.observation(1.0)
    assert obs.a.shape == (0, 3) and obs.b.shape == (0, 3) and obs.radius.shape == (0,)
    assert obs.person.shape == (0,) and obs.person.dtype == np.int64
    assert obs.names == () and obs.missing == ()
    assert math.isnan(g.pose(1.0)[0])


def test_the_late_person_walks_in_from_the_start_of_their_motion():
    g = GroupMotion([Person(1, WALK, enter=3.0)])
    np.testing.assert_array_equal(g.observation(3.0).a, WALK.ssls(0.0).a)
    assert g.pose(3.5) == WALK.pose(0.5)


# --- the truth ----------------------------------------------------------------------------
def test_the_truth_keeps_every_ssl_and_puts_the_absent_far_outside_the_cell():
    g = group()
    h = g.ssls(1.0)
    assert h.a.shape == (12, 3) and h.names == g.names
    np.testing.assert_array_equal(h.a[:6], WALK.ssls(1.0).a)
    np.testing.assert_array_equal(h.a[6:], np.broadcast_to(OUTSIDE, (6, 3)))
    np.testing.assert_array_equal(g.person, [4] * 6 + [9] * 6)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-3.0, 9.0, allow_nan=False), min_size=1, max_size=6))
def test_the_truth_at_many_times_is_the_truth_at_each(times):
    g = group()
    t = np.array(times)
    many = g.ssls_many(t)
    present = g.present_many(t)
    for i, ti in enumerate(times):
        one = g.ssls(ti)
        np.testing.assert_allclose(many.a[i], one.a, atol=1e-12)
        np.testing.assert_allclose(many.b[i], one.b, atol=1e-12)
        # Present SSLs: those of the observation, in order.
        obs = g.observation(ti)
        np.testing.assert_array_equal(many.a[i][present[i]], obs.a)
        np.testing.assert_array_equal(g.person[present[i]], obs.person)


def test_a_group_that_never_changes_is_periodic_with_its_people():
    assert GroupMotion([Person(1, WALK), Person(2, OTHER)]).period == 5.0
    assert GroupMotion([Person(1, WALK), Person(2, WALK, enter=1.0)]).period is None
    slow = WalkingMotion(HumanBody(), v_peak=0.8, t_accel=2.0, t_cruise=0.5)  # a period of 10 s
    assert GroupMotion([Person(1, WALK), Person(2, slow)]).period == 10.0
    assert GroupMotion([Person(1, WALK), Person(2, BvhMotion("HumanRobotHandover"))]).period is None
    assert GroupMotion([Person(1, WALK), Person(2, OTHER)]).always_seen
    assert not group().always_seen and WALK.always_seen and WALK.person is None


# --- bad input ----------------------------------------------------------------------------
@pytest.mark.parametrize(("make", "error", "match"), [
    (lambda: GroupMotion([Person(1, WALK), Person(1, OTHER)]), ValueError,
     r"people\[1\].identity 1 is already the identity of people\[0\]"),
    (lambda: GroupMotion([]), ValueError, "at least one Person"),
    (lambda: Person(-1, WALK), ValueError, r"identity must be an integer >= 0 \(an int64\), got -1"),
    (lambda: Person(True, WALK), ValueError, r"identity must be an integer >= 0 \(an int64\), got True"),
    (lambda: Person(2**63, WALK), ValueError, r"got 9223372036854775808"),
    (lambda: Person(1, WALK, enter=3.0, leave=3.0), ValueError, r"leave \(3.0 s\) must come after enter"),
    (lambda: Person(1, WALK, enter=math.nan), ValueError, "enter"),
    (lambda: Person(1, group()), TypeError, "one person's motion, got a GroupMotion"),
    (lambda: Person(1, TrackedMotion(WALK, 30.0)), TypeError, "wrap the whole group in one TrackedMotion"),
    (lambda: GroupMotion([WALK]), TypeError, r"people\[0\] must be a Person"),
])
def test_bad_people_are_refused_naming_the_field(make, error, match):
    with pytest.raises(error, match=match):
        make()


# --- a tracker over the group -------------------------------------------------------------
def test_a_tracker_reports_who_was_present_when_its_sample_was_measured():
    tracked = TrackedMotion(group(), rate=30.0, latency=0.05, noise=0.01, seed=2)
    # At 2.04 s the newest delivered sample is number 59, measured at 59/30 = 1.967 s: person 9 absent.
    early = tracked.observation(2.04)
    assert early.stamp < 2.0 and set(early.person.tolist()) == {4}
    late = tracked.observation(2.2)
    assert late.stamp >= 2.0 and set(late.person.tolist()) == {4, 9}
    again = tracked.observation(2.2)
    np.testing.assert_array_equal(late.a, again.a)  # the same noise for the same sample
    exact = group().observation(late.stamp)
    err = late.a - exact.a
    assert 0.0 < np.abs(err).max() < 0.06 and late.names == exact.names


def test_a_tracker_over_one_person_delivers_the_samples_it_delivered_before():
    # The noise of sample k: N(0, noise^2) drawn from (seed, k) over the (2, K, 3) end points.
    tracked = TrackedMotion(WALK, rate=30.0, latency=0.05, noise=0.01, seed=5)
    obs = tracked.observation(1.0)
    k = tracked.sample_index(1.0)
    e = np.random.default_rng((5, k)).normal(0.0, 0.01, size=(2, 6, 3))
    np.testing.assert_array_equal(obs.a, WALK.ssls(k / 30.0).a + e[0])
    assert obs.person is None and obs.names == WALK.names


# --- configuration ------------------------------------------------------------------------
def test_configuration_builds_several_people_and_a_late_one():
    cfg = parse_config({"human": {"people": [
        {"identity": 1}, {"identity": 2, "kind": "bvh", "clip": "PickPlacePointingHuman", "clip_bearing": 3.14,
                          "enter": 2.0}]}}, "t")
    h = make_human(cfg)
    assert isinstance(h, GroupMotion) and h.identities == (1, 2)
    assert h.people[1].enter == 2.0 and isinstance(h.people[1].motion, BvhMotion)
    late = make_human(parse_config({"human": {"identity": 3, "enter": 4.0}}, "t"))
    assert isinstance(late, GroupMotion) and late.identities == (3,) and late.people[0].enter == 4.0
    assert isinstance(make_human(parse_config({}, "t")), WalkingMotion)


def test_a_configuration_of_several_people_survives_a_yaml_round_trip():
    import yaml

    from safestop.config import config_to_yaml

    cfg = parse_config({"human": {"people": [{"identity": 1}, {"identity": 2, "x_path": -0.7, "y_start": 1.0,
                                                                 "y_end": -1.0, "leave": 8.0}]}}, "t")
    assert parse_config(yaml.safe_load(config_to_yaml(cfg)), "t") == cfg


@pytest.mark.parametrize(("human", "match"), [
    ({"people": [{"identity": 1}, {"identity": 1}]},
     r"human.people\[1\].identity: is the identity of people\[0\] already .* \(got 1\)"),
    ({"people": []}, r"human.people: must list at least one person"),
    ({"x_path": 0.7, "people": [{"identity": 1}]},
     r"human.x_path, human.people: is one person's field: with human.people, set it in each person's entry "
     r"\(got 0.7\)"),
    ({"people": [{"enter": 3.0, "leave": 2.0}]},
     r"human.people\[0\].leave, human.people\[0\].enter: the person must leave after entering .* \(got 2.0\)"),
    ({"people": [{"identity": -2}]}, r"human.people\[0\].identity"),
    ({"people": [{"kind": "bvh"}]}, r"human.people\[0\].clip, human.people\[0\].kind: kind bvh needs a clip"),
    ({"people": [{"walk": 1}]}, r"human.people\[0\].walk: unknown key"),
    ({"enter": "soon"}, r"human.enter"),
])
def test_bad_people_configuration_names_the_field_and_the_value(human, match):
    with pytest.raises(ConfigError, match=match):
        parse_config({"human": human}, "t")


def test_a_tracker_older_than_max_data_age_is_refused_on_loading():
    with pytest.raises(ConfigError, match=(
            r"human.tracker_latency, human.tracker_rate, supervisor.max_data_age: the tracker's data is up to "
            r"tracker_latency \+ 1 / tracker_rate = 83.3 ms old .* above supervisor.max_data_age \(20 ms\).*"
            r"at least 0.08333 s.*'max_data_age': 0.02, 'tracker_latency': 0.05, 'tracker_rate': 30.0")):
        parse_config({"human": {"tracker_rate": 30.0, "tracker_latency": 0.05}}, "t")
    # Covered: accepted (the age is below latency + 1 / rate at every cycle).
    cfg = parse_config({"human": {"tracker_rate": 30.0, "tracker_latency": 0.05},
                        "supervisor": {"max_data_age": 0.0834}}, "t")
    assert cfg.supervisor.max_data_age == 0.0834
    # A 100 Hz tracker without latency fits the default 20 ms; with 15 ms latency it does not.
    parse_config({"human": {"tracker_rate": 100.0}}, "t")
    with pytest.raises(ConfigError, match=r"25.0 ms old"):
        parse_config({"human": {"tracker_rate": 100.0, "tracker_latency": 0.015}}, "t")


def test_the_data_a_tracker_delivers_is_never_older_than_the_bound_the_check_uses():
    # Independent of the check: the largest age the supervisor would see over a run at 1 kHz.
    tracked = TrackedMotion(WALK, rate=30.0, latency=0.05)
    ages = [t - tracked.observation(t).stamp for t in np.arange(0.1, 3.0, 1e-3)]
    assert max(ages) <= 0.05 + 1 / 30.0 and max(ages) > 0.05 + 1 / 30.0 - 2e-3


# --- in a simulation ------------------------------------------------------------------------
def _run(panda, sample, path_dynamics, human, cap=3.0, **opts):
    from safestop.simulation import SimulationOptions, simulate
    from safestop.stops import ExactSolver, constraint_set
    from safestop.supervisor.supervisor import SupervisorSettings

    return simulate(panda, sample.path, constraint_set("paper", panda), "path_consistent", ExactSolver(),
                    human=human, settings=SupervisorSettings.paper(), pd=path_dynamics,
                    options=SimulationOptions(time_cap=cap, optimal_reference_every=0, **opts))


def test_a_group_of_one_runs_as_that_person_alone(panda, sample, path_dynamics):
    alone = _run(panda, sample, path_dynamics, WALK)
    one = _run(panda, sample, path_dynamics, GroupMotion([Person(3, WALK)]))
    assert one.summary["cycle_path"] == "compiled" == alone.summary["cycle_path"]
    for k in ("r_stops", "t_time", "contacts_moving", "min_clearance_moving", "cycles"):
        assert one.summary[k] == alone.summary[k] or (k == "t_time" and math.isnan(one.summary[k])), k
    np.testing.assert_array_equal(one.series["clearance"], alone.series["clearance"])


def test_the_clearance_of_two_people_is_the_smaller_of_theirs(panda, sample, path_dynamics):
    # Independent of GroupMotion: each person's clearance to the recorded robot, by forward kinematics.
    from safestop.geometry.segment_distance import closest_points
    from safestop.robot.kinematics import frame_points, ssl_segments

    two = GroupMotion([Person(1, WALK), Person(2, OTHER, enter=1.0)])
    res = _run(panda, sample, path_dynamics, two, cap=2.0)
    data = panda.create_data()
    for k in (500, 1500, 1999):
        pts = frame_points(panda, data, res.series["q"][k])
        a, b = ssl_segments(panda, pts[None])
        gaps = []
        for motion, t in ((WALK, k * 1e-3), (OTHER, k * 1e-3 - 1.0)):
            if t < 0:
                continue
            h = motion.ssls(t)
            d = closest_points(a[0][:, None], b[0][:, None], h.a[None], h.b[None], check=False)[0]
            gaps.append((d - panda.ssl_radii[:, None] - h.radius[None]).min())
        assert res.series["clearance"][k] == pytest.approx(min(gaps), abs=1e-9)


def test_the_person_fields_leave_a_studys_fingerprint_as_it_was_before_them():
    # The fingerprint of the default configuration before human.people, identity, enter, leave:
    # stored study rows of one person keep matching (safestop reproduce reuses them).
    from safestop.study.runner import config_hash

    assert config_hash(parse_config({}, "t")) == "808160eae3fda85c"
    assert config_hash(parse_config({"human": {"enter": 1.0}}, "t")) != "808160eae3fda85c"
    # The library's command of a stop's last period changes a run: it changes the fingerprint.
    assert config_hash(parse_config({"supervisor": {"rest_in_period": "mean"}}, "t")) != "808160eae3fda85c"
