"""The Franka bridge against franky-sim: real stops through libfranka, measured independently.

One franky-sim server for this module's tests (each server binds its own 127.x address, so
several runs can share a machine). The scenario: the FR3 follows a three-waypoint path while the walking person of the
examples/franka/franky-sim.yaml comes up to 1 m from the base; the supervisor stops the arm
as the person comes close and resumes 0.5 s after they have gone. The TCP path deviation during the stops is
measured here from the recorded joint positions with Pinocchio's forward kinematics of the
URDF file itself, against the path's geometry sampled densely, not with the bridge's own
measurement code.
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pyarrow.parquet as pq
import pytest

pytest.importorskip("pylibfranka", reason="the franka extra: pip install 'safestop[franka]'")

from safestop.cli import main  # noqa: E402
from safestop.franka import bridge as bridge_module  # noqa: E402
from safestop.franka.bridge import approach_duration, run_bridge  # noqa: E402
from safestop.franka.client import FrankaError, readiness_problem  # noqa: E402
from safestop.franka.command_limits import command_excess, fr3_velocity_limits  # noqa: E402
from safestop.paths.path_file import load_path  # noqa: E402
from safestop.robot.bundled import description, load_robot  # noqa: E402
from safestop.robot.description import urdf_path  # noqa: E402
from safestop.supervisor import HumanObservation, State  # noqa: E402
from safestop.supervisor.supervisor import STATE_CODES  # noqa: E402

# Under pytest-xdist's --dist loadgroup the module's tests share one worker, so that its
# module-scoped fixtures (a franky-sim server and a 20 s scenario run against it) run once; the
# server goes when the module ends (its physics loop takes a third of a core while it runs).
pytestmark = pytest.mark.xdist_group("franka_bridge")

#: franky-sim's initial pose (its DEFAULT_INITIAL_JOINT_POS), where the path starts.
HOME = (0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785)
EXAMPLE = Path(__file__).parent.parent / "examples" / "franka"
PATH_CSV = (EXAMPLE / "path.csv").read_text()
# The person and the monitors for franky-sim (the file says why).
CONFIG = EXAMPLE / "franky-sim.yaml"
SEGMENT = "1.5"


@pytest.fixture(scope="module")
def franky_sim():
    from safestop.franka.sim import FrankySim

    sim = FrankySim()
    try:
        sim.start()
    except FrankaError as exc:
        pytest.skip(f"franky-sim: {exc}")
    try:
        yield sim
    finally:
        sim.stop()


@pytest.fixture(scope="module")
def stop_run(franky_sim, tmp_path_factory):
    """One CLI run of the scenario against the session's server: its folder and summary."""
    import json

    folder = tmp_path_factory.mktemp("franka")
    (folder / "path.csv").write_text(PATH_CSV)
    policy = os.sched_getscheduler(0)
    rc = main(["franka", "--host", franky_sim.host, "--path", str(folder / "path.csv"), "--segment-time", SEGMENT,
               "--config", str(CONFIG), "--move-to-start", "--time-cap", "20",
               "--out", str(folder / "out")])
    # libfranka made this thread SCHED_FIFO 99 for the motion (it may, as root); the bridge gives
    # it back: a test worker left real-time starves every later test and process of the machine.
    assert os.sched_getscheduler(0) == policy
    summary = json.loads((folder / "out" / "franka.json").read_text())
    return rc, folder, summary


def _tcp_model():
    """Pinocchio's model of the bundled URDF file, reduced to the arm, and its TCP frame."""
    full = pin.buildModelFromUrdf(str(urdf_path(description("fr3"))))
    locked = [full.getJointId(n) for n in ("fr3_finger_joint1", "fr3_finger_joint2")]
    model = pin.buildReducedModel(full, locked, pin.neutral(full))
    return model, model.getFrameId("fr3_hand_tcp")


def _tcp(model, fid, qs):
    data = model.createData()
    out = []
    for q in qs:
        pin.framesForwardKinematics(model, data, np.asarray(q, float))
        out.append(data.oMf[fid].translation.copy())
    return np.array(out)


def test_the_bridge_drives_the_fr3_through_stops_and_keeps_the_tcp_on_the_path(stop_run):
    rc, folder, s = stop_run
    assert rc == 0, s["errors"]
    assert s["completed"] and s["errors"] == []
    causes = set(s["stop_causes"])
    assert s["stops"] >= 2 and "danger" in causes and causes <= {"danger", "late_call"}
    if "late_call" in causes:
        # Only a libfranka period longer than the watchdog's three (franky-sim runs at 0.35-0.45 of
        # real time and stalls now and then): a real arm would have lost those commands.
        assert s["longest_period_ms"] > 3.0
    assert s["rate_limiter"].startswith("off")
    # The commands a real FR3 would refuse: velocity and acceleration never (jerk is not yet a
    # constraint of the stop, see docs/integration.md).
    assert s["command_velocity_excess"] == 0 and s["command_acceleration_excess"] == 0
    table = pq.read_table(folder / "out" / "franka.parquet").to_pandas()
    q = table[[f"q_{i}" for i in range(1, 8)]].to_numpy()
    q_cmd = table[[f"q_cmd_{i}" for i in range(1, 8)]].to_numpy()
    # Every cycle is recorded: the command sent, the state measured, the time per cycle.
    assert len(table) == s["cycles"] and np.isfinite(table["update_us"]).all() and (table["period"] >= 0).all()
    np.testing.assert_allclose(q_cmd[0], q[0], atol=1e-4)  # the first command is where the arm is

    # Independently: the path's TCP curve, densely, and the measured TCP during the stops.
    robot = load_robot("fr3")
    path = load_path(folder / "path.csv", robot, segment_time=float(SEGMENT)).path
    model, fid = _tcp_model()
    curve = _tcp(model, fid, [path.q(g) for g in np.linspace(0.0, 1.0, 20001)])
    stopping = table["state"].isin(["reacting", "stopping", "stopped"]).to_numpy() & (table["phase"] == 1).to_numpy()
    assert stopping.sum() > 50
    points = _tcp(model, fid, q[stopping][::5])
    deviation_mm = np.array([np.linalg.norm(curve - p, axis=1).min() for p in points]) * 1e3
    # The sampling itself is below 0.1 mm between samples; the arm stays within 3 mm of the path.
    assert deviation_mm.max() < 3.0, deviation_mm.max()
    # The bridge's own measurement of the same agrees with this one.
    assert s["max_stop_deviation_mm"] == pytest.approx(deviation_mm.max(), abs=0.5)


def test_a_stop_the_arm_settles_from_ends_where_the_plan_said(stop_run):
    _, _, s = stop_run
    stops = s["stop_measures"]
    assert max(m["planned_mm"] for m in stops) > 5.0  # a stop from speed (7.8 mm in this scenario)
    settled = [m for m in stops if m["settled"]]
    # One or two: the person walks on the run's clock (every 6.5 s) and the path phase lasts about
    # 6 s, so a stop in the move to the start (a franky-sim stall that the watchdog answers, or a
    # slow start on a loaded machine) shifts the path by a second and it meets the person once.
    assert len(settled) >= 1
    for m in settled:
        # franky-sim's controller lags 0.1 s, but converges on the command once it holds still.
        assert abs(m["measured_mm"] - m["planned_mm"]) < 1.0 + 0.01 * m["planned_mm"], m


def test_a_run_leaves_no_planning_process_behind(stop_run):
    # The rehearsals' and the phases' supervisors are closed: their planning processes ended
    # before the run returned, not whenever a collection finds them (perhaps inside a cycle).
    import multiprocessing

    assert [p for p in multiprocessing.active_children() if p.name == "safestop-stop-planning"] == []


def test_the_summary_reports_the_time_per_cycle(stop_run):
    _, _, s = stop_run
    for k in ("update_us_median", "update_us_p99", "cycle_us_median", "missed_cycles", "longest_period_ms"):
        assert np.isfinite(s[k]), k
    assert s["robot_seconds"] > 3.0  # the path's 3 s at least


def test_an_unreachable_host_gives_a_clear_error_and_no_motion():
    robot = load_robot("fr3")
    path = load_path_text(robot)
    with pytest.raises(FrankaError, match=r"cannot connect to a Franka at '127\.91\.7\.3'"):
        run_bridge(robot, path, _human(), "127.91.7.3")


def test_a_description_with_another_joint_count_is_refused_before_connecting():
    robot = load_robot("ur5")
    path = load_path_text(robot, PATH_CSV_6)
    with pytest.raises(FrankaError, match="has 6 joints but a Franka arm has 7"):
        run_bridge(robot, path, _human(), "127.91.7.3")  # nothing there: the joint count is checked first


def test_a_server_of_another_protocol_version_is_refused_with_both_versions(tmp_path):
    host = _free_loopback()
    server = tmp_path / "server.py"
    server.write_text(textwrap.dedent(f"""
        import socket, struct, time
        s = socket.socket(); s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(({host!r}, 1337)); s.listen(1); print("ready", flush=True)
        c, _ = s.accept(); data = c.recv(1024)
        _, command_id, _ = struct.unpack("<III", data[:12])
        version = struct.unpack("<H", data[12:14])[0]
        # Connect's reply: status 1 (incompatible library version) and the server's version.
        c.sendall(struct.pack("<III", 0, command_id, 20) + struct.pack("<BH5x", 1, version + 1))
        time.sleep(2)
    """))
    # Its own process: pylibfranka holds the GIL while it connects.
    proc = subprocess.Popen([sys.executable, str(server)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        with pytest.raises(FrankaError, match="another libfranka protocol version.*Incompatible library version"):
            run_bridge(load_robot("fr3"), load_path_text(load_robot("fr3")), _human(), host)
    finally:
        proc.kill()
        proc.wait(5)


@pytest.mark.parametrize(("mode", "errors", "n", "expected"), [
    ("Reflex", "", 7, "in mode Reflex, not Idle"),
    ("UserStopped", "", 7, "in mode UserStopped"),
    ("Guiding", "", 7, "in mode Guiding"),
    ("Idle", "joint_position_limits_violation", 7, r"reports errors \(joint_position_limits_violation\)"),
    ("Idle", "", 6, "reports 6 joint positions but the description has 7"),
    ("Idle", "", 7, ""),
])
def test_a_robot_in_reflex_error_or_guiding_state_may_not_start(mode, errors, n, expected):
    state = SimpleNamespace(robot_mode=SimpleNamespace(name=mode), current_errors=errors, q=[0.0] * n)
    got = readiness_problem(state, 7)
    assert (got == "") if expected == "" else (re.search(expected, got) is not None), got


def test_a_robot_in_reflex_gets_no_motion_command(monkeypatch):
    started = []

    class Arm:
        def read_once(self):
            return SimpleNamespace(robot_mode=SimpleNamespace(name="Reflex"), current_errors="", q=list(HOME))

        def start_joint_position_control(self, *a):
            started.append(a)

    monkeypatch.setattr(bridge_module, "connect", lambda host: Arm())
    with pytest.raises(FrankaError, match="in mode Reflex.*no motion was commanded"):
        run_bridge(load_robot("fr3"), load_path_text(load_robot("fr3")), _human(), "fake")
    assert started == []


def test_a_robot_away_from_the_start_needs_move_to_start(monkeypatch):
    class Arm:
        def read_once(self):
            return SimpleNamespace(robot_mode=SimpleNamespace(name="Idle"), current_errors="",
                                   q=[0.3, *HOME[1:]], dq=[0.0] * 7, tau_J=[0.0] * 7)

        def start_joint_position_control(self, *a):
            raise AssertionError("no motion may start")

    monkeypatch.setattr(bridge_module, "connect", lambda host: Arm())
    with pytest.raises(FrankaError, match=r"0\.300 rad \(joint 1\) from the path's start.*--move-to-start"):
        run_bridge(load_robot("fr3"), load_path_text(load_robot("fr3")), _human(), "fake")


def test_the_fr3_velocity_limit_falls_to_zero_at_the_position_limits():
    # q4 = 0 is beyond joint 4's upper limit, q6 = 0 below joint 6's lower one: only back inside.
    up, low = fr3_velocity_limits(np.zeros(7))
    np.testing.assert_allclose(up, [2.62, 2.62, 2.62, 0.0, 5.26, 4.18, 5.26])
    np.testing.assert_allclose(low, [-2.62, -2.62, -2.62, -2.62, -5.26, 0.0, -5.26])
    # Joint 1 at 2.7 rad: -0.30 + sqrt(12 (2.7501 - 2.7)), from Franka's table, by hand: 0.4754.
    q = np.array([2.7, -1.0, 0.0, -1.5, 0.0, 1.5, 0.0])
    up, low = fr3_velocity_limits(q)
    assert up[0] == pytest.approx(-0.30 + np.sqrt(12.0 * 0.0501), abs=1e-12)
    assert low[0] == pytest.approx(-2.62)
    assert (up >= 0).all() and (low <= 0).all()


def test_the_command_check_counts_what_the_arm_would_refuse():
    t = np.arange(200) * 1e-3
    q0 = np.array(HOME)
    smooth = q0 + 0.5 * np.outer(t ** 2, np.ones(7)) * 2.0  # 2 rad/s^2 from rest
    ok = command_excess(smooth, t)
    assert ok.velocity == ok.acceleration == 0 and ok.worst_acceleration_ratio == pytest.approx(0.2, abs=1e-6)
    jump = smooth.copy()
    jump[100:, 0] += 1e-3  # 1 mrad in one cycle: 1 rad/s for a cycle, and 1000 rad/s^2
    bad = command_excess(jump, t)
    assert bad.acceleration >= 1 and bad.jerk >= 1 and bad.worst_acceleration_ratio > 50
    # A cycle missed by the loop is a 2 ms step, not a jump.
    skipped = np.delete(np.arange(200), 100)
    assert command_excess(smooth[skipped], t[skipped]).acceleration == 0


def test_the_approach_stays_within_its_share_of_the_limits():
    robot = load_robot("fr3")
    a, b = np.array(HOME), np.array(HOME) + np.array([0.5, -0.2, 0.0, 0.3, 0.0, 0.0, 0.0])
    T = approach_duration(a, b, robot, 0.2)
    u = np.linspace(0.0, 1.0, 20001)
    s_dot = (30 * u ** 2 - 60 * u ** 3 + 30 * u ** 4) / T
    s_ddot = (60 * u - 180 * u ** 2 + 120 * u ** 3) / T ** 2
    d = np.abs(b - a)
    assert (np.outer(s_dot, d).max(axis=0) <= 0.2 * robot.limits.qd_max + 1e-9).all()
    assert (np.outer(np.abs(s_ddot), d).max(axis=0) <= 0.2 * robot.limits.qdd_max + 1e-9).all()


@pytest.mark.parametrize(("extra", "expected"), [
    ([], "give --host HOST"),
    (["--host", "127.91.7.3", "--sim"], "give --host HOST"),
    (["--host", "127.91.7.3", "--robot", "nope"], "--robot: unknown robot 'nope'"),
    (["--host", "127.91.7.3", "--human", "Nope"], "safestop franka: human"),
    (["--host", "127.91.7.3", "--approach", "nope"], "--approach"),
])
def test_safestop_franka_refuses_bad_arguments_before_connecting(tmp_path, extra, expected):
    (tmp_path / "p.csv").write_text(PATH_CSV)
    with pytest.raises(SystemExit, match=re.escape(expected)):
        main(["franka", "--path", str(tmp_path / "p.csv"), "--out", str(tmp_path / "o"), *extra])


# --- helpers -----------------------------------------------------------------------------
PATH_CSV_6 = """q1,q2,q3,q4,q5,q6
0.0,-1.571,1.571,0.0,1.571,0.0
0.3,-1.3,1.4,0.0,1.571,0.0
"""


def load_path_text(robot, text: str = PATH_CSV):
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "path.csv"
        p.write_text(text)
        return load_path(p, robot, segment_time=2.5)


def _human():
    from safestop.config import default_config
    from safestop.factory import make_human

    return make_human(default_config())


def _free_loopback() -> str:
    rng = np.random.default_rng()
    for _ in range(50):
        host = f"127.{rng.integers(100, 250)}.{rng.integers(1, 250)}.{rng.integers(1, 250)}"
        with socket.socket() as s:
            try:
                s.bind((host, 1337))
                return host
            except OSError:
                continue
    raise RuntimeError("no free loopback address")



class _FakeArm:
    """An arm at HOME that goes into reflex after ``reflex_at`` cycles, or whose writeOnce raises."""

    def __init__(self, reflex_at: int | None = None, raise_at: int | None = None) -> None:
        self.reflex_at, self.raise_at, self.cycles, self.written, self.stopped = reflex_at, raise_at, 0, [], False

    def _state(self, mode: str):
        return SimpleNamespace(robot_mode=SimpleNamespace(name=mode), current_errors="", q=list(HOME),
                               dq=[0.0] * 7, tau_J=[0.0] * 7)

    def read_once(self):
        return self._state("Idle")

    def start_joint_position_control(self, mode):
        arm = self

        class Control:
            def readOnce(self):
                arm.cycles += 1
                reflex = arm.reflex_at is not None and arm.cycles >= arm.reflex_at
                period = SimpleNamespace(to_sec=lambda: 0.0 if arm.cycles == 1 else 1e-3)
                return arm._state("Reflex" if reflex else "Move"), period

            def writeOnce(self, command):
                if arm.raise_at is not None and arm.cycles >= arm.raise_at:
                    raise RuntimeError("libfranka: Move command aborted: motion aborted by reflex!")
                arm.written.append(list(command.q))

        return Control()

    def stop(self):
        self.stopped = True


@pytest.mark.parametrize(("arm", "expected"), [
    (_FakeArm(reflex_at=50), "robot mode Reflex"),
    (_FakeArm(raise_at=50), "RuntimeError: libfranka: Move command aborted"),
])
def test_a_reflex_or_control_error_during_the_motion_ends_it_as_a_failure(monkeypatch, arm, expected):
    monkeypatch.setattr(bridge_module, "connect", lambda host: arm)
    res = run_bridge(load_robot("fr3"), load_path_text(load_robot("fr3")), _human(), "fake")
    assert not res.ok and not res.summary["completed"]
    assert len(res.summary["errors"]) == 1 and expected in res.summary["errors"][0]
    assert len(arm.written) == 49 and arm.stopped  # no command after the error; the arm is released


def test_without_the_franka_extra_one_line_says_how_to_install_it(monkeypatch, tmp_path):
    from safestop.franka import sim
    from safestop.franka.client import pylibfranka

    monkeypatch.setitem(sys.modules, "pylibfranka", None)  # import pylibfranka now fails
    with pytest.raises(FrankaError, match=r"needs pylibfranka .*install it with: pip install 'safestop\[franka\]'"):
        pylibfranka()
    with pytest.raises(SystemExit, match=r"^safestop franka: the Franka bridge needs pylibfranka"):
        main(["franka", "--host", "127.91.7.3", "--path", str(EXAMPLE / "path.csv"), "--out", str(tmp_path)])
    monkeypatch.setattr(sim.shutil, "which", lambda name: None)
    monkeypatch.setattr(sim.sys, "executable", str(tmp_path / "python"))
    with pytest.raises(FrankaError, match=r"franky-sim is not installed; install it with: pip install"):
        sim.franky_sim_command()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the parent-death signal is Linux's")
def test_a_killed_run_leaves_no_franky_sim_server_behind(tmp_path):
    """A process that started the server and is killed outright (no ``stop``) takes it along."""
    pytest.importorskip("franky_sim", reason="franky-sim is not installed")
    script = tmp_path / "start.py"
    script.write_text("import os, time\nfrom safestop.franka.sim import FrankySim\n"
                      "s = FrankySim(); s.start(); print(s._proc.pid, flush=True); time.sleep(600)\n")
    child = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        server = int(child.stdout.readline())
        assert _alive(server)
    finally:
        child.kill()
        child.wait(10)
    deadline = time.monotonic() + 20
    while _alive(server) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(server)


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead but not reaped by its init, counts as dead)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ")[-1][0] != "Z"
    except FileNotFoundError:
        return False


class _ExtrapolatingArm(_FakeArm):
    """An arm that follows its commands exactly and, over lost packets, moves on at constant
    acceleration from its last three commands (libfranka's model of a lost packet). The periods
    are 1 ms but at the cycles of ``gaps`` (cycle -> period [ms])."""

    def __init__(self, gaps: dict[int, int]) -> None:
        super().__init__()
        self.gaps, self.times, self.q = gaps, [], np.array(HOME, dtype=float)

    def _state(self, mode: str):
        return SimpleNamespace(robot_mode=SimpleNamespace(name=mode), current_errors="", q=list(self.q),
                               dq=[0.0] * 7, tau_J=[0.0] * 7)

    def start_joint_position_control(self, mode):
        arm = self

        class Control:
            def readOnce(self):
                arm.cycles += 1
                ms = 0 if arm.cycles == 1 else arm.gaps.get(arm.cycles, 1)
                w = arm.written
                if ms > 1 and len(w) >= 3:
                    v = np.subtract(w[-1], w[-2]) / 1e-3
                    a = (np.subtract(w[-1], w[-2]) - np.subtract(w[-2], w[-3])) / 1e-6
                    h = (ms - 1) * 1e-3  # where the arm is one period before the next command
                    arm.q = np.asarray(w[-1]) + v * h + 0.5 * a * h * h
                elif w:
                    arm.q = np.asarray(w[-1], dtype=float)
                arm.times.append((arm.times[-1] if arm.times else 0.0) + ms * 1e-3)
                return arm._state("Move"), SimpleNamespace(to_sec=lambda: ms * 1e-3)

            def writeOnce(self, command):
                arm.written.append(list(command.q))

        return Control()


def _inline_planning(monkeypatch):
    """The supervisors plan their stops in the cycle (reproducible whatever the machine's load:
    the fake arm does not wait for real time, so a planning worker would fall behind)."""
    import functools

    from safestop import factory

    monkeypatch.setattr(factory, "make_supervisor", functools.partial(factory.make_supervisor, worker="inline"))


def test_lost_packets_the_arm_bridges_do_not_make_the_command_step_back(monkeypatch):
    # Lost packets while the arm moves: 3 (a 4 ms period, a late call) and 11 (12 ms). The arm
    # moved on over them; the command after the gap must continue from where it is, not from
    # the last command (which, re-based, is a quarter of the velocity for one packet).
    robot = load_robot("fr3")
    gaps = {1500: 4, 2000: 12}
    arm = _ExtrapolatingArm(gaps)
    monkeypatch.setattr(bridge_module, "connect", lambda host: arm)
    _inline_planning(monkeypatch)
    from safestop.franka.bridge import BridgeSettings

    far = SimpleNamespace(observation=lambda t, stamp=None: HumanObservation(
        np.array([[9.0, 9.0, 0.9]]), np.array([[9.0, 9.0, 1.5]]), np.array([0.2]), t if stamp is None else stamp))
    res = run_bridge(robot, load_path_text(robot), far, "fake", BridgeSettings(time_cap=3.0))
    states = res.series["state"]
    on_law = (STATE_CODES[State.MOVING], STATE_CODES[State.RESUMING])
    assert all(states[k - 2] in on_law for k in gaps), "the packets are lost while the arm moves"
    assert set(res.summary["stop_causes"]) == {"late_call"}
    # Independently of the bridge's count: libfranka's backward differences of what was sent,
    # at the times it was sent for.
    q, t = np.array(arm.written), np.array(arm.times[:len(arm.written)])
    v = np.diff(q, axis=0) / np.diff(t)[:, None]
    tv = 0.5 * (t[1:] + t[:-1])
    a = np.diff(v, axis=0) / np.diff(tv)[:, None]
    assert np.abs(a).max() <= 10.0, np.abs(a).max()  # the FR3's 10 rad/s^2
    # The velocity over each gap is the motion's (the arm's own extrapolation), not a fraction.
    for k in gaps:
        i = k - 1  # the command written after the gap's period
        speed_before = np.abs(v[i - 2]).max()
        assert np.abs(v[i - 1]).max() == pytest.approx(speed_before, rel=0.05)


def test_a_supervisor_that_re_bases_steps_back_over_the_same_lost_packets(monkeypatch):
    # The same arm with the supervisor told the robot holds its command (extrapolated_cycles
    # 0): the command's velocity drops over the gap, an acceleration no FR3 would accept.
    robot = load_robot("fr3")
    arm = _ExtrapolatingArm({1500: 4})
    monkeypatch.setattr(bridge_module, "connect", lambda host: arm)
    _inline_planning(monkeypatch)
    monkeypatch.setattr(bridge_module, "LIBFRANKA_EXTRAPOLATED_CYCLES", 0)
    from safestop.franka.bridge import BridgeSettings

    far = SimpleNamespace(observation=lambda t, stamp=None: HumanObservation(
        np.array([[9.0, 9.0, 0.9]]), np.array([[9.0, 9.0, 1.5]]), np.array([0.2]), t if stamp is None else stamp))
    res = run_bridge(robot, load_path_text(robot), far, "fake", BridgeSettings(time_cap=2.0))
    assert res.series["state"][1498] == STATE_CODES[State.MOVING]
    assert res.summary["command_acceleration_excess"] >= 1


def test_a_tracked_person_drives_the_bridge_on_the_phase_clock(monkeypatch):
    # A person seen through a 100 Hz tracker with 5 ms latency (data up to 15 ms old, within
    # max_data_age): the bridge hands the tracker's own stamps to the supervisor on its clock.
    from safestop.franka.bridge import BridgeSettings
    from safestop.human import TrackedMotion

    robot = load_robot("fr3")
    arm = _ExtrapolatingArm({})
    monkeypatch.setattr(bridge_module, "connect", lambda host: arm)
    _inline_planning(monkeypatch)
    tracked = TrackedMotion(_human(), rate=100.0, latency=0.005)
    res = run_bridge(robot, load_path_text(robot), tracked, "fake", BridgeSettings(time_cap=1.5))
    assert res.summary["errors"] == []
    causes = set(res.summary["stop_causes"])
    assert not causes & {"human_data_stale", "human_data_from_future", "human_data_malformed"}, causes
    assert STATE_CODES[State.MOVING] in set(res.series["state"].tolist())
