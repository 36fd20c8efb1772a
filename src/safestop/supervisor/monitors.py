"""Monitors for the assumptions that faults break: tracking, rest, and the person's speed.

The supervisor's guarantee assumes that the robot follows its reference and that nobody moves
faster than v_h. These monitors watch both, every cycle:

- :class:`TrackingMonitor`: max_i |q_measured,i - q_command,i| above a threshold (the robot
  does not follow: weak drives, a blocked or pushed arm, a wrong measurement);
- :class:`RestMonitor`: max_i |qd_i| above a threshold while the robot should be at rest;
- :class:`HumanSpeedMonitor`: the speed of every end point of the person's SSLs, estimated
  from successive observations by a least-squares line over a short window, with outliers
  gated out (robust to tracking noise and to single jumps).

What the supervisor does with their findings is in :mod:`safestop.supervisor.supervisor`.
"""

from __future__ import annotations

import math

import numpy as np

from safestop.numba_support import njit_or_plain
from safestop.validation import check_finite_scalar


class TrackingMonitor:
    """|q_measured - q_command| beyond ``limit`` [rad] (the largest joint)."""

    def __init__(self, limit: float) -> None:
        self.limit = check_finite_scalar("tracking_limit", limit, lo=0.0, lo_open=True)

    def check(self, q_measured: np.ndarray, q_command: np.ndarray) -> str:
        """'' or the reason of a tracking fault."""
        e = np.abs(q_measured - q_command)
        worst = float(e.max())
        if worst <= self.limit:
            return ""
        j = int(e.argmax())
        return (f"fail-safe: tracking error {worst * 1e3:.1f} mrad on joint {j + 1} "
                f"(limit {self.limit * 1e3:.1f} mrad)")


class RestMonitor:
    """max_i |qd_i| beyond ``limit`` [rad/s] while the robot should be at rest."""

    def __init__(self, limit: float) -> None:
        self.limit = check_finite_scalar("rest_speed_limit", limit, lo=0.0, lo_open=True)

    def check(self, qd: np.ndarray) -> str:
        s = np.abs(qd)
        worst = float(s.max())
        if worst <= self.limit:
            return ""
        j = int(s.argmax())
        return (f"fail-safe: moving at rest, {worst:.3f} rad/s on joint {j + 1} "
                f"(limit {self.limit:.3f} rad/s)")


@njit_or_plain(cache=True)
def _step(buf_t, buf_p, n, head, t, p, gate, count_out, max_out, line):
    """Add one observation (time t, points p (m, 3)) to the window and refit its lines.

    ``line`` holds, per point and axis, the mean and slope of the window's least-squares line
    and, in ``line[0, 0, 2]``, its mean time (the fit of the previous cycle). A point farther
    than ``gate`` from where its line puts it at ``t`` is an outlier: the sample is not added
    and ``count_out`` (consecutive outliers) grows; after ``max_out`` of them in a row the
    track has moved (a re-acquisition) and the window restarts from this sample.

    Returns ``(n, head, count_out, speed, noise)``: the largest speed over the points [m/s]
    and the largest RMS residual of a coordinate about its line [m] (the tracking noise).
    """
    cap = buf_t.shape[0]
    m = p.shape[0]
    if n >= 3:
        tm = line[0, 0, 2]
        worst = 0.0
        for i in range(m):
            for c in range(3):
                dev = abs(p[i, c] - (line[i, c, 0] + line[i, c, 1] * (t - tm)))
                if dev > worst:
                    worst = dev
        if worst > gate:
            count_out += 1
            if count_out < max_out:
                return n, head, count_out, -1.0, -1.0
            n = 0  # the track moved: start again from here
    buf_t[head] = t
    for i in range(m):
        for c in range(3):
            buf_p[head, i, c] = p[i, c]
    head = (head + 1) % cap
    n = min(n + 1, cap)
    tm = 0.0
    for k in range(n):
        tm += buf_t[(head - 1 - k) % cap]
    tm /= n
    stt = 0.0
    for k in range(n):
        d = buf_t[(head - 1 - k) % cap] - tm
        stt += d * d
    best = 0.0
    noise = 0.0
    for i in range(m):
        v2 = 0.0
        for c in range(3):
            x0 = buf_p[(head - 1) % cap, i, c]  # residuals about a nearby value: no cancellation
            mean = 0.0
            stp = 0.0
            sxx = 0.0
            for k in range(n):
                idx = (head - 1 - k) % cap
                x = buf_p[idx, i, c] - x0
                mean += x
                stp += (buf_t[idx] - tm) * x
                sxx += x * x
            mean /= n
            s = stp / stt if stt > 0.0 else 0.0  # sum (t - tm) = 0: the mean drops out of stp
            line[i, c, 0] = mean + x0
            line[i, c, 1] = s
            v2 += s * s
            if n > 2:
                # Residual sum of squares of the fit: sum (x - mean)^2 - s^2 stt.
                rss = max(sxx - n * mean * mean - s * s * stt, 0.0)
                r = math.sqrt(rss / (n - 2))
                if r > noise:
                    noise = r
        if v2 > best:
            best = v2
    line[0, 0, 2] = tm
    return n, head, 0, math.sqrt(best), noise


class HumanSpeedMonitor:
    """The person's speed from successive observations of their SSL end points.

    Every new observation (a new stamp) adds the 2 m end points to a window of the last
    ``window`` seconds; the speed of each point is the slope of its least-squares line over
    the window, and the estimate is the largest over the points. Least squares over n samples
    averages white tracking noise of standard deviation sigma down to about
    sigma sqrt(12 / n) / window per axis. A point that lies more than ``gate`` from where the
    window's line puts it is an outlier and is left out (a single jump does not move the
    estimate); ``max_outliers`` outliers in a row mean the track itself has moved (a
    re-acquisition), and the window starts again. Until the window holds ``min_samples``
    samples (after a start, a loss or a re-acquisition) there is no estimate (NaN).

    Parameters
    ----------
    window
        Length of the window [s].
    period
        Expected sampling period [s] (sizes the buffer).
    gate
        Outlier distance [m].
    max_outliers
        Consecutive outliers that restart the window.
    min_samples
        Samples needed for an estimate.
    """

    def __init__(self, window: float = 0.1, period: float = 1e-3, gate: float = 0.15, max_outliers: int = 10,
                 min_samples: int | None = None) -> None:
        self.window = check_finite_scalar("human_speed_window", window, lo=0.0, lo_open=True)
        check_finite_scalar("period", period, lo=0.0, lo_open=True)
        self.gate = check_finite_scalar("gate", gate, lo=0.0, lo_open=True)
        self.max_outliers = int(max_outliers)
        self.capacity = max(int(round(window / period)), 3)
        self.min_samples = int(min_samples) if min_samples is not None else max(self.capacity // 2, 3)
        self._buf_t = np.zeros(self.capacity)
        self._buf_p: np.ndarray | None = None
        self._n = 0
        self._head = 0
        self._outliers = 0
        self._last_stamp = -math.inf
        self._line: np.ndarray | None = None
        self._speed = math.nan
        self._noise = math.nan
        self.outliers = 0
        self.restarts = 0

    def reset(self) -> None:
        """Forget the window (after lost or bad data: the next samples start a new one)."""
        self._n = 0
        self._outliers = 0

    def update(self, a: np.ndarray, b: np.ndarray, stamp: float) -> float:
        """Add an observation (axes a, b (m, 3), its stamp); returns the estimate [m/s] or NaN."""
        if stamp > self._last_stamp:
            p = np.concatenate((a, b))
            if self._buf_p is None or self._buf_p.shape[1] != p.shape[0]:
                self._buf_p = np.zeros((self.capacity, p.shape[0], 3))
                self._line = np.zeros((p.shape[0], 3, 3))
                self._n = 0
            n0 = self._n
            self._n, self._head, out, speed, noise = _step(self._buf_t, self._buf_p, self._n, self._head,
                                                           float(stamp), p, self.gate, self._outliers,
                                                           self.max_outliers, self._line)
            if out > 0:
                self.outliers += 1
            elif n0 >= 3 and self._n == 1:
                self.restarts += 1
            if speed >= 0.0:
                self._speed = speed
                self._noise = noise
            self._outliers = out
            self._last_stamp = float(stamp)
        return self.estimate()

    def noise(self) -> float:
        """The tracking noise: largest RMS residual of a coordinate about its line [m] (NaN
        until ``min_samples`` samples)."""
        if self._n < self.min_samples:
            return math.nan
        return self._noise

    def estimate(self) -> float:
        """The current speed estimate [m/s] (NaN until ``min_samples`` samples)."""
        if self._n < self.min_samples:
            return math.nan
        return self._speed
