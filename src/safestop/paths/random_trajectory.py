"""Random nominal trajectories of the study (DEFAULTS.md, "Nominal robot trajectories").

Start at the ready pose and visit K random joint-space points drawn uniformly inside the
joint position limits, joined by rest-to-rest quintics of t_n / K seconds (gamma(t) = t / t_n).
Which drawn sets are kept is the *sampler* (the paper only says "five random points in the
joint space", docs/fidelity.md):

``datasheet`` (the default, DEFAULTS.md)
    a set is redrawn while its nominal trajectory breaks a joint velocity or torque limit of
    the Panda's datasheet, or brings any robot SSL end point below the bench plane;
``torque``
    only the limits the paper itself names: the torque limits of constraint (6), and the bench
    the robot stands on (Fig. 1b); no velocity test;
``literal``
    the literal text: the first set drawn uniformly within the joint position limits, no test
    at all (a rest-to-rest quintic between points inside the position limits stays inside them).

All three examine the same seeded stream of candidate sets in the same order, so a literal
trajectory is the first candidate of the other two. Seeded: the same seed always gives the
same trajectory and the same count of rejected sets, by reason.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from safestop.paths.quintic_path import QuinticPath
from safestop.robot.dynamics import rnea_many
from safestop.robot.kinematics import frame_points
from safestop.robot.model import RobotModel
from safestop.validation import check_finite_scalar

#: max |s'(u)| of the quintic smoothstep, at u = 1/2.
_PEAK_SPEED = 1.875

#: The samplers, each with the tests a candidate set must pass (docs/fidelity.md).
SAMPLERS: dict[str, tuple[str, ...]] = {
    "datasheet": ("velocity", "bench", "torque"),
    "torque": ("bench", "torque"),
    "literal": (),
}


@dataclass(frozen=True)
class TrajectorySample:
    """A drawn nominal trajectory and what it took to find it."""

    path: QuinticPath
    duration: float
    seed: int
    rejected: int
    rejected_by: dict[str, int]


class RandomTrajectoryGenerator:
    """Draws seeded random nominal trajectories (within the robot's limits, as the sampler asks).

    Parameters
    ----------
    robot
        The robot model (limits, dynamics, SSL end points).
    start
        Start configuration (the ready pose).
    n_points
        Number of random points to visit (K).
    duration
        t_n, the nominal duration of the whole trajectory [s].
    bench_clearance
        SSL end points must stay at least this high above the robot base plane [m].
    check_samples_per_segment
        Samples per segment at which torques and heights are checked.
    max_draws
        Give up after this many rejected sets (raises ``RuntimeError``).
    sampler
        Which candidate sets are kept: ``"datasheet"``, ``"torque"`` or ``"literal"``
        (:data:`SAMPLERS`).
    """

    def __init__(self, robot: RobotModel, start: np.ndarray, *, n_points: int = 5,
                 duration: float = 10.0, bench_clearance: float = 0.05,
                 check_samples_per_segment: int = 101, max_draws: int = 2_000_000,
                 sampler: str = "datasheet") -> None:
        if sampler not in SAMPLERS:
            raise ValueError(f"sampler must be one of {', '.join(map(repr, SAMPLERS))}, got {sampler!r}")
        self.sampler = sampler
        self._tests = SAMPLERS[sampler]
        self.robot = robot
        self.start = robot.check_configuration("start", start, within_limits=True)
        if int(n_points) != n_points or n_points < 1:
            raise ValueError(f"n_points must be a positive integer, got {n_points!r}")
        self.n_points = int(n_points)
        self.duration = check_finite_scalar("duration", duration, lo=0.0, lo_open=True)
        self.bench_clearance = check_finite_scalar("bench_clearance", bench_clearance)
        self.samples = int(check_samples_per_segment)
        self.max_draws = int(max_draws)
        self._data = robot.create_data()
        # The bench is the surface the base is mounted on. Points whose height no joint can
        # change (fixed to the base, or on the vertical axis of joint 1, as a UR5's SSL 1 starts
        # at the base) sit on or above it by construction: only the others are tested.
        self._moving = self._height_varies(robot)
        self._base_z = robot.bench_height()
        self.batch = 4096

    def _height_varies(self, robot: RobotModel) -> np.ndarray:
        """Which point frames change height with the joints (over a fixed set of poses)."""
        rng = np.random.default_rng(0)  # a fixed probe, independent of the study's seeds
        lo, hi = robot.limits.q_min, robot.limits.q_max
        z = np.array([frame_points(robot, self._data, rng.uniform(lo, hi))[:, 2] for _ in range(16)])
        return np.ptp(z, axis=0) > 1e-9

    def _velocity_ok(self, pts: np.ndarray) -> np.ndarray:
        """Which of a batch of point sets (B, K, n) keep every peak joint speed in its limit."""
        seg_time = self.duration / self.n_points
        wp = np.concatenate([np.broadcast_to(self.start, (pts.shape[0], 1, pts.shape[2])), pts], axis=1)
        peak = np.abs(np.diff(wp, axis=1)) * _PEAK_SPEED / seg_time
        return np.all(peak <= self.robot.limits.qd_max, axis=(1, 2))

    def _dynamics_ok(self, path: QuinticPath) -> tuple[bool, str]:
        m = path.n_segments * (self.samples - 1) + 1
        gamma = np.linspace(0.0, 1.0, m)
        rate = 1.0 / self.duration
        q = path.q(gamma)
        z_min = self._base_z + self.bench_clearance
        if "bench" in self._tests:
            for k in range(m):
                pts = frame_points(self.robot, self._data, q[k])
                if np.min(pts[self._moving, 2]) < z_min:
                    return False, "bench"
        if "torque" not in self._tests:
            return True, ""
        qd = path.dq(gamma) * rate
        qdd = path.ddq(gamma) * rate**2
        tau = rnea_many(self.robot, self._data, q, qd, qdd)
        if np.any(np.abs(tau) > self.robot.limits.tau_max):
            return False, "torque"
        return True, ""

    def sample(self, seed: int) -> TrajectorySample:
        """The trajectory of simulation ``seed``."""
        if int(seed) != seed or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        rng = np.random.default_rng(int(seed))
        lim = self.robot.limits
        counts = {"velocity": 0, "bench": 0, "torque": 0}
        check_velocity = "velocity" in self._tests
        drawn = 0
        while drawn < self.max_draws:
            # Draw in batches (the velocity test is vectorised); the sets are examined in
            # the order drawn, so the result depends on the seed only.
            batch = rng.uniform(lim.q_min, lim.q_max, size=(self.batch, self.n_points, self.robot.nq))
            ok_v = self._velocity_ok(batch) if check_velocity else np.ones(self.batch, dtype=bool)
            for b in range(self.batch):
                drawn += 1
                if not ok_v[b]:
                    counts["velocity"] += 1
                    continue
                path = QuinticPath(np.vstack([self.start, batch[b]]))
                ok, why = self._dynamics_ok(path)
                if not ok:
                    counts[why] += 1
                    continue
                return TrajectorySample(path, self.duration, int(seed), sum(counts.values()), counts)
        raise RuntimeError(
            f"no admissible trajectory for seed {seed} after {self.max_draws} draws ({counts})"
        )
