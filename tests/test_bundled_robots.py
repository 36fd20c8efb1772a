"""The bundled robots: dynamics and SSL kinematics against Pinocchio on the URDF, and studies."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from safestop.config import default_config, parse_config
from safestop.robot import kernels
from safestop.robot.bundled import BUNDLED, description, load_robot
from safestop.robot.chain import SerialChain
from safestop.robot.description import build_robot, urdf_path
from safestop.robot.dynamics import rnea
from safestop.robot.kinematics import frame_points_and_velocities, ssl_segments
from safestop.study.runner import run_study

DATA = Path(__file__).parent / "data"
URDF_ROBOTS = ("panda-urdf", "fr3", "ur5", "xarm7")


def _reference(name: str):
    """Pinocchio's own model of the URDF, reduced to the description's joints, in the base frame."""
    loaded = description(name)
    d = loaded.description
    full = pin.buildModelFromUrdf(str(urdf_path(loaded)))
    used = d.joints or tuple(full.names[1:])
    locked = [full.getJointId(j) for j in full.names[1:] if j not in used]
    model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
    base = pin.SE3(pin.rpy.rpyToMatrix(*d.base.rpy), np.array(d.base.position))
    # Torques do not depend on where the base stands, only on gravity seen from the base.
    model.gravity = pin.Motion(base.rotation.T @ np.array([0.0, 0.0, -9.81]), np.zeros(3))
    return model, base, d


def _ref_point(model, data, d, base, ref) -> np.ndarray:
    if isinstance(ref, str):
        frame, point = ref, np.zeros(3)
    else:
        frame, point = ref.frame, np.array(ref.point)
    return base.act(data.oMf[model.getFrameId(frame)].act(point))


def _states(robot, n: int, seed: int):
    rng = np.random.default_rng(seed)
    lim = robot.limits
    for _ in range(n):
        yield (rng.uniform(lim.q_min, lim.q_max), rng.uniform(-lim.qd_max, lim.qd_max),
               rng.uniform(-10.0, 10.0, robot.nq))


@pytest.mark.parametrize("name", URDF_ROBOTS)
def test_inverse_dynamics_and_ssl_end_points_equal_pinocchio_on_the_urdf(name):
    robot = load_robot(name)
    model, base, d = _reference(name)
    data, ref_data = robot.create_data(), model.createData()
    fr = robot.friction
    for q, qd, qdd in _states(robot, 25, seed=11):
        tau_ref = pin.rnea(model, ref_data, q, qd, qdd)
        if fr.kind == "linear":
            tau_ref = tau_ref + np.array(model.damping) * qd + np.array(model.friction) * np.sign(qd)
        np.testing.assert_allclose(rnea(robot, data, q, qd, qdd), tau_ref, rtol=0, atol=1e-9)
        pin.forwardKinematics(model, ref_data, q)
        pin.updateFramePlacements(model, ref_data)
        pos, _ = frame_points_and_velocities(robot, data, q, qd)
        a, b = ssl_segments(robot, pos)
        for k, s in enumerate(d.ssls):
            np.testing.assert_allclose(a[k], _ref_point(model, ref_data, d, base, s.start), atol=1e-9)
            np.testing.assert_allclose(b[k], _ref_point(model, ref_data, d, base, s.end), atol=1e-9)


@pytest.mark.skipif(not kernels.NUMBA_AVAILABLE, reason="the compiled chain needs Numba")
@pytest.mark.parametrize("name", BUNDLED)
def test_the_compiled_chain_equals_pinocchio_for_every_bundled_robot(name):
    robot = load_robot(name)
    chain = SerialChain.from_robot(robot)  # generic: any serial revolute chain
    data = robot.create_data()
    states = list(_states(robot, 25, seed=5))
    q, qd, qdd = (np.ascontiguousarray(np.array(x)) for x in zip(*states))
    tau = chain.rnea(q, qd, qdd)
    pos, vel = chain.point_kinematics(q, qd)
    for k in range(len(q)):
        np.testing.assert_allclose(tau[k], rnea(robot, data, q[k], qd[k], qdd[k]), rtol=0, atol=1e-9)
        p_ref, v_ref = frame_points_and_velocities(robot, data, q[k], qd[k])
        np.testing.assert_allclose(pos[k], p_ref, rtol=0, atol=1e-9)
        np.testing.assert_allclose(vel[k], v_ref, rtol=0, atol=1e-9)


def test_every_bundled_robot_documents_the_source_of_limits_not_in_its_urdf():
    for name in BUNDLED:
        d = description(name).description
        for key in ("acceleration", "torque_rate"):
            assert key in d.limits.sources, (name, key)
        assert d.friction.source, name


def _study(tmp_path, overrides: dict, n: int, approaches, sets) -> list[dict]:
    d = default_config().model_dump(mode="json")
    for section, values in overrides.items():
        d[section].update(values)
    d["study"].update(n_simulations=n, approaches=list(approaches), constraint_sets=list(sets))
    return run_study(parse_config(d), tmp_path, workers=1, progress=False)


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def test_the_panda_numbers_from_before_descriptions_are_those_the_study_rows_test_checks():
    """The numbers stored before robot descriptions existed (tests/data/panda_study_3seeds.json,
    written by the code as it was; its diagnostic t_s / t_s,opt columns since recomputed with
    those of the baseline, when the time-optimal law began to check its step at rest) are, row
    for row and field for field, those that
    tests/test_supervisor_study_config.py runs the default configuration (the bundled Panda's
    description, the reference path) against: seeds 0-2, approaches (1) and (2), both sets.

    That test runs the same twelve tasks; running six of them here again through the study
    runner gave the same rows and took a minute. Here: that the two stored files agree, so that
    the runs there also check the numbers from before robot descriptions."""
    stored = json.loads((DATA / "panda_study_3seeds.json").read_text())
    baseline = json.loads((DATA / "study_baseline_3_seeds.json").read_text())["rows"]
    before = {(r["seed"], r["approach"], r["constraints"]): r for r in stored}
    assert len(baseline) == 12
    for row in baseline:
        key = (row["seed"], row["approach"], row["constraints"])
        ref = before[key]
        assert ref.keys() == row.keys(), key
        assert [k for k, v in ref.items() if not _same(v, row[k])] == [], key
    assert {k[1] for k in before} - {r["approach"] for r in baseline} == {"time_optimal"}


@pytest.mark.parametrize("name", ["ur5", "xarm7"])
def test_a_five_seed_study_runs_on_the_robot_with_no_contact_while_moving(tmp_path, name):
    rows = _study(tmp_path, {"robot": {"description": name},
                             "simulation": {"ideal_tracking": True, "time_cap": 40.0}},
                  5, ("path_consistent",), ("paper",))
    assert len(rows) == 5 and {r["seed"] for r in rows} == set(range(5))
    for r in rows:
        assert r["completed"], r
        assert r["contacts_moving"] == 0, r
        assert r["min_clearance_moving"] > 0.0
        assert r["worst_torque_ratio"] <= 1.0 + 1e-6
        assert all(math.isfinite(r[f"rms_r_sz_{i}"]) for i in range(1, 5))
    assert sum(r["r_stops"] for r in rows) > 0  # the person does come close: the test is not empty


def test_a_rotated_base_turns_gravity_and_moves_the_points_as_pinocchio_says(tmp_path):
    import yaml

    from safestop.robot.description import build_robot, load_description

    d = description("ur5").description.model_dump(mode="json", exclude_defaults=True)
    d["base"] = {"position": [0.3, -0.2, 1.1], "rpy": [0.4, -0.3, 1.2]}
    (tmp_path / "ur5.yaml").write_text(yaml.safe_dump(d))
    robot = build_robot(load_description(tmp_path / "ur5.yaml"))
    model, _, desc = _reference("ur5")
    base = pin.SE3(pin.rpy.rpyToMatrix(0.4, -0.3, 1.2), np.array([0.3, -0.2, 1.1]))
    model.gravity = pin.Motion(base.rotation.T @ np.array([0.0, 0.0, -9.81]), np.zeros(3))
    data, ref_data = robot.create_data(), model.createData()
    for q, qd, qdd in _states(robot, 10, seed=2):
        np.testing.assert_allclose(rnea(robot, data, q, qd, qdd), pin.rnea(model, ref_data, q, qd, qdd), atol=1e-9)
        pin.forwardKinematics(model, ref_data, q)
        pin.updateFramePlacements(model, ref_data)
        a, b = ssl_segments(robot, frame_points_and_velocities(robot, data, q, qd)[0])
        for k, s in enumerate(desc.ssls):
            np.testing.assert_allclose(a[k], _ref_point(model, ref_data, desc, base, s.start), atol=1e-9)
            np.testing.assert_allclose(b[k], _ref_point(model, ref_data, desc, base, s.end), atol=1e-9)


def test_a_robot_the_compiled_chain_cannot_hold_falls_back_to_pinocchio(tmp_path):
    import yaml

    from safestop.robot.description import build_robot, load_description
    from safestop.stops.planners import default_chain

    d = description("panda-urdf").description.model_dump(mode="json", exclude_defaults=True)
    for key in ("joints", "locked"):
        d.pop(key)  # every joint, the two prismatic fingers included
    d["ready"] = d["ready"] + [0.01, 0.01]
    d["limits"] = {"acceleration": [10.0] * 9, "torque_rate": [1000.0] * 9}
    (tmp_path / "panda9.yaml").write_text(yaml.safe_dump(d))
    robot = build_robot(load_description(tmp_path / "panda9.yaml"))
    assert robot.nq == 9
    with pytest.raises(ValueError, match="only revolute joints"):
        SerialChain.from_robot(robot)
    assert default_chain(robot) is None


@pytest.mark.parametrize("name", BUNDLED)
def test_the_bench_is_the_surface_the_base_is_mounted_on(name):
    # No SSL point of a URDF arm need be fixed to its base: the bench must still be at the
    # base's height, not at the floor.
    robot = load_robot(name)
    assert robot.bench_height() == pytest.approx(description(name).description.base.position[2], abs=1e-12)
    moved = load_robot(name, base_position=(0.0, 0.0, 0.5))
    assert moved.bench_height() == pytest.approx(0.5, abs=1e-12)


def test_ur5_random_trajectories_stay_above_the_bench():
    from safestop.paths.random_trajectory import RandomTrajectoryGenerator
    from safestop.robot.kinematics import frame_points

    robot = load_robot("ur5")
    gen = RandomTrajectoryGenerator(robot, robot.ready, bench_clearance=0.05)
    data = robot.create_data()
    for seed in range(2):
        path = gen.sample(seed).path
        z = np.array([frame_points(robot, data, path.q(g))[:, 2] for g in np.linspace(0.0, 1.0, 401)])
        # SSL 1 starts at the base, on joint 1's vertical axis: on the bench, never below it.
        assert z[:, 0] == pytest.approx(robot.bench_height(), abs=1e-9)
        assert z[:, 1:].min() >= robot.bench_height() + 0.05 - 1e-3


#: Franka's "Limits for Franka Research 3" (FCI documentation) and the FR3 datasheet, typed in
#: here from the documentation, not read from the URDF.
FR3_DATASHEET = {
    "tau_max": [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0],
    "qd_max": [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26],
    "qdd_max": [10.0] * 7,
    "tau_dot_max": [1000.0] * 7,
    "q_min": [-2.9007, -1.8361, -2.9007, -3.0770, -2.8763, 0.4398, -3.0508],
    "q_max": [2.9007, 1.8361, 2.9007, -0.1169, 2.8763, 4.6216, 3.0508],
}


def test_fr3_has_the_datasheet_limits_and_ships_its_urdf_meshes_and_licence():
    robot = load_robot("fr3")
    for attr, want in FR3_DATASHEET.items():
        np.testing.assert_allclose(getattr(robot.limits, attr), want, rtol=0, atol=1e-12, err_msg=attr)
    loaded = description("fr3")
    assert loaded.bundled and urdf_path(loaded).is_file()
    folder = urdf_path(loaded).parent
    assert "Apache License" in (folder / "LICENSE-Apache-2.0").read_text()
    assert "Franka Robotics GmbH" in (folder / "NOTICE").read_text()
    # The TCP is the hand's, 0.1034 m beyond the flange (frame 8, 0.107 m beyond frame 7).
    data = robot.create_data()
    pin.framesForwardKinematics(robot.pin_model, data, robot.ready)
    flange = data.oMf[robot.pin_model.getFrameId("fr3_link8")]
    tcp = data.oMf[robot.pin_model.getFrameId(robot.tcp_frame)]
    np.testing.assert_allclose(flange.actInv(tcp.translation), [0.0, 0.0, 0.1034], atol=1e-12)


def test_safestop_robots_lists_fr3_and_fit_ssl_writes_beside_the_caller_not_into_the_package(
        tmp_path, capsys, monkeypatch):
    from safestop.cli import main
    from safestop.robot.description import load_description

    assert main(["robots"]) == 0
    assert any(line.startswith("fr3 ") for line in capsys.readouterr().out.splitlines())
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in urdf_path(description("fr3")).parent.parent.iterdir())
    assert main(["robot", "fit-ssl", "fr3"]) == 0
    written = tmp_path / "fr3-fitted.yaml"
    assert written.is_file()
    assert sorted(p.name for p in urdf_path(description("fr3")).parent.parent.iterdir()) == before
    fitted = build_robot(load_description(written))
    np.testing.assert_allclose(fitted.ssl_radii, load_robot("fr3").ssl_radii, rtol=0, atol=1e-12)
