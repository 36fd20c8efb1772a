"""SerialChain and its batched kernels agree with Pinocchio and the project's reference code."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safestop.robot import (
    build_panda,
    end_cap_speed,
    frame_points_and_velocities,
    kernels,
    rnea,
)
from safestop.robot.bundled import load_robot
from safestop.robot.chain import SerialChain
from safestop.robot.model import RobotModel

ATOL = 1e-9
RTOL = 1e-10
N_STATES = 301  # not a multiple of kernels._CHUNK: the last chunk is partial
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@pytest.fixture(scope="module")
def numba():
    """Skip kernel tests without Numba (the pure-Python fallback is tested separately)."""
    return pytest.importorskip("numba")


def panda_states(robot: RobotModel, n_states: int, seed: int) -> tuple[np.ndarray, ...]:
    """Random (q, qd, qdd) within the Panda's limits, some speeds exactly zero."""
    rng = np.random.default_rng(seed)
    lim = robot.limits
    shape = (n_states, robot.nq)
    q = rng.uniform(lim.q_min, lim.q_max, shape)
    qd = rng.uniform(-lim.qd_max, lim.qd_max, shape)
    qdd = rng.uniform(-lim.qdd_max, lim.qdd_max, shape)
    qd[rng.random(shape) < 0.1] = 0.0  # sign(0) = 0 must match too
    qd[:5] = 0.0  # whole states at rest: only gravity (and qdd) left
    return q, qd, qdd


def pin_rnea_many(model: pin.Model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    data = model.createData()
    return np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])


def pin_frames_many(model: pin.Model, frame_ids: list[int], q: np.ndarray,
                    qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    data = model.createData()
    pos = np.empty((len(q), len(frame_ids), 3))
    vel = np.empty_like(pos)
    for t in range(len(q)):
        pin.forwardKinematics(model, data, q[t], qd[t])
        for k, fid in enumerate(frame_ids):
            pos[t, k] = pin.updateFramePlacement(model, data, fid).translation
            vel[t, k] = pin.getFrameVelocity(model, data, fid, _LWA).linear
    return pos, vel


PANDA_VARIANTS = {
    "default": {},
    "mass_scale": {"mass_scale": 1.2},
    "hand_inertia": {"hand_inertia": True},
    "hand_mass_scale_base": {"hand_inertia": True, "mass_scale": 0.8,
                             "base_position": (0.3, -0.2, 1.1), "gravity": 9.7},
}


@pytest.fixture(scope="module", params=list(PANDA_VARIANTS))
def panda(request) -> RobotModel:
    return build_panda(**PANDA_VARIANTS[request.param])


# --- Panda: inverse dynamics ------------------------------------------------------------
def test_panda_rnea_without_friction_matches_pinocchio(numba, panda):
    chain = SerialChain.from_robot(panda)
    q, qd, qdd = panda_states(panda, N_STATES, seed=1)
    ref = pin_rnea_many(panda.pin_model, q, qd, qdd)
    np.testing.assert_allclose(chain.rnea(q, qd, qdd, friction=False), ref, rtol=RTOL, atol=ATOL)
    nofric = SerialChain.from_robot(panda, friction=False)
    assert nofric.friction_kind == "none"
    np.testing.assert_allclose(nofric.rnea(q, qd, qdd), ref, rtol=RTOL, atol=ATOL)


def test_panda_rnea_with_friction_matches_project_rnea(numba, panda):
    chain = SerialChain.from_robot(panda)
    assert chain.friction_kind == "linear"
    q, qd, qdd = panda_states(panda, N_STATES, seed=2)
    data = panda.create_data()
    ref = np.array([rnea(panda, data, a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])
    np.testing.assert_allclose(chain.rnea(q, qd, qdd), ref, rtol=RTOL, atol=ATOL)
    # Friction must matter here, or the comparison above proves little.
    assert np.max(np.abs(ref - pin_rnea_many(panda.pin_model, q, qd, qdd))) > 0.1


def test_panda_rnea_explicit_coulomb_sign(numba, panda):
    """The final instant of a stop: qd = 0 but the Coulomb sign of the motion before rest."""
    chain = SerialChain.from_robot(panda)
    q, qd, qdd = panda_states(panda, N_STATES, seed=3)
    rng = np.random.default_rng(4)
    sign = rng.choice([-1.0, 0.0, 1.0], size=q.shape)
    data = panda.create_data()
    ref = np.array([rnea(panda, data, a, b, c, coulomb_sign=s)
                    for a, b, c, s in zip(q, qd, qdd, sign, strict=True)])
    np.testing.assert_allclose(chain.rnea(q, qd, qdd, sign), ref, rtol=RTOL, atol=ATOL)
    # friction=False ignores the sign.
    np.testing.assert_allclose(chain.rnea(q, qd, qdd, sign, friction=False),
                               pin_rnea_many(panda.pin_model, q, qd, qdd), rtol=RTOL, atol=ATOL)


def test_rnea_single_state_shape_and_out(numba):
    robot = build_panda()
    chain = SerialChain.from_robot(robot)
    q, qd, qdd = panda_states(robot, 4, seed=5)
    data = robot.create_data()
    for t in range(4):
        tau = chain.rnea(q[t], qd[t], qdd[t])
        assert tau.shape == (7,)
        ref = rnea(robot, data, q[t], qd[t], qdd[t])
        np.testing.assert_allclose(tau, ref, rtol=RTOL, atol=ATOL)
    out = np.full((4, 7), np.nan)
    res = chain.rnea(q, qd, qdd, out=out)
    assert res is out
    np.testing.assert_array_equal(out, chain.rnea(q, qd, qdd))
    out1 = np.full(7, np.nan)
    assert chain.rnea(q[0], qd[0], qdd[0], out=out1) is out1
    np.testing.assert_array_equal(out1, out[0])


def test_rnea_check_flag(numba):
    robot = build_panda()
    chain = SerialChain.from_robot(robot)
    q, qd, qdd = panda_states(robot, 3, seed=6)
    # Lists and other dtypes are converted with check=True ...
    tau = chain.rnea(q.tolist(), qd.astype(np.float32), qdd, check=True)
    np.testing.assert_allclose(tau, chain.rnea(q, qd.astype(np.float32).astype(float), qdd))
    # ... and bad shapes or values are reported.
    with pytest.raises(ValueError, match="qd must have shape"):
        chain.rnea(q, qd[:, :6], qdd, check=True)
    with pytest.raises(ValueError, match=r"q must have shape \(7,\) or \(T, 7\)"):
        chain.rnea(q[:, :6], qd[:, :6], qdd[:, :6], check=True)
    bad = qdd.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="qdd must be finite"):
        chain.rnea(q, qd, bad, check=True)
    with pytest.raises(ValueError, match="coulomb_sign must have shape"):
        chain.rnea(q, qd, qdd, np.ones(7), check=True)


def test_sigmoid_friction_needs_friction_false(numba):
    robot = build_panda(friction="sigmoid")
    with pytest.raises(NotImplementedError, match="sigmoid"):
        SerialChain.from_robot(robot)
    chain = SerialChain.from_robot(robot, friction=False)
    q, qd, qdd = panda_states(robot, 20, seed=7)
    np.testing.assert_allclose(chain.rnea(q, qd, qdd),
                               pin_rnea_many(robot.pin_model, q, qd, qdd), rtol=RTOL, atol=ATOL)


def test_friction_kind_none_robot(numba):
    robot = build_panda(friction="none")
    chain = SerialChain.from_robot(robot)
    assert chain.friction_kind == "none"
    q, qd, qdd = panda_states(robot, 20, seed=8)
    data = robot.create_data()
    ref = np.array([rnea(robot, data, a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])
    np.testing.assert_allclose(chain.rnea(q, qd, qdd), ref, rtol=RTOL, atol=ATOL)


# --- the compiled kernels against their own Python source ------------------------------
_CHAINS: dict[str, SerialChain] = {}


@pytest.mark.skipif(not kernels.NUMBA_AVAILABLE, reason="numba not installed")
@settings(max_examples=40, deadline=None)
@given(st.sampled_from(["panda", "ur5", "xarm7"]), st.integers(1, 3 * kernels._CHUNK + 1),
       st.sampled_from([kernels.FRICTION_OFF, kernels.FRICTION_GIVEN_SIGN, kernels.FRICTION_SIGN_QD]),
       st.integers(0, 2**32 - 1), st.sampled_from([kernels.SINCOS_LIBRARY, kernels.SINCOS_VECTOR]))
def test_the_vectorised_kernels_give_their_python_source_numbers_bit_for_bit(name, n_t, friction, seed, trig):
    """The compiled loops over the states are vectorised (chunks of ``_CHUNK``, several states
    per instruction); each state must still see the scalar operations of the source in their
    order, so the torques, positions and velocities are the plain-Python function's exactly,
    for batches that fill, straddle and end inside chunks, and for general (ur5, xarm7) axes."""
    chain = _CHAINS.setdefault(name, SerialChain.from_robot(load_robot(name)))
    table, points, n = chain._table, chain._points, chain.n
    rng = np.random.default_rng(seed)
    q, qd, qdd = rng.uniform(-3.0, 3.0, (3, n_t, n))
    qd[rng.random((n_t, n)) < 0.2] = 0.0
    sign = np.sign(rng.uniform(-1.0, 1.0, (n_t, n)))
    out = [np.full((n_t, n), np.nan) for _ in range(2)]
    kernels.rnea_batch_into(table, chain.gravity, q, qd, qdd, sign, friction, out[0], kernels.rnea_workspace(n), n_t,
                            trig)
    kernels.rnea_batch_into.py_func(table, chain.gravity, q, qd, qdd, sign, friction, out[1],
                                    kernels.rnea_workspace(n), n_t, trig)
    assert np.array_equal(out[0], out[1])
    m = points.shape[0]
    fk = [np.full((n_t, m, 3), np.nan) for _ in range(4)]
    kernels.point_kinematics_batch(table, points, q, qd, fk[0], fk[1], trig)
    kernels.point_kinematics_batch.py_func(table, points, q, qd, fk[2], fk[3], trig)
    assert np.array_equal(fk[0], fk[2]) and np.array_equal(fk[1], fk[3])


# --- Panda: point kinematics ------------------------------------------------------------
def test_panda_point_kinematics_matches_reference(numba, panda):
    chain = SerialChain.from_robot(panda)
    assert chain.point_names == panda.point_frames
    q, qd, _ = panda_states(panda, N_STATES, seed=9)
    pos, vel = chain.point_kinematics(q, qd)
    assert pos.shape == vel.shape == (N_STATES, len(panda.point_frames), 3)
    data = panda.create_data()
    for t in range(N_STATES):
        ref_pos, ref_vel = frame_points_and_velocities(panda, data, q[t], qd[t])
        np.testing.assert_allclose(pos[t], ref_pos, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(vel[t], ref_vel, rtol=RTOL, atol=ATOL)
    # The SSL end-cap speeds of eq. (8) follow.
    ref = np.array([end_cap_speed(panda, *frame_points_and_velocities(panda, data, a, b))
                    for a, b in zip(q[:50], qd[:50], strict=True)])
    np.testing.assert_allclose(end_cap_speed(panda, pos[:50], vel[:50]), ref, rtol=RTOL, atol=ATOL)


def test_point_kinematics_single_state(numba):
    robot = build_panda()
    chain = SerialChain.from_robot(robot)
    q, qd, _ = panda_states(robot, 3, seed=10)
    pos_b, vel_b = chain.point_kinematics(q, qd)
    for t in range(3):
        pos, vel = chain.point_kinematics(q[t], qd[t])
        assert pos.shape == vel.shape == (len(robot.point_frames), 3)
        np.testing.assert_array_equal(pos, pos_b[t])
        np.testing.assert_array_equal(vel, vel_b[t])
    # link0 is fixed to the world at the base position.
    k = robot.point_frames.index("link0")
    np.testing.assert_allclose(pos_b[:, k], np.tile([0.0, 0.0, 0.8], (3, 1)), atol=1e-15)
    np.testing.assert_array_equal(vel_b[:, k], 0.0)


# --- other serial chains ------------------------------------------------------------------
def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def unaligned_model(seed: int) -> tuple[pin.Model, list[int]]:
    """A 5-joint chain: unaligned, X, Y, negative-Z and Z axes, random everything else."""
    rng = np.random.default_rng(seed)
    pin.seed(seed)
    model = pin.Model()
    model.gravity = pin.Motion(rng.normal(size=3) * 5.0, np.zeros(3))
    joints = [
        pin.JointModelRevoluteUnaligned(unit(rng.normal(size=3))),
        pin.JointModelRX(),
        pin.JointModelRY(),
        pin.JointModelRevoluteUnaligned(np.array([0.0, 0.0, -1.0])),
        pin.JointModelRZ(),
    ]
    parent = 0
    op = pin.FrameType.OP_FRAME
    frame_ids = [model.addFrame(pin.Frame("base_point", 0, 0, pin.SE3.Random(), op))]
    for i, joint in enumerate(joints, start=1):
        parent = model.addJoint(parent, joint, pin.SE3.Random(), f"j{i}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
        # A second body with an offset placement, merged into the link's inertia.
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Random())
        frame_ids.append(model.addFrame(pin.Frame(f"p{i}", parent, 0, pin.SE3.Random(), op)))
    model.armature = rng.uniform(0.0, 0.5, model.nv)
    return model, frame_ids


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_unaligned_chain_matches_pinocchio(numba, seed):
    model, frame_ids = unaligned_model(seed)
    rng = np.random.default_rng(100 + seed)
    fv = rng.uniform(0.0, 0.5, model.nv)
    fc = rng.uniform(0.0, 1.0, model.nv)
    chain = SerialChain.from_model(model, frame_ids, fv=fv, fc=fc)
    assert chain.n == 5 and chain.n_points == 6
    assert chain.point_joint.tolist() == [-1, 0, 1, 2, 3, 4]
    shape = (N_STATES, model.nq)
    q = rng.uniform(-4 * np.pi, 4 * np.pi, shape)
    qd = rng.uniform(-3.0, 3.0, shape)
    qdd = rng.uniform(-10.0, 10.0, shape)
    qd[::7] = 0.0
    ref = pin_rnea_many(model, q, qd, qdd)
    np.testing.assert_allclose(chain.rnea(q, qd, qdd, friction=False), ref, rtol=RTOL, atol=ATOL)
    fric = fv * qd + fc * np.sign(qd)
    np.testing.assert_allclose(chain.rnea(q, qd, qdd), ref + fric, rtol=RTOL, atol=ATOL)
    pos, vel = chain.point_kinematics(q, qd)
    ref_pos, ref_vel = pin_frames_many(model, frame_ids, q, qd)
    np.testing.assert_allclose(pos, ref_pos, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(vel, ref_vel, rtol=RTOL, atol=ATOL)


def test_sample_manipulator_matches_pinocchio(numba):
    model = pin.buildSampleModelManipulator()
    model.armature = np.linspace(0.0, 0.3, model.nv)
    frame_ids = list(range(model.nframes))
    chain = SerialChain.from_model(model, [model.frames[i].name for i in frame_ids])
    assert chain.friction_kind == "none"
    rng = np.random.default_rng(11)
    shape = (N_STATES, model.nq)
    q = rng.uniform(-np.pi, np.pi, shape)
    qd = rng.uniform(-2.0, 2.0, shape)
    qdd = rng.uniform(-5.0, 5.0, shape)
    np.testing.assert_allclose(chain.rnea(q, qd, qdd), pin_rnea_many(model, q, qd, qdd),
                               rtol=RTOL, atol=ATOL)
    pos, vel = chain.point_kinematics(q, qd)
    ref_pos, ref_vel = pin_frames_many(model, frame_ids, q, qd)
    np.testing.assert_allclose(pos, ref_pos, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(vel, ref_vel, rtol=RTOL, atol=ATOL)


# --- what is not supported --------------------------------------------------------------
def _chain_with(joint: pin.JointModel, name: str) -> pin.Model:
    """A revolute joint followed by ``joint`` named ``name``."""
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Random(), "shoulder")
    model.appendBodyToJoint(j1, pin.Inertia.Random(), pin.SE3.Identity())
    j2 = model.addJoint(j1, joint, pin.SE3.Random(), name)
    model.appendBodyToJoint(j2, pin.Inertia.Random(), pin.SE3.Identity())
    return model


@pytest.mark.parametrize("joint, kind", [
    (pin.JointModelPZ(), "JointModelPZ"),
    (pin.JointModelPrismaticUnaligned(np.array([1.0, 0.0, 0.0])), "JointModelPrismaticUnaligned"),
    (pin.JointModelRUBZ(), "JointModelRUBZ"),
    (pin.JointModelFreeFlyer(), "JointModelFreeFlyer"),
])
def test_unsupported_joint_raises_naming_the_joint(joint, kind):
    model = _chain_with(joint, "slider")
    with pytest.raises(ValueError, match=rf"joint 'slider' \(id 2\) is a {kind}"):
        SerialChain.from_model(model)


def test_non_unit_axis_raises_naming_the_joint():
    model = _chain_with(pin.JointModelRevoluteUnaligned(np.array([0.0, 3.0, 4.0])), "wrist")
    with pytest.raises(ValueError, match=r"joint 'wrist' \(id 2\) has axis .* norm 5"):
        SerialChain.from_model(model)


def test_branching_tree_raises_naming_the_joint():
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Random(), "trunk")
    model.addJoint(j1, pin.JointModelRZ(), pin.SE3.Random(), "left")
    model.addJoint(j1, pin.JointModelRZ(), pin.SE3.Random(), "right")
    with pytest.raises(ValueError, match=r"joint 'right' \(id 3\) has parent joint id 1"):
        SerialChain.from_model(model)


def test_bad_point_frame_and_empty_model():
    with pytest.raises(ValueError, match="no joints"):
        SerialChain.from_model(pin.Model())
    model = _chain_with(pin.JointModelRY(), "elbow")
    with pytest.raises(ValueError, match="not a frame"):
        SerialChain.from_model(model, ["no_such_frame"])


def test_chain_arrays_are_read_only():
    chain = SerialChain.from_robot(build_panda())
    with pytest.raises(ValueError, match="read-only"):
        chain.mass[0] = 1.0
    assert chain.R.shape == (7, 3, 3) and chain.point_offset.shape == (6, 3)
    assert "n=7" in repr(chain)


# --- without Numba ------------------------------------------------------------------------
def test_imports_and_works_without_numba():
    """With numba unimportable: NUMBA_AVAILABLE is False and the Python fallback is right."""
    code = textwrap.dedent("""
        import sys
        sys.modules["numba"] = None  # makes `import numba` raise ImportError
        import numpy as np, pinocchio as pin
        from safestop.robot import build_panda, kernels
        from safestop.robot.chain import SerialChain
        assert kernels.NUMBA_AVAILABLE is False
        robot = build_panda(hand_inertia=True)
        chain = SerialChain.from_robot(robot, friction=False)
        rng = np.random.default_rng(0)
        q, qd, qdd = (rng.uniform(-2, 2, (4, 7)) for _ in range(3))
        data = robot.create_data()
        ref = np.array([pin.rnea(robot.pin_model, data, q[t], qd[t], qdd[t]) for t in range(4)])
        assert np.allclose(chain.rnea(q, qd, qdd), ref, rtol=1e-10, atol=1e-9)
        pos, vel = chain.point_kinematics(q[0], qd[0])
        assert pos.shape == (6, 3)
        print("ok")
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "ok"
