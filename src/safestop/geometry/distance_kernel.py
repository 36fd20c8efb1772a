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
_closest_kernel = None
njit = optional_njit()

_PAR2 = float(PARALLEL_TOLERANCE**2)
_FLOOR = float(np.finfo(np.float64).tiny) / PARALLEL_TOLERANCE**2

if njit is not None:

    @njit(cache=True, inline="always")
    def _segment_distance(a0x, a0y, a0z, a1x, a1y, a1z, b0x, b0y, b0z, b1x, b1y, b1z, par2, floor):
        d1x = a1x - a0x
        d1y = a1y - a0y
        d1z = a1z - a0z
        a = d1x * d1x + d1y * d1y + d1z * d1z + floor
        d2x = b1x - b0x
        d2y = b1y - b0y
        d2z = b1z - b0z
        wx = b0x - a0x
        wy = b0y - a0y
        wz = b0z - a0z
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
        return np.sqrt(vx * vx + vy * vy + vz * vz)

    @njit(cache=True)
    def _pairwise(A0, A1, B0, B1, out, par2, floor):
        for i in range(A0.shape[0]):
            for j in range(B0.shape[0]):
                out[i, j] = _segment_distance(A0[i, 0], A0[i, 1], A0[i, 2], A1[i, 0], A1[i, 1], A1[i, 2],
                                              B0[j, 0], B0[j, 1], B0[j, 2], B1[j, 0], B1[j, 1], B1[j, 2],
                                              par2, floor)

    @njit(cache=True, _nrt=False)
    def _closest(P, idx, B0, B1, off_a, off_b, par2, floor):
        best = np.inf
        bk = 0
        bj = 0
        bd = np.nan
        for k in range(idx.shape[0]):
            ia = idx[k, 0]
            ib = idx[k, 1]
            for j in range(B0.shape[0]):
                d = _segment_distance(P[ia, 0], P[ia, 1], P[ia, 2], P[ib, 0], P[ib, 1], P[ib, 2],
                                      B0[j, 0], B0[j, 1], B0[j, 2], B1[j, 0], B1[j, 1], B1[j, 2], par2, floor)
                m = d - (off_a[k] + off_b[j])
                if m < best:
                    best, bk, bj, bd = m, k, j, d
        return best, bk, bj, bd

    def _closest_kernel(points, idx, B0, B1, off_a, off_b):
        return _closest(points, idx, B0, B1, off_a, off_b, _PAR2, _FLOOR)

    def _kernel(A0, A1, B0, B1):  # noqa: F811
        out = np.empty((A0.shape[0], B0.shape[0]))
        _pairwise(A0, A1, B0, B1, out, _PAR2, _FLOOR)
        return out


def pairwise_distances(A0: np.ndarray, A1: np.ndarray, B0: np.ndarray, B1: np.ndarray) -> np.ndarray:
    """Axis-to-axis distances of all pairs, (n, m); no input checks (hot path)."""
    if _kernel is not None:
        return _kernel(A0, A1, B0, B1)
    return pairwise_segment_distance(A0, A1, B0, B1, check=False)[0]


def closest_pair(points: np.ndarray, ssl_index: np.ndarray, B0: np.ndarray, B1: np.ndarray,
                 offset_a: np.ndarray, offset_b: np.ndarray) -> tuple[float, int, int, float]:
    """The pair of segments with the smallest distance less offsets; no input checks (hot path).

    The segments A_k run from ``points[ssl_index[k, 0]]`` to ``points[ssl_index[k, 1]]`` (the
    robot's SSL axes from its point frames); B_j from ``B0[j]`` to ``B1[j]``. Returns
    (min over k, j of d_kj - offset_a[k] - offset_b[j], k, j, d_kj): with the radii as offsets
    the margin is the clearance of the capsule surfaces; with r_SZ and r_h + S_h it is the
    margin of the SSM test. The first pair wins ties, as ``np.argmin`` does.
    """
    if _closest_kernel is not None:
        m, k, j, d = _closest_kernel(points, ssl_index, B0, B1, offset_a, offset_b)
        return float(m), int(k), int(j), float(d)
    d = pairwise_distances(points[ssl_index[:, 0]], points[ssl_index[:, 1]], B0, B1)
    margin = d - offset_a[:, None] - offset_b[None, :]
    k, j = divmod(int(np.argmin(margin)), margin.shape[1])
    return float(margin[k, j]), k, j, float(d[k, j])


KERNEL_AVAILABLE = _kernel is not None
