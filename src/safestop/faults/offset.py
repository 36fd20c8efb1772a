"""A tracking offset: the robot's measured joint positions are off its command.

Models a joint whose measured position no longer matches where the robot is commanded to be
(a slipping joint or gear, a wrong encoder offset after a calibration, an arm pushed off its
reference): from ``t_on``, the supervisor measures ``q + offset``. The controller and the
true clearances use the true q, so the arm itself moves as commanded, while the supervisor
computes its distances at the wrong configuration. Nothing in the paper's supervisor compares
the measured state with its command; the tracking monitor does.
"""

from __future__ import annotations

import numpy as np


class MeasurementOffset:
    """A ``SimulationOptions.measurement_filter``: ``q + offset`` from ``t_on`` on.

    Parameters
    ----------
    offset
        Offset per joint [rad], (nq,).
    t_on
        When it appears [s].

    Attributes
    ----------
    injected
        Cycles with an offset measurement so far.
    """

    def __init__(self, offset: np.ndarray, t_on: float = 0.0) -> None:
        self.offset = np.asarray(offset, dtype=float)
        if self.offset.ndim != 1 or not np.all(np.isfinite(self.offset)):
            raise ValueError(f"MeasurementOffset.offset must be a finite vector, got {offset!r}")
        self.t_on = float(t_on)
        self.injected = 0

    def __call__(self, t: float, q: np.ndarray) -> np.ndarray:
        if t < self.t_on:
            return q
        self.injected += 1
        return q + self.offset
