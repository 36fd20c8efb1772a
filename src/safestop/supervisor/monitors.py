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

from safestop.numba_support import formula, njit_or_plain, plain
from safestop.supervisor.causes import NO_REASON, StopCause, StopReason
from safestop.validation import check_finite_scalar


class TrackingMonitor:
    """|q_measured - q_command| beyond ``limit`` [rad] (the largest joint)."""

    def __init__(self, limit: float) -> None:
        self.limit = check_finite_scalar("tracking_limit", limit, lo=0.0, lo_open=True)

    def check(self, q_measured: np.ndarray, q_command: np.ndarray) -> StopReason:
        """No reason (false), or the reason of a tracking fault."""
        worst, j = max_abs_diff(q_measured, q_command)
        if worst <= self.limit:
            return NO_REASON
        return StopReason(StopCause.TRACKING_FAULT, f"{worst * 1e3:.1f} mrad on joint {j + 1} "
                                                    f"(limit {self.limit * 1e3:.1f} mrad)")


class RestMonitor:
    """max_i |qd_i| beyond ``limit`` [rad/s] while the robot should be at rest."""

    def __init__(self, limit: float) -> None:
        self.limit = check_finite_scalar("rest_speed_limit", limit, lo=0.0, lo_open=True)
        self._zero = np.zeros(0)

    def check(self, qd: np.ndarray) -> StopReason:
        """No reason (false), or the reason of a rest fault."""
        if self._zero.shape != qd.shape:
            self._zero = np.zeros_like(qd)
        worst, j = max_abs_diff(qd, self._zero)
        if worst <= self.limit:
            return NO_REASON
        return StopReason(StopCause.REST_FAULT, f"{worst:.3f} rad/s on joint {j + 1} "
                                                f"(limit {self.limit:.3f} rad/s)")


@njit_or_plain(cache=True, _nrt=False)
def max_abs_diff(x, y):
    """max_i |x_i - y_i| (NaN if any difference is NaN) and its index."""
    worst = 0.0
    j = 0
    for i in range(x.shape[0]):
        d = abs(x[i] - y[i])
        if not d <= worst:  # also takes a NaN, which then stays
            if d != d:
                return d, i
            worst = d
            j = i
    return worst, j


@njit_or_plain(cache=True, _nrt=False)
def _add(sums, buf_t, buf_p, idx, sign, t_ref, xref):
    """Add (sign 1) or remove (sign -1) sample ``idx`` to the running sums of the window."""
    tt = buf_t[idx] - t_ref
    sums[0, 0, 0] += sign * tt
    sums[0, 0, 1] += sign * tt * tt
    m = buf_p.shape[1]
    for i in range(m):
        for c in range(3):
            x = buf_p[idx, i, c] - xref[i, c]
            sums[1 + i, c, 0] += sign * x
            sums[1 + i, c, 1] += sign * tt * x
            sums[1 + i, c, 2] += sign * x * x


@njit_or_plain(cache=True, _nrt=False)
def _rebase(sums, buf_t, buf_p, st, xref):
    """Recompute the sums from the buffer, relative to its oldest time and newest points."""
    cap = buf_t.shape[0]
    n = int(st[0])
    head = int(st[1])
    newest = (head - 1) % cap
    oldest = (head - n) % cap
    st[2] = buf_t[oldest]
    for i in range(buf_p.shape[1]):
        for c in range(3):
            xref[i, c] = buf_p[newest, i, c]
    sums[:] = 0.0
    for k in range(n):
        _add(sums, buf_t, buf_p, (oldest + k) % cap, 1.0, st[2], xref)
    st[4] = 0.0


@njit_or_plain(cache=True, _nrt=False)
def _step(buf_t, buf_p, sums, xref, st, t, a, b, gate, max_out, window):
    """Add one observation (time t, axes a, b (m, 3)) to the window; refit its lines.

    Samples ``window`` seconds older than ``t`` or more leave the window first: the window is
    the last ``window`` seconds of the data's stamps, whatever the tracker's rate (after a
    loss longer than the window, it starts again from this sample).

    The window keeps running sums of t, t^2, x, t x and x^2 per point and axis, relative to
    a reference time and position that are reset every ``cap`` samples (so the sums never
    lose precision), which makes a cycle O(points) instead of O(points x samples). ``st``
    holds (n, head, t_ref, consecutive outliers, samples since the last rebase).

    A point farther than ``gate`` from where its line puts it at ``t`` is an outlier: the
    sample is not added; after ``max_out`` of them in a row the track has moved (a
    re-acquisition) and the window restarts from this sample.

    Returns ``(speed, noise, event)``: the largest speed over the points [m/s], the largest
    RMS residual of a coordinate about its line [m] (both -1 for an outlier) and the event
    (0 sample added, 1 outlier, 2 window restarted).
    """
    cap = buf_t.shape[0]
    m2 = a.shape[0]
    m = 2 * m2
    n = int(st[0])
    head = int(st[1])
    event = 0
    # The tolerance keeps a sample exactly one window old out, despite rounding of the stamps.
    while n > 0 and t - buf_t[(head - n) % cap] >= window - 1e-9:
        _add(sums, buf_t, buf_p, (head - n) % cap, -1.0, st[2], xref)
        n -= 1
    if n >= 3:
        t_ref = st[2]
        s_t = sums[0, 0, 0]
        tm = s_t / n
        stt = sums[0, 0, 1] - s_t * tm
        worst = 0.0
        for i in range(m):
            for c in range(3):
                mean = sums[1 + i, c, 0] / n
                slope = (sums[1 + i, c, 1] - s_t * mean) / stt if stt > 0.0 else 0.0
                x = (a[i, c] if i < m2 else b[i - m2, c]) - xref[i, c]
                dev = abs(x - (mean + slope * (t - t_ref - tm)))
                if dev > worst:
                    worst = dev
        if worst > gate:
            st[3] += 1.0
            if st[3] < max_out:
                return -1.0, -1.0, 1
            n = 0  # the track moved: start again from here
            event = 2
    st[3] = 0.0
    if n == 0:
        head = 0
        st[2] = t
        for i in range(m):
            for c in range(3):
                xref[i, c] = a[i, c] if i < m2 else b[i - m2, c]
        sums[:] = 0.0
        st[4] = 0.0
    elif n == cap:
        _add(sums, buf_t, buf_p, head, -1.0, st[2], xref)  # the oldest sample leaves
        n -= 1
    buf_t[head] = t
    for i in range(m):
        for c in range(3):
            buf_p[head, i, c] = a[i, c] if i < m2 else b[i - m2, c]
    _add(sums, buf_t, buf_p, head, 1.0, st[2], xref)
    head = (head + 1) % cap
    n += 1
    st[0] = n
    st[1] = head
    st[4] += 1.0
    if st[4] >= cap:
        _rebase(sums, buf_t, buf_p, st, xref)
    s_t = sums[0, 0, 0]
    tm = s_t / n
    stt = sums[0, 0, 1] - s_t * tm
    best = 0.0
    noise = 0.0
    for i in range(m):
        v2 = 0.0
        for c in range(3):
            sx = sums[1 + i, c, 0]
            mean = sx / n
            slope = (sums[1 + i, c, 1] - s_t * mean) / stt if stt > 0.0 else 0.0
            v2 += slope * slope
            if n > 2:
                # Residual sum of squares of the fit: sum (x - mean)^2 - slope^2 stt.
                rss = max(sums[1 + i, c, 2] - sx * mean - slope * slope * stt, 0.0)
                r = math.sqrt(rss / (n - 2))
                if r > noise:
                    noise = r
        if v2 > best:
            best = v2
    return math.sqrt(best), noise, event


@formula
def window_filled(buf_t, st, min_samples, min_span):
    """Whether a window (times ``buf_t``, state ``st`` of :func:`_step`) holds ``min_samples``
    samples spanning at least ``min_span`` seconds: what an estimate needs."""
    n = int(st[0])
    if n < min_samples:
        return False
    cap = buf_t.shape[0]
    head = int(st[1])
    span = buf_t[(head - 1) % cap] - buf_t[(head - n) % cap]
    return span >= min_span - 1e-9


_window_filled = plain(window_filled)


class HumanSpeedMonitor:
    """The person's speed from successive observations of their SSL end points.

    Every new observation (a new stamp) adds the 2 m end points to a window of the last
    ``window`` seconds; the speed of each point is the slope of its least-squares line over
    the window, and the estimate is the largest over the points. Least squares over n samples
    averages white tracking noise of standard deviation sigma down to about
    sigma sqrt(12 / n) / window per axis. A point that lies more than ``gate`` from where the
    window's line puts it is an outlier and is left out (a single jump does not move the
    estimate); ``max_outliers`` outliers in a row mean the track itself has moved (a
    re-acquisition), and the window starts again. The window is measured in seconds of the
    data's stamps, so a tracker at 30 Hz and one at 1 kHz see the same ``window``. Until the
    window holds ``min_samples`` samples spanning at least ``min_span`` seconds (after a
    start, a loss or a re-acquisition) there is no estimate (NaN). The RMS residual of the
    points about their lines is the measured tracking noise (:meth:`noise`).

    Parameters
    ----------
    window
        Length of the window [s].
    period
        The control period [s]: at most one new sample per call, so it sizes the buffer.
    gate
        Outlier distance [m].
    max_outliers
        Consecutive outliers that restart the window.
    min_samples
        Samples needed for an estimate (at least 3: a line and its residual).
    min_span
        Time the samples must span for an estimate [s] (default: half the window).
    """

    def __init__(self, window: float = 0.1, period: float = 1e-3, gate: float = 0.15, max_outliers: int = 10,
                 min_samples: int = 3, min_span: float | None = None) -> None:
        self.window = check_finite_scalar("human_speed_window", window, lo=0.0, lo_open=True)
        check_finite_scalar("period", period, lo=0.0, lo_open=True)
        self.gate = check_finite_scalar("gate", gate, lo=0.0, lo_open=True)
        self.max_outliers = int(max_outliers)
        # One sample per call at most, and samples one window old leave: window / period + 1.
        self.capacity = max(int(math.ceil(window / period - 1e-9)) + 1, 3)
        self.min_samples = max(int(min_samples), 3)
        self.min_span = (check_finite_scalar("min_span", min_span, lo=0.0) if min_span is not None
                         else window / 2)
        self._buf_t = np.zeros(self.capacity)
        self._buf_p: np.ndarray | None = None
        self._st = np.zeros(5)
        self._last_stamp = -math.inf
        self._speed = math.nan
        self._noise = math.nan
        self.outliers = 0
        self.restarts = 0

    def reset(self) -> None:
        """Forget the window (after lost or bad data: the next samples start a new one)."""
        self._st[0] = 0.0
        self._st[3] = 0.0

    def size_for(self, m: int) -> None:
        """Give the window the arrays of ``m`` SSLs (2 m points), emptied, unless it has them.

        :meth:`update` does this before a sample; the compiled cycle asks for it before its
        first call, which then takes the first sample itself. An empty window of any size has
        no estimate, so sizing it changes nothing that :meth:`estimate` or :meth:`noise` says."""
        p = 2 * m
        if self._buf_p is None or self._buf_p.shape[1] != p:
            self._buf_p = np.zeros((self.capacity, p, 3))
            self._sums = np.zeros((p + 1, 3, 3))
            self._xref = np.zeros((p, 3))
            self._st[0] = 0.0

    def update(self, a: np.ndarray, b: np.ndarray, stamp: float) -> float:
        """Add an observation (axes a, b (m, 3), its stamp); returns the estimate [m/s] or NaN."""
        if stamp > self._last_stamp:
            self.size_for(a.shape[0])
            speed, noise, event = _step(self._buf_t, self._buf_p, self._sums, self._xref, self._st, float(stamp),
                                        a, b, self.gate, float(self.max_outliers), self.window)
            if event == 1:
                self.outliers += 1
            elif event == 2:
                self.restarts += 1
            if speed >= 0.0:
                self._speed = speed
                self._noise = noise
            self._last_stamp = float(stamp)
        return self.estimate()

    @property
    def samples(self) -> int:
        """How many samples the window holds."""
        return int(self._st[0])

    def _filled(self) -> bool:
        """Whether the window holds enough samples, over enough time, for an estimate."""
        return _window_filled(self._buf_t, self._st, self.min_samples, self.min_span)

    def noise(self) -> float:
        """The tracking noise: largest RMS residual of a coordinate about its line [m] (NaN
        until the window is filled, see :meth:`estimate`)."""
        return self._noise if self._filled() else math.nan

    def estimate(self) -> float:
        """The current speed estimate [m/s] (NaN until the window holds ``min_samples``
        samples over ``min_span`` seconds)."""
        return self._speed if self._filled() else math.nan
