"""Robust stops: the regressor's bound, the robust stop problems and their verification.

The bound is checked against Pinocchio (its joint torque regressor, and its RNEA on models
perturbed inside the set); the stops against the true plant's model, a robot carrying a payload.
"""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safestop.config import ConfigError, parse_config
from safestop.robot.bundled import load_robot
from safestop.robot.chain import default_chain
from safestop.robot.regressor import RegressorBox
from safestop.robot.uncertainty import (
    ModelUncertainty,
    PayloadInterval,
    link_parameters,
    parameter_box,
    payload_frame,
    with_payload,
)
from safestop.stops.constraints import constraint_set
from safestop.stops.planners import make_planner
from safestop.stops.solvers import make_solver
from safestop.stops.verify import verify_stop

BOX = ((-0.03, -0.02, 0.0), (0.02, 0.03, 0.1))
UNC = ModelUncertainty(PayloadInterval(0.5, 3.0, *BOX), link_relative=0.1, friction_relative=0.2)


@pytest.fixture(scope="module", params=["panda", "ur5"])
def robot(request):
    return load_robot(request.param)


def _states(n: int, nq: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.5, 1.5, (n, nq)), rng.uniform(-2, 2, (n, nq)), rng.uniform(-5, 5, (n, nq))


def _flange_to_joint(placement: pin.SE3) -> np.ndarray:
    """The 10x10 map of dynamic parameters from the payload's frame to its joint's, built with
    Pinocchio's own inertia transformation on ten independent physical inertias."""
    src, dst = [], []
    for _ in range(10):
        inertia = pin.Inertia.Random()
        src.append(inertia.toDynamicParameters())
        dst.append(placement.act(inertia).toDynamicParameters())
    return np.linalg.solve(np.array(src), np.array(dst)).T


def test_regressor_box_matches_pinocchios_regressor(robot):
    box = parameter_box(robot, UNC)
    q, qd, qdd = _states(6, robot.nq)
    shift, bound = RegressorBox(robot, box).evaluate(q, qd, qdd)
    m = robot.pin_model
    d = m.createData()
    joint, placement = payload_frame(robot, None)
    T = _flange_to_joint(placement)
    for t in range(q.shape[0]):
        Y = pin.computeJointTorqueRegressor(m, d, q[t], qd[t], qdd[t])
        blocks = [Y[:, 10 * i:10 * i + 10] for i in range(robot.nq)] + [Y[:, 10 * joint:10 * joint + 10] @ T]
        ref_shift = sum(b @ box.offset[k] for k, b in enumerate(blocks))
        ref_bound = sum(np.abs(b) @ box.half[k] for k, b in enumerate(blocks))
        scale = 1.0 + np.abs(ref_bound).max()
        assert np.abs(shift[t] - ref_shift).max() < 1e-9 * scale
        assert np.abs(bound[t] - ref_bound).max() < 1e-9 * scale


def test_payload_shift_is_pinocchios_rnea_with_the_payload(robot):
    c = np.array([0.01, -0.02, 0.07])
    heavy = with_payload(robot, 2.5, c)
    box = parameter_box(robot, ModelUncertainty(PayloadInterval(2.5, 2.5, tuple(c), tuple(c))))
    q, qd, qdd = _states(4, robot.nq, 1)
    shift, bound = RegressorBox(robot, box).evaluate(q, qd, qdd)
    m, mh = robot.pin_model, heavy.pin_model
    d, dh = m.createData(), mh.createData()
    for t in range(q.shape[0]):
        ref = pin.rnea(mh, dh, q[t], qd[t], qdd[t]) - pin.rnea(m, d, q[t], qd[t], qdd[t])
        assert np.abs(shift[t] - ref).max() < 1e-9
    assert np.abs(bound).max() < 1e-9  # a single model: no width


def _perturbed(robot, rng, unc: ModelUncertainty, vertex: bool):
    """A model of the set: link parameters scaled per entry, a point-mass payload, friction scaled."""
    model = robot.pin_model.copy()
    rho = unc.link_relative
    pi0 = link_parameters(robot)
    for j in range(robot.nq):
        eps = rng.choice([-1.0, 1.0], 10) if vertex else rng.uniform(-1.0, 1.0, 10)
        model.inertias[j + 1] = pin.Inertia.FromDynamicParameters(pi0[j] * (1.0 + rho * eps))
    p = unc.payload
    if vertex:
        m, c = p.vertices()[int(rng.integers(len(p.vertices())))]
    else:
        m, c = p.sample(rng)
    joint, placement = payload_frame(robot, p.frame)
    model.inertias[joint + 1] = model.inertias[joint + 1] + placement.act(pin.Inertia(m, c, np.zeros((3, 3))))
    f = 1.0 + unc.friction_relative * (rng.choice([-1.0, 1.0], 2) if vertex else rng.uniform(-1.0, 1.0, 2))
    return model, robot.friction.viscous * f[0], robot.friction.coulomb * f[1]


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), vertex=st.booleans(), name=st.sampled_from(["panda", "ur5"]))
def test_bound_covers_every_model_of_the_set(seed, vertex, name):
    """|tau| of any model drawn in the set (Pinocchio's RNEA, friction written out) <= the bound."""
    robot = load_robot(name)
    rng = np.random.default_rng(seed)
    model, fv, fc = _perturbed(robot, rng, UNC, vertex)
    data = model.createData()
    q, qd, qdd = _states(3, robot.nq, seed)
    sign = np.sign(qd)
    nominal = np.array([pin.rnea(robot.pin_model, robot.create_data(), *x) for x in zip(q, qd, qdd)])
    tau0 = nominal + robot.friction.viscous * qd + robot.friction.coulomb * sign
    bound = RegressorBox(robot, parameter_box(robot, UNC)).torque_bound(tau0, q, qd, qdd, sign)
    for t in range(q.shape[0]):
        tau = pin.rnea(model, data, q[t], qd[t], qdd[t]) + fv * qd[t] + fc * sign[t]
        assert np.all(np.abs(tau) <= bound[t] * (1 + 1e-12) + 1e-9)


def test_bound_is_reached_at_a_vertex_of_the_box():
    """Exactness: the links' box vertex sign(Y_i) reaches joint i's bound (links only, as the
    payload's hull is not a set of physical payloads at its vertices)."""
    robot = load_robot("panda")
    unc = ModelUncertainty(link_relative=0.1)
    q, qd, qdd = _states(1, robot.nq, 5)
    m = robot.pin_model
    Y = pin.computeJointTorqueRegressor(m, m.createData(), q[0], qd[0], qdd[0])
    pi0 = link_parameters(robot).ravel()
    _, bound = RegressorBox(robot, parameter_box(robot, unc)).evaluate(q, qd, qdd)
    for i in range(robot.nq):
        vertex = pi0 + np.sign(Y[i]) * 0.1 * np.abs(pi0)
        assert abs((Y[i] @ vertex - Y[i] @ pi0) - bound[0, i]) < 1e-9 * (1 + bound[0, i])


def test_payload_hull_holds_every_solid_inside_the_box():
    p = PayloadInterval(0.2, 2.0, *BOX)
    lo, hi = p.hull()
    rng = np.random.default_rng(0)
    for _ in range(200):
        # A solid: 20 point masses anywhere in the box, of total mass in the interval.
        w = rng.dirichlet(np.ones(20)) * rng.uniform(p.mass_min, p.mass_max)
        pts = rng.uniform(np.array(p.box_min), np.array(p.box_max), (20, 3))
        total = pin.Inertia.Zero()
        for mk, ck in zip(w, pts):
            total += pin.Inertia(mk, ck, np.zeros((3, 3)))
        pi = total.toDynamicParameters()
        assert np.all(pi >= lo - 1e-12) and np.all(pi <= hi + 1e-12)
    for m, c in p.vertices():  # and the hull is tight: its ends are reached by point masses
        pi = pin.Inertia(m, c, np.zeros((3, 3))).toDynamicParameters()
        assert np.all(pi >= lo - 1e-12) and np.all(pi <= hi + 1e-12)
    assert lo[0] == 0.2 and hi[0] == 2.0 and hi[3] == pytest.approx(2.0 * 0.1)


@pytest.fixture(scope="module")
def panda_path():
    from safestop.paths.path_dynamics import PathDynamics
    from safestop.paths.random_trajectory import RandomTrajectoryGenerator
    from safestop.robot.panda import PANDA_READY, build_panda

    robot = build_panda()
    sample = RandomTrajectoryGenerator(robot, PANDA_READY).sample(1)
    return robot, sample.path, PathDynamics(robot, sample.path, nodes_per_segment=1000)


STATES = [(0.45, 0.15, 0.0), (0.7, 0.2, 0.0), (0.3, 0.25, 0.0)]


@pytest.mark.parametrize("approach", ["path_consistent", "quintic", "time_optimal"])
def test_robust_stop_meets_the_limits_of_every_payload_vertex(panda_path, approach):
    """The robust stop, judged on the true plant's model (the robot with a payload at each vertex
    of the set, nominal limits), has no torque-limit violation; the nominal stop has."""
    robot, path, pd = panda_path
    payload = PayloadInterval(0.0, 3.0, *BOX)
    robust = constraint_set("paper", robot, uncertainty=ModelUncertainty(payload))
    nominal = constraint_set("paper", robot)
    solver = make_solver("exact")
    plants = [with_payload(robot, m, c) for m, c in payload.vertices() if m > 0]
    worst_robust, worst_nominal = 0.0, 0.0
    for state in STATES:
        for cs in (robust, nominal):
            prob = make_planner(approach, pd, cs).problem(0.0, *state)
            res = solver.solve(prob, 0.3)
            assert res.feasible
            stop = prob.stop(res.t_s)
            own = verify_stop(robot, stop, cs, path, path_deviation=False).worst_torque_ratio
            true = max(verify_stop(p, stop, constraint_set("paper", p), path, path_deviation=False).worst_torque_ratio
                       for p in plants)
            if cs is robust:
                assert true <= own * (1 + 1e-9) + 1e-12  # the set's bound covers every vertex plant
                worst_robust = max(worst_robust, true)
            else:
                worst_nominal = max(worst_nominal, true)
    tol = 0.02 if approach == "time_optimal" else 0.005  # the searches' own sampling tolerance
    assert worst_robust <= 1.0 + tol
    assert worst_nominal > 1.5


def test_robust_stop_takes_longer_and_grows_with_the_interval(panda_path):
    robot, _, pd = panda_path
    solver = make_solver("exact")
    times = []
    for kg in (0.0, 1.0, 3.0):
        unc = ModelUncertainty(PayloadInterval(0.0, kg, *BOX)) if kg else None
        prob = make_planner("path_consistent", pd, constraint_set("paper", robot, uncertainty=unc)).problem(
            0.0, 0.7, 0.2, 0.0)
        times.append(solver.solve(prob, 0.3).t_s)
    assert times[0] < times[1] < times[2]


def test_compiled_and_numpy_robust_tests_agree(panda_path):
    robot, _, pd = panda_path
    cs = constraint_set("paper", robot, uncertainty=UNC)
    prob = make_planner("path_consistent", pd, cs).problem(0.0, 0.45, 0.15, 0.0)
    for t_s in (0.02, 0.05, 0.2):
        v_kernel = prob._kernel.violation(prob._args(), t_s, False, prob._bt)
        v_numpy = float(np.max(prob.ratios(t_s))) - 1.0
        assert v_kernel == pytest.approx(v_numpy, abs=1e-9)


def test_empty_uncertainty_is_the_nominal_set():
    robot = load_robot("panda")
    cs = constraint_set("paper", robot, uncertainty=ModelUncertainty())
    assert not cs.robust and cs.box(robot) is None


@pytest.mark.parametrize("kwargs, field", [
    (dict(mass_min=2.0, mass_max=1.0), "mass_min"),
    (dict(mass_min=-1.0, mass_max=1.0), "mass_min"),
    (dict(mass_min=0.0, mass_max=1.0, box_min=(0, 0.1, 0), box_max=(0.1, 0, 0)), "box_min[1]"),
    (dict(mass_min=0.0, mass_max=1.0, box_min=(0, 0)), "box_min"),
])
def test_bad_payload_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match="PayloadInterval." + re.escape(field)):
        PayloadInterval(**kwargs)


@pytest.mark.parametrize("kwargs, field", [
    (dict(link_relative=1.0), "link_relative"), (dict(link_relative=(0.1, 1.5)), r"link_relative\[1\]"),
    (dict(friction_relative=-0.1), "friction_relative"),
])
def test_bad_relative_interval_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"ModelUncertainty.{field}"):
        ModelUncertainty(**kwargs)


@pytest.mark.parametrize("section, field", [
    ({"payload_mass": [3, 1]}, "stop.uncertainty.payload_mass"),
    ({"payload_mass": [-1, 1]}, r"stop.uncertainty.payload_mass\[0\]"),
    ({"payload_box_min": [0, 0.1, 0], "payload_box_max": [0.1, 0, 0]}, r"stop.uncertainty.payload_box_min\[1\]"),
    ({"link_relative": 1.0}, "stop.uncertainty.link_relative"),
    ({"friction_relative": 2.0}, "stop.uncertainty.friction_relative"),
])
def test_bad_uncertainty_config_names_the_field(section, field):
    with pytest.raises(ConfigError, match=field):
        parse_config({"stop": {"uncertainty": section}})


def test_config_uncertainty_reaches_the_constraints():
    from safestop.factory import make_constraints, make_robot

    cfg = parse_config({"stop": {"uncertainty": {"payload_mass": [0, 2], "link_relative": 0.05}}})
    robot = make_robot(cfg)
    cs = make_constraints(cfg, robot, "franka")
    assert cs.robust and cs.acceleration is not None
    assert cs.box(robot).half[-1, 0] == 1.0  # the payload's mass: 1 +- 1 kg
    assert not make_constraints(parse_config({}), robot, "paper").robust


def test_robust_preset_loads():
    from safestop.presets import load_preset

    cfg = load_preset("robust-payload")
    assert cfg.stop.uncertainty.payload_mass == (0.0, 3.0)


@pytest.mark.parametrize("robot_name, frame, why", [
    ("panda", "nope", "is not a frame of robot"),
    ("panda", "link3", "is not fixed to the last link"),
    ("ur5", "flange", "is not a frame of robot"),
])
def test_bad_payload_frame_is_refused_when_the_config_loads(robot_name, frame, why):
    """The frame is checked against the robot's description by parse_config itself, not later
    when the constraint set is built: the message names the field and the value."""
    data = {"robot": {"description": robot_name},
            "stop": {"uncertainty": {"payload_mass": [0, 1], "payload_frame": frame}}}
    with pytest.raises(ConfigError, match=rf"stop.uncertainty.payload_frame.*{why}.*{frame!r}|"
                                          rf"stop.uncertainty.payload_frame.*{frame!r}.*{why}"):
        parse_config(data)


def test_good_payload_frame_loads():
    cfg = parse_config({"robot": {"description": "ur5"},
                        "stop": {"uncertainty": {"payload_mass": [0, 1], "payload_frame": "tool0"}}})
    assert cfg.stop.uncertainty.payload_frame == "tool0"


def _pinocchio_torque_bound(robot, unc: ModelUncertainty, q, qd, qdd, sign) -> np.ndarray:
    """The reference of the bound, written from Pinocchio alone: its RNEA with friction, and its
    joint torque regressor Y: |tau + Y pi_offset| + |Y| d + rho_f (|F_v qd| + f_c |sign|)."""
    box = parameter_box(robot, unc)
    m = robot.pin_model
    d = m.createData()
    joint, placement = payload_frame(robot, None)
    T = _flange_to_joint(placement)
    fv, fc = robot.friction.viscous, robot.friction.coulomb
    out = []
    for t in range(q.shape[0]):
        Y = pin.computeJointTorqueRegressor(m, d, q[t], qd[t], qdd[t])
        blocks = [Y[:, 10 * i:10 * i + 10] for i in range(robot.nq)]
        if unc.payload is not None:
            blocks.append(Y[:, 10 * joint:10 * joint + 10] @ T)
        tau = pin.rnea(m, d, q[t], qd[t], qdd[t]) + fv * qd[t] + fc * sign[t]
        shift = sum(b @ box.offset[k] for k, b in enumerate(blocks))
        half = sum(np.abs(b) @ box.half[k] for k, b in enumerate(blocks))
        out.append(np.abs(tau + shift) + half + unc.friction_relative * (np.abs(fv * qd[t]) + fc * np.abs(sign[t])))
    return np.array(out)


@pytest.mark.parametrize("unc", [UNC, ModelUncertainty(PayloadInterval(0.0, 3.0, *BOX))],
                         ids=["payload+links+friction", "payload only"])
def test_torque_bound_kernel_is_pinocchios_regressor_bound(robot, unc):
    """The one kernel of the bound (box_bound_into, also inside approach (2)'s compiled search),
    against the formula written from Pinocchio's regressor; 40 states, more than a work block."""
    q, qd, qdd = _states(40, robot.nq, 3)
    sign = np.sign(qd)
    sign[::7] = 0.0
    tau0 = np.array([pin.rnea(robot.pin_model, robot.create_data(), *x) for x in zip(q, qd, qdd)])
    tau0 += robot.friction.viscous * qd + robot.friction.coulomb * sign
    got = RegressorBox(robot, parameter_box(robot, unc)).torque_bound(tau0, q, qd, qdd, sign)
    ref = _pinocchio_torque_bound(robot, unc, q, qd, qdd, sign)
    assert np.abs(got - ref).max() < 1e-9 * (1.0 + np.abs(ref).max())


@pytest.mark.parametrize("unc", [UNC, ModelUncertainty(PayloadInterval(0.0, 3.0, *BOX))],
                         ids=["payload+links+friction", "payload only"])
def test_bound_sharing_the_rnea_is_pinocchios_regressor_bound(robot, unc):
    """The bound that reads the compiled RNEA's frames and motion (chain_bound: the dense
    verification; box_bound_after_rnea: approach (2)'s search) against the formula written from
    Pinocchio's regressor; 40 states, three whole chunks of the RNEA and a partial one."""
    chain = default_chain(robot)
    if chain is None:
        pytest.skip("needs the compiled chain (Numba)")
    q, qd, qdd = _states(40, robot.nq, 5)
    sign = np.sign(qd)
    sign[::5] = 0.0
    rb = RegressorBox(robot, parameter_box(robot, unc))
    got = rb.chain_bound(chain, q, qd, qdd, sign)
    ref = _pinocchio_torque_bound(robot, unc, q, qd, qdd, sign)
    assert np.abs(got - ref).max() < 1e-9 * (1.0 + np.abs(ref).max())
    # The two forms of the one bound differ by the order of a few additions only.
    alone = rb.torque_bound(chain.rnea(q, qd, qdd, sign), q, qd, qdd, sign)
    assert np.abs(got - alone).max() < 1e-12 * (1.0 + np.abs(alone).max())


@pytest.mark.parametrize("approach", ["path_consistent", "quintic"])
def test_robust_dense_verification_with_the_compiled_chain_is_pinocchios(panda_path, approach):
    """verify_stop over a set: with the compiled chain (one pass, RNEA and bound) the same worst
    ratio and joint as with Pinocchio's RNEA and the bound alone, on a robust stop."""
    robot, path, pd = panda_path
    cs = constraint_set("paper", robot, uncertainty=UNC)
    prob = make_planner(approach, pd, cs).problem(0.0, *STATES[0])
    stop = prob.stop(make_solver("exact").solve(prob, 0.3).t_s)
    fast = verify_stop(robot, stop, cs, path, path_deviation=False, chain=default_chain(robot))
    ref = verify_stop(robot, stop, cs, path, path_deviation=False)
    assert fast.worst_torque_ratio == pytest.approx(ref.worst_torque_ratio, rel=1e-9)
    assert fast.worst_joint == ref.worst_joint
    # At its set's limit (approach (2): up to 1 % between its 20 planning instants, docs/method.md).
    assert 0.9 < ref.worst_torque_ratio < 1.01


@pytest.mark.parametrize("state", STATES)
def test_compiled_robust_quintic_search_meets_pinocchios_bound(panda_path, state):
    """Approach (2)'s fused compiled search over the set: its test's value at any t_s is the
    largest ratio of Pinocchio's bound over the instants minus 1, and the t_s it finds is the
    boundary of that reference to within the solver's tolerance (feasible at t_s, not 2 tol
    before); the NumPy search (no compiled chain) finds the same boundary."""
    from safestop.stops.quintic import QuinticStopProblem

    robot, path, pd = panda_path
    cs = constraint_set("paper", robot, uncertainty=UNC)
    prob = make_planner("quintic", pd, cs).problem(0.0, *state)
    assert prob.chain is not None and prob._box is not None

    def reference(t_s: float) -> float:
        st = prob.stop(t_s)
        q, qd, qdd = st.joint_state(prob.t_start + prob._u * t_s)
        sign = np.sign(qd)
        sign[-1] = st._final_sign
        return float((_pinocchio_torque_bound(robot, UNC, q, qd, qdd, sign) / cs.tau_max).max()) - 1.0

    for t_s in (0.03, 0.1, 0.25):
        prob._known = None
        assert prob.violation(t_s) == pytest.approx(reference(t_s), abs=1e-9)
    solver = make_solver("exact")
    res = solver.solve(prob, 0.3)
    assert res.feasible
    assert reference(res.t_s) <= 1e-9
    assert reference(res.t_s - 2 * solver.tol) > 0.0
    numpy_prob = QuinticStopProblem(robot, cs, 0.0, prob.q0, prob.qd0, prob.qdd0, prob.gamma_at_start, chain=None)
    assert solver.solve(numpy_prob, 0.3).t_s == pytest.approx(res.t_s, abs=2 * solver.tol)


@settings(max_examples=30, deadline=None)
@given(gamma=st.floats(0.05, 0.9), gd=st.floats(0.0, 0.3), gdd=st.floats(-0.5, 0.5), t_s=st.floats(0.005, 0.4))
def test_a_box_of_zero_width_is_the_nominal_kernel_bit_for_bit(panda_path, gamma, gd, gdd, t_s):
    """Approaches (1) and (3) have one kernel each for the nominal model and a box (the box's
    branches pruned when it is None): with the nominal tables and zero half-widths, the box
    branch gives the nominal doubles exactly (|tau| + 0 = |tau|; the braking interval of
    |a u + r| <= tau_max, computed the other way, may differ by rounding: compared to 1e-12)."""
    from safestop.stops._pc_kernel import KERNEL
    from safestop.stops.time_optimal import _bounds

    robot, _, pd = panda_path
    cs = constraint_set("franka", robot)
    prob = make_planner("path_consistent", pd, cs).problem(0.0, gamma, gd, gdd)
    z = np.zeros_like(pd.a)
    zero = (z, z, z, np.zeros(robot.nq), np.zeros(robot.nq))
    for early in (False, True):
        assert KERNEL.violation(prob._args(), t_s, early, zero) == KERNEL.violation(prob._args(), t_s, early)
    grid = make_solver("exact").grid
    assert np.array_equal(KERNEL.first_feasible(prob._args(), grid, 1e-5, 0.0, zero),
                          KERNEL.first_feasible(prob._args(), grid, 1e-5, 0.0), equal_nan=True)
    tdm = robot.limits.tau_dot_max
    args = (gamma, gd, pd.h, pd.a, pd.b, pd.c, pd.dq, pd.ddq, pd.fv, pd.fc, cs.tau_max, cs.qdd_max, tdm)
    nominal, boxed = _bounds(*args), _bounds(*args, zero)
    assert (nominal[0] > nominal[1]) == (boxed[0] > boxed[1])
    if nominal[0] <= nominal[1]:
        assert np.allclose(nominal, boxed, rtol=1e-12, atol=1e-12)


@settings(max_examples=20, deadline=None)
@given(g=st.lists(st.floats(-0.1, 1.1), min_size=1, max_size=30))
def test_tables_located_once_give_the_values_of_one_interpolation_each(panda_path, g):
    """PathDynamics.torque and torque_bound locate gamma once for all their tables: the same
    doubles as interpolating each table on its own (the NumPy references stay bit for bit)."""
    robot, _, pd = panda_path
    gamma = np.array(g)
    box = constraint_set("paper", robot, uncertainty=UNC).box(robot)
    tb = pd.robust_tables(box)
    tables = (pd.a, pd.b, pd.c, pd.dq, tb.a, tb.da, tb.dc)
    for got, table in zip(pd._interpolate_all(tables, gamma), tables):
        assert np.array_equal(got, pd.interpolate(table, gamma))


@settings(max_examples=25, deadline=None)
@given(rows=st.integers(1, 30), seed=st.integers(0, 2**16))
def test_a_state_s_bound_does_not_depend_on_the_other_states_of_its_batch(rows, seed):
    """The bound's kernels work through a batch in chunks, one loop over the chunk's states per
    step: a state's bound is the same doubles whether it comes alone or anywhere in a batch (no
    state reads another's rows), for the standalone bound and the one sharing the RNEA."""
    robot = load_robot("panda")
    chain = default_chain(robot)
    if chain is None:
        pytest.skip("needs the compiled chain (Numba)")
    q, qd, qdd = _states(rows, robot.nq, seed)
    sign = np.sign(qd)
    rb = RegressorBox(robot, parameter_box(robot, UNC))
    tau = chain.rnea(q, qd, qdd, sign)
    batch = rb.torque_bound(tau, q, qd, qdd, sign)
    shared = rb.chain_bound(chain, q, qd, qdd, sign)
    for t in range(rows):
        one = slice(t, t + 1)
        assert np.array_equal(batch[t], rb.torque_bound(tau[one], q[one], qd[one], qdd[one], sign[one])[0])
        assert np.array_equal(shared[t], rb.chain_bound(chain, q[one], qd[one], qdd[one], sign[one])[0])

