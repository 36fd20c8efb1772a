"""Compiled all-pairs segment distances for the control cycle (optional, needs Numba).

The same algorithm and tolerances as :func:`~safestop.geometry.segment_distance.pairwise_segment_distance`
(Ericson's clamped solution), one scalar loop over the pairs: for the 4 x 6 pairs of a safety
check this costs about a microsecond instead of tens of microseconds of NumPy call overhead.
:func:`pairwise_distances` dispatches to the kernel when Numba is there and to the NumPy
implementation otherwise; the tests check that both agree.
"""

from __future__ import annotations

import numpy as np

from safestop.geometry.segment_distance import PARALLEL_TOLERANCE, pairwise_segment_distance
from safestop.numba_support import optional_njit

_kernel = None
njit = optional_njit()

_PAR2 = float(PARALLEL_TOLERANCE**2)
_FLOOR = float(np.finfo(np.float64).tiny) / PARALLEL_TOLERANCE**2

if njit is not None:

    @njit(cache=True)
    def _pairwise(A0, A1, B0, B1, out, par2, floor):
        for i in range(A0.shape[0]):
            d1x = A1[i, 0] - A0[i, 0]
            d1y = A1[i, 1] - A0[i, 1]
            d1z = A1[i, 2] - A0[i, 2]
            a = d1x * d1x + d1y * d1y + d1z * d1z + floor
            for j in range(B0.shape[0]):
                d2x = B1[j, 0] - B0[j, 0]
                d2y = B1[j, 1] - B0[j, 1]
                d2z = B1[j, 2] - B0[j, 2]
                wx = B0[j, 0] - A0[i, 0]
                wy = B0[j, 1] - A0[i, 1]
                wz = B0[j, 2] - A0[i, 2]
                e = d2x * d2x + d2y * d2y + d2z * d2z + floor
                r0 = (d1x * d2x + d1y * d2y + d1z * d2z) / e
                r1 = (wx * d2x + wy * d2y + wz * d2z) / e
                px = d1x - r0 * d2x
                py = d1y - r0 * d2y
                pz = d1z - r0 * d2z
                qx = wx - r1 * d2x
                qy = wy - r1 * d2y
                qz = wz - r1 * d2z
                dd = px * px + py * py + pz * pz
                s = 0.0
                if dd > a * par2:
                    s = (qx * px + qy * py + qz * pz) / dd
                    s = min(max(s, 0.0), 1.0)
                t = min(max(r0 * s - r1, 0.0), 1.0)
                ux = wx + t * d2x
                uy = wy + t * d2y
                uz = wz + t * d2z
                s = min(max((ux * d1x + uy * d1y + uz * d1z) / a, 0.0), 1.0)
                vx = s * d1x - ux
                vy = s * d1y - uy
                vz = s * d1z - uz
                out[i, j] = np.sqrt(vx * vx + vy * vy + vz * vz)

    def _kernel(A0, A1, B0, B1):  # noqa: F811
        out = np.empty((A0.shape[0], B0.shape[0]))
        _pairwise(A0, A1, B0, B1, out, _PAR2, _FLOOR)
        return out


def pairwise_distances(A0: np.ndarray, A1: np.ndarray, B0: np.ndarray, B1: np.ndarray) -> np.ndarray:
    """Axis-to-axis distances of all pairs, (n, m); no input checks (hot path)."""
    if _kernel is not None:
        return _kernel(A0, A1, B0, B1)
    return pairwise_segment_distance(A0, A1, B0, B1, check=False)[0]


KERNEL_AVAILABLE = _kernel is not None
