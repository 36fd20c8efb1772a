"""The compiled forward dynamics and computed-torque kernels agree with Pinocchio's plant."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pinocchio as pin
import pytest

from safestop import load_robot
from safestop.robot import forward_dynamics as fd
from safestop.robot.bundled import BUNDLED
from safestop.robot.chain import SerialChain
from safestop.robot.kernels import AXIS_GENERAL, C_KIND
from safestop.simulation.plant import ComputedTorqueController, Plant

ROBOTS = tuple(BUNDLED)  # every bundled robot is a serial revolute chain
DT = 1e-3
N_STEPS = 1000
#: Closed-loop agreement of kernel and Pinocchio plants (see test_closed_loop_*).
Q_TOL = 1e-12
QD_TOL = 1e-10

needs_numba = pytest.mark.skipif(not fd.NUMBA_ENABLED, reason="Numba missing or disabled")


@pytest.fixture(scope="module", params=ROBOTS)
def robot_name(request):
    return request.param


@pytest.fixture(scope="module")
def robot(robot_name):
    return load_robot(robot_name)


def random_states(robot, n_states: int, seed: int):
    """Random (q, qd, tau) inside the robot's limits, some speeds exactly zero."""
    rng = np.random.default_rng(seed)
    lim = robot.limits
    shape = (n_states, robot.nq)
    q = rng.uniform(lim.q_min, lim.q_max, shape)
    qd = rng.uniform(-lim.qd_max, lim.qd_max, shape)
    qd[rng.random(shape) < 0.1] = 0.0
    # Some speeds inside the Coulomb smoothing band (1e-3 rad/s), where the sign is linear.
    small = rng.random(shape) < 0.1
    qd[small] = rng.uniform(-2e-3, 2e-3, int(small.sum()))
    tau = rng.uniform(-lim.tau_max, lim.tau_max, shape)
    return q, qd, tau


def assert_close(actual, expected, rtol, what):
    scale = max(1.0, float(np.abs(expected).max()))
    err = float(np.abs(np.asarray(actual) - expected).max())
    assert err <= rtol * scale, f"{what}: |error| {err:.3g} > {rtol:g} x {scale:.3g}"


def reference(q0, t, amplitude, freq):
    """A sinusoidal joint reference and its first two derivatives at time ``t``."""
    w = 2.0 * np.pi * freq
    return (q0 + amplitude * np.sin(w * t), amplitude * w * np.cos(w * t),
            -amplitude * w * w * np.sin(w * t))


def closed_loop(plant, ctrl, q0, amplitude, freq, n_steps=N_STEPS):
    """Run ``n_steps`` control periods; the (n_steps, n) positions, speeds, torques."""
    qs, qds, taus = [], [], []
    for k in range(n_steps):
        q_ref, qd_ref, qdd_ref = reference(q0, k * DT, amplitude, freq)
        tau, _ = ctrl.torque(plant.q, plant.qd, q_ref, qd_ref, qdd_ref)
        plant.step(tau, DT)
        qs.append(plant.q)
        qds.append(plant.qd)
        taus.append(tau)
    return np.array(qs), np.array(qds), np.array(taus)


def mid_range(robot):
    return 0.5 * (robot.limits.q_min + robot.limits.q_max)


# --- ABA ------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1])
def test_aba_matches_pinocchio_aba(robot, seed):
    chain = SerialChain.from_robot(robot)
    model = robot.pin_model
    data = model.createData()
    work = fd.aba_workspace(chain.n)
    out = np.empty(chain.n)
    for q, qd, tau in zip(*random_states(robot, 200, seed), strict=True):
        fd.aba(chain._table, chain.gravity, q, qd, tau, work, out)
        assert_close(out, pin.aba(model, data, q, qd, tau), 1e-10, "aba")


def random_chain_model(seed: int) -> pin.Model:
    """A 6-joint chain with every supported joint type, random inertias and armature."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.3, -0.2, -9.81]), np.zeros(3))
    joints = [pin.JointModelRX(), pin.JointModelRY(), pin.JointModelRZ(),
              pin.JointModelRevoluteUnaligned(*(v / np.linalg.norm(v) for v in [rng.normal(size=3)])),
              pin.JointModelRZ(),
              pin.JointModelRevoluteUnaligned(*(v / np.linalg.norm(v) for v in [rng.normal(size=3)]))]
    parent = 0
    for i, joint in enumerate(joints):
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.uniform(-0.3, 0.3, 3))
        parent = model.addJoint(parent, joint, placement, f"j{i}")
        a = rng.normal(size=(3, 3))
        inertia = pin.Inertia(rng.uniform(0.5, 3.0), rng.uniform(-0.1, 0.1, 3),
                              a @ a.T * 0.01 + np.eye(3) * 1e-3)
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    model.armature = rng.uniform(0.05, 0.5, model.nv)
    return model


@pytest.mark.parametrize("seed", [3, 4])
def test_aba_includes_armature_and_general_axes_as_pinocchio(seed):
    model = random_chain_model(seed)
    data = model.createData()
    chain = SerialChain.from_model(model)
    assert (chain._table[:, C_KIND] == AXIS_GENERAL).sum() == 2  # the Rodrigues path too
    rng = np.random.default_rng(seed)
    work = fd.aba_workspace(chain.n)
    out = np.empty(chain.n)
    for _ in range(100):
        q, qd, tau = rng.uniform(-3, 3, (3, chain.n))
        fd.aba(chain._table, chain.gravity, q, qd, tau, work, out)
        assert_close(out, pin.aba(model, data, q, qd, tau), 1e-10, "aba")
        # And the inverse: the controller's RNEA (zero gains: qdd = qdd_ref) gives tau back.
        tau_out = np.empty(chain.n)
        sat = np.empty(chain.n, dtype=np.bool_)
        fd.computed_torque(chain._table, chain.gravity, q, qd, q, qd, out, 0.0, 0.0,
                           np.full(chain.n, np.inf), 1e3, work, tau_out, sat)
        assert_close(tau_out, tau, 1e-10, "rnea(aba(tau))")
        assert_close(tau_out, pin.rnea(model, data, q, qd, out), 1e-10, "rnea")


# --- computed torque --------------------------------------------------------------------------
@pytest.mark.parametrize("limit_scale", [1.0, 0.05])
def test_computed_torque_matches_pinocchio_controller(robot, limit_scale):
    ref = ComputedTorqueController(robot, kernel=False)
    ker = ComputedTorqueController(robot, kernel=True)
    # The attribute is mutable (a drive fault): both must read it at every call.
    ref.tau_max = ker.tau_max = limit_scale * robot.limits.tau_max
    q, qd, _ = random_states(robot, 100, 5)
    q_ref, qd_ref, _ = random_states(robot, 100, 6)
    rng = np.random.default_rng(7)
    qdd_ref = rng.uniform(-robot.limits.qdd_max, robot.limits.qdd_max, q.shape)
    # Close to the reference, as in tracking (else the PD term saturates everything).
    q_ref = q + 0.01 * (q_ref - q)
    qd_ref = qd + 0.05 * (qd_ref - qd)
    n_sat = 0
    work = fd.aba_workspace(robot.nq)
    for args in zip(q, qd, q_ref, qd_ref, qdd_ref, strict=True):
        tau_r, sat_r = ref.torque(*args)
        tau_k, sat_k = ker.torque(*args)
        assert_close(tau_k, tau_r, 1e-10, "tau")
        np.testing.assert_array_equal(sat_k, sat_r)
        n_sat += int(sat_r.sum())
        # The njit function itself: the same torque, and the count of saturated joints.
        tau_f = np.empty(robot.nq)
        sat_f = np.empty(robot.nq, dtype=np.bool_)
        count = fd.computed_torque(ker.chain._table, ker.chain.gravity, *args, ker.gains.kp,
                                   ker.gains.kd, ker.tau_max, 1.0 / ker.smoothing, work,
                                   tau_f, sat_f)
        np.testing.assert_array_equal(tau_f, tau_k)
        assert count == int(sat_k.sum())
    if limit_scale < 1.0:
        assert n_sat > 50  # the saturating case does saturate
    else:
        assert n_sat < 50 * robot.nq


def test_controller_honours_a_reassigned_tau_max_scalar_or_array():
    robot = load_robot("panda")
    ref = ComputedTorqueController(robot, kernel=False)
    ker = ComputedTorqueController(robot, kernel=True)
    q = mid_range(robot)
    args = (q, np.zeros(7), q + 0.05, np.full(7, 0.3), np.zeros(7))
    for lim in (2.0, np.array([1.0, 50.0, 1.0, 50.0, 1.0, 50.0, 1.0]), np.full(7, 3.0)):
        ref.tau_max = ker.tau_max = lim
        tau_r, sat_r = ref.torque(*args)
        tau_k, sat_k = ker.torque(*args)
        assert_close(tau_k, tau_r, 1e-10, "tau")
        np.testing.assert_array_equal(sat_k, sat_r)
        assert sat_r.any()
    ker.tau_max[0] = 0.5  # in place, on the array the controller holds
    tau_k, sat_k = ker.torque(*args)
    assert sat_k[0] and abs(tau_k[0]) == 0.5


# --- plant step -------------------------------------------------------------------------------
@pytest.mark.parametrize("substeps", [1, 2, 3])
def test_plant_step_matches_pinocchio_plant_step(robot, substeps):
    ref = Plant(robot, mid_range(robot), substeps=substeps, kernel=False)
    ker = Plant(robot, mid_range(robot), substeps=substeps, kernel=True)
    for q, qd, tau in zip(*random_states(robot, 50, 8), strict=True):
        for p in (ref, ker):
            p.q, p.qd = q.copy(), qd.copy()
            p.step(tau, DT)
        assert_close(ker.q, ref.q, 1e-14, "q")
        assert_close(ker.qd, ref.qd, 1e-12, "qd")
        assert_close(ker.qdd, ref.qdd, 1e-10, "qdd")


def test_plant_step_assigns_new_arrays_never_in_place():
    robot = load_robot("panda")
    plant = Plant(robot, mid_range(robot), kernel=True)
    tau = np.full(7, 1.0)
    plant.step(tau, DT)
    q, qd, qdd = plant.q, plant.qd, plant.qdd
    saved = q.copy(), qd.copy(), qdd.copy()
    plant.step(tau, DT)
    assert plant.q is not q and plant.qd is not qd and plant.qdd is not qdd
    for a, b in zip((q, qd, qdd), saved, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(plant.q, q)


# --- closed loop ------------------------------------------------------------------------------
@needs_numba
@pytest.mark.parametrize("mass_scale", [1.0, 1.2, 0.8])
def test_closed_loop_kernel_plant_and_controller_match_pinocchio(robot_name, robot, mass_scale):
    """1000 control periods of a reference without a speed reversal: agreement to rounding.

    Through a reversal the Coulomb smoothing band makes the plant chaotic (next test), so
    the reference here keeps every joint's speed away from zero after the start from rest.
    """
    # The controller keeps the nominal model: a mismatched plant as the mass faults build it.
    plant_robot = robot if mass_scale == 1.0 else load_robot(robot_name, mass_scale=mass_scale)
    q0 = mid_range(robot)
    amplitude = np.full(robot.nq, 0.2)
    freq = np.linspace(0.1, 0.2, robot.nq)  # quarter periods 1.25-2.5 s > 1 s
    runs = []
    for kernel in (False, True):
        plant = Plant(plant_robot, q0, kernel=kernel)
        ctrl = ComputedTorqueController(robot, kernel=kernel)
        assert (plant.chain is None) == (not kernel) and (ctrl.chain is None) == (not kernel)
        runs.append(closed_loop(plant, ctrl, q0, amplitude, freq))
    (q_r, qd_r, tau_r), (q_k, qd_k, tau_k) = runs
    assert float(np.abs(q_k - q_r).max()) <= Q_TOL
    assert float(np.abs(qd_k - qd_r).max()) <= QD_TOL
    assert_close(tau_k, tau_r, 1e-10, "tau")


@needs_numba
def test_closed_loop_through_speed_reversals_stays_within_the_plants_own_sensitivity():
    """With Coulomb friction, speed reversals amplify rounding: Pinocchio's plant started
    1e-16 to 1e-14 rad away from itself diverges more than the kernel does from it."""
    robot = load_robot("panda")
    q0 = mid_range(robot)
    amplitude = np.full(7, 0.2)
    freq = np.linspace(0.3, 0.8, 7)  # every joint reverses within the second

    def run(kernel, offset=0.0):
        plant = Plant(robot, q0 + offset, kernel=kernel)
        return closed_loop(plant, ComputedTorqueController(robot, kernel=kernel), q0,
                           amplitude, freq)[0]

    ref = run(False)
    kernel_err = float(np.abs(run(True) - ref).max())
    self_err = max(float(np.abs(run(False, d) - ref).max()) for d in (1e-16, 1e-15, 1e-14))
    assert self_err > 1e-9  # the reversal regime is indeed sensitive
    assert kernel_err <= 10.0 * self_err


@needs_numba
def test_njit_functions_run_inside_a_compiled_loop_as_the_plant_and_controller():
    from numba import njit

    @njit
    def loop(table_c, grav_c, table_p, grav_p, q, qd, q_refs, qd_refs, qdd_refs, kp, kd,
             tau_max, inv_s, dt, substeps, out_q):
        n = q.shape[0]
        work = fd.aba_workspace(n)
        tau = np.empty(n)
        sat = np.empty(n, dtype=np.bool_)
        qdd = np.empty(n)
        for k in range(q_refs.shape[0]):
            fd.computed_torque(table_c, grav_c, q, qd, q_refs[k], qd_refs[k], qdd_refs[k],
                               kp, kd, tau_max, inv_s, work, tau, sat)
            fd.plant_step(table_p, grav_p, q, qd, tau, inv_s, dt, substeps, work, q, qd, qdd)
            out_q[k] = q

    robot = load_robot("panda")
    plant_robot = load_robot("panda", mass_scale=1.1)
    q0 = mid_range(robot)
    amplitude = np.full(7, 0.2)
    freq = np.linspace(0.1, 0.2, 7)
    refs = [reference(q0, k * DT, amplitude, freq) for k in range(N_STEPS)]
    q_refs, qd_refs, qdd_refs = (np.array([r[i] for r in refs]) for i in range(3))
    plant = Plant(plant_robot, q0, kernel=True)
    ctrl = ComputedTorqueController(robot, kernel=True)
    expected = closed_loop(plant, ctrl, q0, amplitude, freq)[0]
    out_q = np.empty((N_STEPS, 7))
    loop(ctrl.chain._table, ctrl.chain.gravity, plant.chain._table, plant.chain.gravity,
         q0.copy(), np.zeros(7), q_refs, qd_refs, qdd_refs, ctrl.gains.kp, ctrl.gains.kd,
         ctrl.tau_max, 1.0 / ctrl.smoothing, DT, plant.substeps, out_q)
    assert float(np.abs(out_q - expected).max()) <= Q_TOL


# --- paths ------------------------------------------------------------------------------------
def test_kernel_false_is_the_pinocchio_reference():
    robot = load_robot("panda")
    q0 = mid_range(robot)
    plant = Plant(robot, q0, kernel=False)
    ctrl = ComputedTorqueController(robot, kernel=False)
    assert plant.chain is None and ctrl.chain is None
    q_ref, qd_ref, qdd_ref = reference(q0, 0.1, np.full(7, 0.2), np.full(7, 0.5))
    tau, sat = ctrl.torque(q0, np.zeros(7), q_ref, qd_ref, qdd_ref)
    data = robot.create_data()
    a = qdd_ref + ctrl.gains.kp * (q_ref - q0) + ctrl.gains.kd * (qd_ref - 0.0)
    fr = robot.friction
    tau_pin = pin.rnea(robot.pin_model, data, q0, np.zeros(7), a) + fr.viscous * 0.0
    np.testing.assert_array_equal(tau, np.clip(tau_pin, -ctrl.tau_max, ctrl.tau_max))
    np.testing.assert_array_equal(sat, np.abs(tau_pin) > ctrl.tau_max)
    qd0 = np.full(7, 0.1)
    plant.qd = qd0
    plant.step(tau, DT)
    h = DT / plant.substeps
    q, qd = q0, qd0
    for _ in range(plant.substeps):
        f = fr.viscous * qd + fr.coulomb * np.clip(qd / plant.smoothing, -1.0, 1.0)
        qdd = pin.aba(robot.pin_model, data, q, qd, tau - f)
        qd = qd + h * qdd
        q = q + h * qd
    np.testing.assert_array_equal(plant.q, q)
    np.testing.assert_array_equal(plant.qd, qd)


def test_default_takes_the_kernel_only_when_compiled_and_the_friction_fits():
    robot = load_robot("panda")
    expect = fd.NUMBA_ENABLED
    assert (Plant(robot, mid_range(robot)).chain is not None) == expect
    assert (ComputedTorqueController(robot).chain is not None) == expect
    sigmoid = load_robot("panda", friction="sigmoid")
    assert Plant(sigmoid, mid_range(sigmoid)).chain is None
    assert ComputedTorqueController(sigmoid).chain is None
    with pytest.raises(NotImplementedError):
        Plant(sigmoid, mid_range(sigmoid), kernel=True)


_NO_NUMBA_SCRIPT = textwrap.dedent("""
    import json
    import numpy as np
    from safestop import load_robot
    from safestop.robot import forward_dynamics as fd
    from safestop.robot.chain import SerialChain
    from safestop.simulation.plant import Plant
    assert not fd.NUMBA_ENABLED and not hasattr(fd.aba, "py_func")
    robot = load_robot("panda")
    assert Plant(robot, np.zeros(7)).chain is None  # default: Pinocchio without Numba
    c = SerialChain.from_robot(robot)
    q, qd, tau = (np.array(v) for v in json.loads(input()))
    w = fd.aba_workspace(7)
    qdd = np.empty(7)
    fd.aba(c._table, c.gravity, q, qd, tau, w, qdd)
    t = np.empty(7)
    sat = np.empty(7, dtype=bool)
    k = fd.computed_torque(c._table, c.gravity, q, qd, q + 0.01, qd, qdd, 1600.0, 80.0,
                           np.full(7, 5.0), 1e3, w, t, sat)
    q1, qd1, qdd1 = np.empty(7), np.empty(7), np.empty(7)
    fd.plant_step(c._table, c.gravity, q, qd, tau, 1e3, 1e-3, 2, w, q1, qd1, qdd1)
    print(json.dumps([qdd.tolist(), t.tolist(), sat.tolist(), k, q1.tolist(), qd1.tolist()]))
""")


def test_plain_python_path_without_numba_gives_the_same_numbers():
    robot = load_robot("panda")
    q, qd, tau = (a[0] for a in random_states(robot, 1, 9))
    env = dict(os.environ, SAFESTOP_NO_NUMBA="1")
    res = subprocess.run([sys.executable, "-c", _NO_NUMBA_SCRIPT], env=env, check=True,
                         capture_output=True, text=True, timeout=120,
                         input=json.dumps([q.tolist(), qd.tolist(), tau.tolist()]))
    qdd_p, t_p, sat_p, k_p, q1_p, qd1_p = json.loads(res.stdout)
    data = robot.create_data()
    qdd = pin.aba(robot.pin_model, data, q, qd, tau)
    assert_close(qdd_p, qdd, 1e-10, "aba")
    ctrl = ComputedTorqueController(robot, tau_max=np.full(7, 5.0), kernel=False)
    t, sat = ctrl.torque(q, qd, q + 0.01, qd, qdd)
    assert_close(t_p, t, 1e-10, "tau")
    assert sat_p == sat.tolist() and k_p == int(sat.sum())
    plant = Plant(robot, q, kernel=False)
    plant.qd = qd
    plant.step(tau, 1e-3)
    assert_close(q1_p, plant.q, 1e-14, "q")
    assert_close(qd1_p, plant.qd, 1e-12, "qd")
