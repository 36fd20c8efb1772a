"""The three readings of "five random points in the joint space" (docs/fidelity.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safestop.config import default_config, parse_config
from safestop.paths.random_trajectory import SAMPLERS, RandomTrajectoryGenerator
from safestop.robot.panda import PANDA_READY
from safestop.study.runner import Task, run_task


@pytest.fixture(scope="module")
def generators(panda):
    return {name: RandomTrajectoryGenerator(panda, PANDA_READY, sampler=name) for name in SAMPLERS}


@given(seed=st.integers(0, 10_000))
@settings(max_examples=25, deadline=None)
def test_literal_sampler_is_seeded_and_stays_within_the_joint_position_limits(generators, panda, seed):
    gen = generators["literal"]
    a, b = gen.sample(seed), gen.sample(seed)
    np.testing.assert_array_equal(a.path.waypoints, b.path.waypoints)
    assert a.rejected == 0 and a.rejected_by == {"velocity": 0, "bench": 0, "torque": 0}
    q = a.path.q(np.linspace(0.0, 1.0, 2001))
    lim = panda.limits
    assert np.all(q >= lim.q_min - 1e-12) and np.all(q <= lim.q_max + 1e-12)
    np.testing.assert_array_equal(a.path.waypoints[0], PANDA_READY)


def test_literal_points_are_the_first_candidates_of_the_other_samplers(generators):
    # All samplers read the same seeded stream: what the literal one keeps, the others examine first.
    for seed in range(5):
        lit = generators["literal"].sample(seed)
        for name in ("datasheet", "torque"):
            s = generators[name].sample(seed)
            if s.rejected == 0:
                np.testing.assert_array_equal(s.path.waypoints, lit.path.waypoints)


def test_rejection_counts_by_reason(generators, panda):
    data = {name: [generators[name].sample(seed) for seed in range(6)] for name in SAMPLERS}
    # The datasheet sampler rejects mostly for the joint speed limit (2 s quintics between far points).
    assert sum(s.rejected_by["velocity"] for s in data["datasheet"]) > 100
    # Without the speed test only the bench (and the torque limits) can reject.
    assert all(s.rejected_by["velocity"] == 0 for s in data["torque"])
    for s in data["torque"]:
        assert s.rejected == s.rejected_by["bench"] + s.rejected_by["torque"]
    # The torque sampler's trajectories break the speed limit the datasheet sampler enforces.
    peak = max(np.max(np.abs(s.path.dq(np.linspace(0, 1, 2001))) / 10.0 / panda.limits.qd_max)
               for s in data["torque"])
    assert peak > 1.0
    for s in data["datasheet"]:
        assert np.max(np.abs(s.path.dq(np.linspace(0, 1, 2001))) / 10.0 / panda.limits.qd_max) <= 1.0 + 1e-9


def test_the_study_row_reports_the_samplers_rejections(generators):
    d = default_config().model_dump(mode="json")
    d["simulation"].update(time_cap=0.3, ideal_tracking=True, verify_stops=False, optimal_reference_every=0)
    for name in SAMPLERS:
        d["trajectory"]["sampler"] = name
        cfg = parse_config(d)
        row = run_task(json.dumps(cfg.model_dump(mode="json"), sort_keys=True), Task(3, "path_consistent", "paper",
                                                                                   "exact"))
        assert row["rejected_trajectories"] == generators[name].sample(3).rejected


def test_unknown_sampler_is_a_named_error(panda):
    with pytest.raises(ValueError, match="sampler must be one of 'datasheet', 'torque', 'literal', got 'uniform'"):
        RandomTrajectoryGenerator(panda, PANDA_READY, sampler="uniform")
    d = default_config().model_dump(mode="json")
    d["trajectory"]["sampler"] = "uniform"
    with pytest.raises(ValueError, match="trajectory.sampler"):
        parse_config(d)


def test_default_sampler_is_the_datasheet_one():
    assert default_config().trajectory.sampler == "datasheet"
    assert RandomTrajectoryGenerator.__init__.__kwdefaults__["sampler"] == "datasheet"
