"""The ROS 2 node over a real DDS (Fast DDS on loopback, this run's own domain): a person walking
in, silence, bad messages, and a shutdown and restart (issue "Into a ROS 2 cell").

The node runs as its own process (``safestop ros2``), the cell (:mod:`safestop.ros2.cell`) in this one.
What the tests check comes from outside the node: the person's geometry is the test's own, the
robot's from Pinocchio's forward kinematics of the commanded joints; from the node the tests take
only what it publishes (the commands, and each cycle's r_SZ and S_h in the diagnostics).
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="the ros extra is not installed (pip install 'safestop[ros]')")

import pinocchio as pin  # noqa: E402

from safestop.robot.bundled import load_robot  # noqa: E402
from safestop.ros2.cell import CONFIG, EVERY_CYCLE, Q_START, Cell, start_node  # noqa: E402

pytestmark = pytest.mark.xdist_group("ros2")
PATH = Path(__file__).resolve().parents[1] / "examples" / "franka" / "path.csv"
PERIOD = 0.0025
T_R = 0.01
DELTA = 4 * PERIOD  # the braking instants' spacing (plan_spacing periods)
MAX_AGE = 0.05
MOVING = ("moving", "resuming")


@pytest.fixture(scope="module")
def domain():
    """This run's DDS domain (each xdist worker and each run apart), set for this process too."""
    d = 20 + (os.getpid() % 80)
    os.environ["ROS_DOMAIN_ID"] = str(d)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return d


@pytest.fixture()
def cell(domain):
    c = Cell()
    yield c
    c.close()


def _stop(proc, timeout: float = 15.0) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except Exception:
        proc.kill()
        out, _ = proc.communicate()
    return out


def _standing(x: float, y: float = 0.0):
    """A person standing at (x, y): torso, head, two arms reaching forward (capsules)."""
    a = np.array([[x, y, 0.9], [x, y, 1.55], [x, y + 0.2, 1.4], [x, y - 0.2, 1.4]])
    b = np.array([[x, y, 1.4], [x, y, 1.7], [x - 0.3, y + 0.2, 1.2], [x - 0.3, y - 0.2, 1.2]])
    return a, b, np.array([0.2, 0.12, 0.06, 0.06])


def _moving_for(cell: Cell, seconds: float, timeout: float = 40.0) -> None:
    """Wait until the node has commanded motion for ``seconds`` without a stop."""
    cell.wait_for(lambda c: c.moving_for(seconds, PERIOD), timeout, f"the robot did not move for {seconds} s")


def _axes(robot, q):
    """Robot SSL axes at ``q`` by Pinocchio's own forward kinematics (not the supervisor's chain)."""
    data = robot.pin_model.createData()
    pin.framesForwardKinematics(robot.pin_model, data, np.asarray(q, float))
    pts = np.array([data.oMf[robot.pin_model.getFrameId(f)].translation for f in robot.point_frames])
    idx = robot.ssl_point_index
    return pts[idx[:, 0]], pts[idx[:, 1]]


def _segment_distance(p0, p1, q0, q1, n: int = 41) -> float:
    """Distance between two segments by dense sampling of one and projection onto the other."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    p = p0 + s * (p1 - p0)
    d = q1 - q0
    L = float(d @ d)
    u = np.clip(((p - q0) @ d) / L, 0.0, 1.0) if L > 0 else np.zeros(n)
    return float(np.min(np.linalg.norm(p - (q0 + u[:, None] * d), axis=1)))


def _triangle(t: float, near: float, far: float, speed: float) -> float:
    """Distance of a person walking from ``far`` to ``near`` and back, again and again."""
    span = far - near
    u = (speed * t) % (2.0 * span)
    return far - u if u <= span else near + (u - span)


def _entries(robot, diags, commands, person, gaps=None):
    """The cycles at which a person's capsule comes inside a robot SSL's zone while the robot
    moves: by Pinocchio's kinematics of the commanded q, the person's own capsules at the stamp
    of the data the node used, and the r_SZ and S_h the node published for that cycle.

    ``gaps`` (a dict, optional) keeps each cycle's gap between the capsules and the zones from
    one call to the next: the test asks again every second while the node runs beside it, and
    recomputing every cycle's geometry each time would take the node's machine from it."""
    gaps = {} if gaps is None else gaps
    events, armed, recent = [], False, []
    for k, d in enumerate(diags):
        recent = (recent + [d.state in MOVING])[-3:]
        gap = gaps.get(k)
        if gap is None:
            r_sz = np.array([float(d.values.get(f"r_sz_{i + 1}", "nan")) for i in range(robot.n_ssl)])
            s_h = float(d.values.get("s_h", "nan"))
            if d.stamp_ns not in commands or d.values.get("people_stamp_ns", "0") == "0" or \
                    not (np.isfinite(r_sz).all() and np.isfinite(s_h)):
                armed = False
                continue
            a_r, b_r = _axes(robot, commands[d.stamp_ns])
            a_h, b_h, r_h = person(int(d.values["people_stamp_ns"]))
            gap = gaps[k] = min(_segment_distance(a_r[i], b_r[i], a_h[j], b_h[j]) - r_h[j] - r_sz[i] - s_h
                                for i in range(robot.n_ssl) for j in range(len(r_h)))
        if gap < -1e-3 and armed:
            events.append(k)
        # Armed: outside every zone while the robot moves, or two cycles after it moved. The node
        # may decide a cycle before this geometry does (its check takes the measured q brought
        # to the cycle's time, up to a cycle of motion from the command of the same stamp): an
        # entry it answered early is an entry too.
        armed = gap >= -1e-3 and any(recent)
    return events


def _clean(diags, k) -> bool:
    """Whether the entry at ``diags[k]`` met no late call while it was answered.

    A late call while the node reacts re-bases the motion (the robot held over the missed
    cycles): its braking then starts that much later, by design, so such entries are not timed.
    A node that did not run at all for a while (a loaded machine) shows it only in the first
    cycle after the gap, which may lie beyond the window: that cycle counts too."""
    end = diags[k].stamp_ns + (T_R + DELTA + 2 * PERIOD) * 1e9
    upto = next((i for i in range(k, len(diags)) if diags[i].stamp_ns > end), len(diags) - 1)
    return not any(d.values.get("cause") == "late_call" for d in diags[k:upto + 1])


def test_a_person_walking_in_is_answered_by_a_stop_within_t_r_and_one_cycle(cell, tmp_path):
    """A person walks at 1.0 m/s towards the arm and back, again and again, once it moves. At
    every cycle where their data first puts a capsule inside a robot SSL's zone while the robot
    moves (by the test's geometry, :func:`_entries`), the node commands a stop in that cycle or
    the next, and its braking starts within t_r + Delta (Delta: the braking instants' spacing,
    four cycles here; with plan_spacing 1, t_r plus one cycle)."""
    robot = load_robot("panda")
    walk = {"t0": None}

    def person(now_ns):
        if walk["t0"] is None:
            return _standing(2.5)
        return _standing(_triangle((now_ns - walk["t0"]) * 1e-9, 0.3, 2.5, 1.0))

    cell.person = person
    record = tmp_path / "run.mcap"
    # 10 s segments: the arm moves for 20 s, so that the walk meets it moving several times
    # (with 3 s segments it could reach the end of its path after one or two).
    proc = start_node(tmp_path, int(os.environ["ROS_DOMAIN_ID"]), PATH, EVERY_CYCLE, extra=("--record", str(record)),
                      segment_time=10.0)
    try:
        _moving_for(cell, 0.1)
        walk["t0"] = time.time_ns()
        end = time.monotonic() + 25.0
        gaps = {}
        while time.monotonic() < end:
            time.sleep(1.0)
            # The commands the cell took (the latest of each moment) are enough to see entries.
            with cell._lock:
                seen = {stamp: q for _, stamp, q, _ in cell.commands}
            diags = list(cell.diags)
            if sum(diags[-1].stamp_ns - diags[k].stamp_ns > 2e8 and _clean(diags, k)
                   for k in _entries(robot, diags, seen, person, gaps)) >= 2:
                break
    finally:
        out = _stop(proc)
    assert proc.returncode == 0, out
    # Every command, from the node's recording.
    from mcap_ros2.reader import read_ros2_messages

    commands = {}
    for m in read_ros2_messages(str(record), topics=["/safestop/command"]):
        st = m.ros_msg.header.stamp
        commands[st.sec * 1_000_000_000 + st.nanosec] = np.array(m.ros_msg.points[0].positions)
    diags = list(cell.diags)
    robot_events = [k for k in _entries(robot, diags, commands, person)
                    if diags[-1].stamp_ns - diags[k].stamp_ns > 2e8]
    assert robot_events, "the person never entered a zone while the robot moved"
    timed = [k for k in robot_events if _clean(diags, k)]
    assert timed, f"every entry met a late call: {len(robot_events)} entries"
    for k in timed:
        t_in = diags[k].stamp_ns
        decided = next(d for d in diags[k:] if d.state not in MOVING)
        # (On failure, also what the node saw at the entry and the cycles after it: its margin
        # and distance, and the age of its people data.)
        assert decided.stamp_ns <= t_in + PERIOD * 1e9 * 1.01, (
            decided.stamp_ns - t_in, decided.state, decided.values.get("cause"),
            sum(t_in < d.stamp_ns < decided.stamp_ns for d in diags), "cycles in between",
            [(d.state, d.values.get("margin"), d.values.get("distance"), d.values.get("s_h"),
              (d.stamp_ns - int(d.values.get("people_stamp_ns", "0"))) * 1e-6)
             for d in diags[k:k + 6]])
        assert decided.values["cause"] in ("danger",) or decided.level == 2, decided.values
        # Braking within t_r + Delta of the decision (docs/method.md, "Stops planned ahead": at
        # the first planned braking instant at least t_r ahead): then it is stopping (or at
        # rest), and it does not move on in between.
        window = [d for d in diags[k:] if d.stamp_ns <= decided.stamp_ns + (T_R + DELTA) * 1e9 * 1.01]
        assert all(d.state not in MOVING for d in window if d.stamp_ns >= decided.stamp_ns)
        after = next(d for d in diags[k:] if d.stamp_ns > decided.stamp_ns + (T_R + DELTA) * 1e9 * 1.01)
        assert after.state in ("stopping", "stopped"), (after.stamp_ns - decided.stamp_ns, after.state)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["at_rest"] and summary["cycles"] > 100


def test_silence_on_the_people_topic_stops_the_robot(cell, tmp_path):
    """And the run's recording holds every input and output (read back with mcap_ros2)."""
    cell.person = lambda now_ns: _standing(3.0)
    proc = start_node(tmp_path, int(os.environ["ROS_DOMAIN_ID"]), PATH, extra=("--record", str(tmp_path / "run.mcap")))
    try:
        _moving_for(cell, 0.1)
        cell.silent = True
        time.sleep(0.03)  # a message being sent as the cell fell silent is the last one
        t_quiet = cell.people_sent[-1]
        cell.wait_for(lambda c: any(d.values.get("cause") == "human_data_stale" for d in c.diags), 5.0,
                      "no stale-data stop")
        time.sleep(0.1)
    finally:
        out = _stop(proc)
    assert proc.returncode == 0, out
    after = [d for d in cell.diags if d.stamp_ns > t_quiet + (MAX_AGE + PERIOD) * 1e9]
    assert after and all(d.state not in MOVING for d in after), [(d.stamp_ns - t_quiet, d.state) for d in after[:3]]
    stale = next(d for d in cell.diags if d.values.get("cause") == "human_data_stale")
    assert stale.level == 2 and "old" in stale.values["detail"], stale.values
    from mcap_ros2.reader import read_ros2_messages

    topics = {}
    for m in read_ros2_messages(str(tmp_path / "run.mcap")):
        topics[m.channel.topic] = topics.get(m.channel.topic, 0) + 1
    assert set(topics) >= {"/joint_states", "/people", "/safestop/command", "/safestop/speed_scaling", "/diagnostics",
                           "/safestop/markers"}, topics
    assert topics["/safestop/command"] == json.loads((tmp_path / "summary.json").read_text())["cycles"]


def _bad_markers(kind: str):
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    def make(now_ns):
        m = Marker(type=Marker.LINE_LIST, ns="person_1", id=0)
        stamp = now_ns + (int(1e9) if kind == "future" else 0)
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        m.points = [Point(x=3.0, y=0.0, z=0.9), Point(x=3.0, y=0.0, z=1.4)]
        m.scale.x = 0.4
        if kind == "nan":
            m.points[1].z = float("nan")
        elif kind == "three_points":
            m.points.append(Point(x=3.0, y=0.0, z=1.6))
        return MarkerArray(markers=[m])
    return make


@pytest.mark.parametrize(("kind", "cause", "names"), [
    ("nan", "human_data_not_finite", "people: markers[0] points[1]"),
    ("three_points", "human_data_malformed", "a capsule is a line of 2 points"),
    ("future", "human_data_from_future", ""),
    ("joint_names", "robot_state_malformed", "lacks the robot's joints"),
])
def test_a_bad_message_stops_the_robot_with_its_cause(cell, tmp_path, kind, cause, names):
    cell.person = lambda now_ns: _standing(3.0)
    proc = start_node(tmp_path, int(os.environ["ROS_DOMAIN_ID"]), PATH)
    try:
        _moving_for(cell, 0.1)
        if kind == "joint_names":
            cell.joints = ["shoulder"] + cell.joints[1:]
        else:
            cell.raw_people = _bad_markers(kind)
        hit = cell.wait_for(lambda c: next((d for d in c.diags if d.values.get("cause") == cause), None), 5.0,
                            f"no stop with cause {cause}")
        time.sleep(0.1)
    finally:
        out = _stop(proc)
    assert proc.returncode == 0, out  # the node did not crash
    assert hit.level == 2 and names in hit.values["detail"], hit.values
    after = [d for d in cell.diags if d.stamp_ns > hit.stamp_ns]
    assert all(d.state not in MOVING for d in after)


def test_sigint_brings_the_robot_to_rest_and_a_restart_starts_at_rest(cell, tmp_path):
    cell.person = lambda now_ns: _standing(3.0)
    proc = start_node(tmp_path, int(os.environ["ROS_DOMAIN_ID"]), PATH)
    try:
        _moving_for(cell, 0.1)
        cell.wait_for(lambda c: np.abs(c.commands[-1][2] - np.array(Q_START)).max() > 0.02, 20.0,
                      "the robot did not move 0.02 rad along the path")
        moving_speed = np.abs(cell.commands[-1][3]).max()
    finally:
        out = _stop(proc)  # SIGINT
    assert proc.returncode == 0, out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["at_rest"] and summary["causes"].get("stop_requested") == 1, summary
    q_end, qd_end = cell.commands[-1][2], cell.commands[-1][3]
    assert moving_speed > 1e-3 and np.abs(qd_end).max() < 1e-9  # it was moving; it is at rest
    assert np.abs(q_end - np.array(Q_START)).max() > 0.02
    assert cell.diags[-1].state == "stopped"

    # A restart away from the path's start commands nothing and says why.
    n_commands = len(cell.commands)
    proc = start_node(tmp_path, int(os.environ["ROS_DOMAIN_ID"]), PATH, CONFIG)
    try:
        cell.wait_for(lambda c: bool(c.diags) and "not at the path's start" in c.diags[-1].message, 30.0,
                      "no not-started diagnostics")
        time.sleep(0.5)
        assert len(cell.commands) == n_commands
        # Brought back to the start (by hand, say), it starts, at rest.
        with cell._lock:
            cell.q = np.array(Q_START)
            cell.commands.clear()
        cell.clear_diags()
        first = cell.wait_for(lambda c: c.commands[0] if c.commands else None, 30.0, "no command after the start")
        # (the cell takes the latest command: the first it sees may be a resume's first steps)
        assert np.abs(first[2] - np.array(Q_START)).max() < 1e-9 and np.abs(first[3]).max() < 1e-9
        state = cell.wait_for(lambda c: next((d.state for d in c.diags if d.state != "not_started"), None), 5.0,
                              "no state after the start")
        assert state in ("stopped", "resuming")  # at rest, or starting from rest on the resume law
    finally:
        out = _stop(proc)
    assert proc.returncode == 0, out
