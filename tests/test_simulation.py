"""Closed-loop runs: safety while moving, path consistency, fidelity, determinism."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safestop.human import WalkingMotion
from safestop.simulation import SimulationOptions, simulate
from safestop.stops import ExactSolver, constraint_set
from safestop.supervisor.supervisor import STATE_CODES, State, SupervisorSettings

PAPER = SupervisorSettings.paper()


@pytest.fixture(scope="module")
def runs(panda, sample, path_dynamics):
    out = {}
    for approach in ("path_consistent", "quintic"):
        out[approach] = simulate(panda, sample.path, constraint_set("paper", panda), approach, ExactSolver(),
                                 settings=PAPER, pd=path_dynamics, options=SimulationOptions(time_cap=40.0))
    return out


@pytest.mark.parametrize("approach", ["path_consistent", "quintic"])
def test_no_contact_while_the_robot_moves(runs, approach):
    s = runs[approach].summary
    assert s["completed"]
    assert s["contacts_moving"] == 0
    assert s["min_clearance_moving"] > 0.0
    assert s["r_stops"] >= 1


@pytest.mark.parametrize("approach", ["path_consistent", "quintic"])
def test_executed_torques_stay_within_limits(runs, panda, approach):
    tau = runs[approach].series["tau"]
    assert np.all(np.abs(tau) <= panda.limits.tau_max + 1e-9)
    assert runs[approach].summary["worst_torque_ratio"] <= 1.0 + 5e-3


def test_path_consistent_run_stays_on_the_path(runs, sample):
    res = runs["path_consistent"]
    s = res.summary
    stopping = res.series["state"] == STATE_CODES[State.STOPPING]
    q = res.series["q"][stopping]
    g = np.linspace(0, 1, 20001)
    qp = sample.path.q(g)
    dev = np.sqrt(((q[:, None, :] - qp[None, :, :]) ** 2).sum(-1)).min(axis=1).max()
    # Executed motion: within the controller's tracking error; planned: on the path.
    assert dev <= s["max_tracking_error"] * np.sqrt(7) + 1e-3
    assert s["worst_path_deviation_joint"] < 1e-3


def test_quintic_stops_end_where_they_started(runs):
    res = runs["quintic"]
    state = res.series["state"]
    start = np.flatnonzero(np.diff((state == STATE_CODES[State.STOPPING]).astype(int)) == 1) + 1
    end = np.flatnonzero(np.diff((state == STATE_CODES[State.STOPPING]).astype(int)) == -1) + 1
    q_ref = res.series["q_ref"]
    assert start.size >= 1
    for s, e in zip(start, end):
        np.testing.assert_allclose(q_ref[e], q_ref[s], atol=1e-9)


def test_nominal_run_without_a_person_never_saturates(panda, sample, path_dynamics):
    far = WalkingMotion(x_path=6.0)
    res = simulate(panda, sample.path, constraint_set("paper", panda), "path_consistent", ExactSolver(),
                   human=far, settings=PAPER, pd=path_dynamics, options=SimulationOptions(time_cap=12.0))
    s = res.summary
    assert s["completed"] and s["t_time"] == pytest.approx(10.0, abs=1e-9)
    assert s["r_stops"] == 0 and s["saturated_cycles"] == 0
    # Computed torque with a 1 ms zero-order hold: a few mrad at the peaks of the nominal motion.
    assert s["max_tracking_error"] < 1e-2


def test_same_seed_gives_the_same_run_bit_for_bit(panda, sample, path_dynamics):
    opts = SimulationOptions(time_cap=2.5, verify_stops=False)
    a = simulate(panda, sample.path, constraint_set("paper", panda), "quintic", ExactSolver(),
                 pd=path_dynamics, options=opts)
    b = simulate(panda, sample.path, constraint_set("paper", panda), "quintic", ExactSolver(),
                 pd=path_dynamics, options=opts)
    assert a.summary["verified_stops_refined"] >= 1  # the library's supervisor, verified stops on
    for key in ("q", "qd", "tau", "t_s", "r_sz", "state"):
        np.testing.assert_array_equal(a.series[key], b.series[key])


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=7, max_size=7), st.sampled_from([1e-3, 1e-2, 0.5]))
def test_compiled_plant_friction_equals_the_numpy_reference(panda, qd, smoothing):
    from safestop.simulation import plant

    if plant._linear_friction is None:
        pytest.skip("Numba not available")
    f = panda.friction
    qd = np.array(qd) * np.array([1.0, 1e-3, 1e-4, 1.0, 1e-3, 1.0, 1.0])  # some inside the smoothing band
    got = plant._linear_friction(f.viscous, f.coulomb, qd, 1.0 / smoothing)
    ref = plant._linear_friction_numpy(f.viscous, f.coulomb, qd, 1.0 / smoothing)
    np.testing.assert_allclose(got, ref, rtol=1e-14, atol=1e-15)
