"""Drives that deliver less torque than the supervisor plans with.

:class:`DriveLimit` is a ``SimulationOptions.drive_limit``: from ``t_on`` on, the
controller's torque saturates at ``scale x tau_max`` (e.g. an overheated or derated drive),
while the stops are still planned for the nominal tau_max unless the supervisor is told
(a constraint set built with the same ``tau_scale``).
"""

from __future__ import annotations

import numpy as np


class DriveLimit:
    """The torque the drives can deliver at time t: ``tau_max`` before ``t_on``, ``scale tau_max`` after.

    Parameters
    ----------
    tau_max
        Nominal limits [N m], (nq,).
    scale
        Fraction still available after ``t_on``, in (0, 1].
    t_on
        When the drives lose torque [s].
    """

    def __init__(self, tau_max: np.ndarray, scale: float, t_on: float = 0.0) -> None:
        if not 0.0 < scale <= 1.0:
            raise ValueError(f"DriveLimit.scale must lie in (0, 1], got {scale!r}")
        self.nominal = np.asarray(tau_max, dtype=float).copy()
        self.reduced = self.nominal * float(scale)
        self.scale = float(scale)
        self.t_on = float(t_on)

    def __call__(self, t: float) -> np.ndarray:
        return self.reduced if t >= self.t_on else self.nominal
