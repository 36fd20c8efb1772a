"""Distance from points to a densely sampled curve (a polyline), for the path-deviation check.

The dense verifier of a stop (:mod:`safestop.stops.verify`) measures how far the stop leaves the
path: for every sampled state, the distance to the path resolved on n points, in joint space and
at the TCP. The measure is the one of a k-d tree query refined on the two chords beside the
nearest vertex, exact to O(h^2) in the grid.

:func:`distance_to_polyline_reference` is that measure with SciPy's ``cKDTree``; it builds a tree
for every call, which for one stop (about 170 queries against 1001 vertices) costs more than the
queries. :func:`distance_to_polyline` is the same measure compiled (Numba), without a tree: the
vertices are consecutive samples of a curve, no two more than ``L`` apart (the longest chord), so
by the triangle inequality the m vertices after one at distance d are at least d - m L away and
the scan jumps over those that cannot be nearer than the nearest so far. The nearest vertex is the
same (exact, not approximate, pruning); the sums of squares are taken in coordinate order, so the
distances agree with the reference to rounding (the tests check 1e-12).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from safestop.numba_support import optional_njit

__all__ = ["distance_to_polyline", "distance_to_polyline_reference"]


def _check(x: np.ndarray, poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x = np.ascontiguousarray(x, dtype=float)
    poly = np.ascontiguousarray(poly, dtype=float)
    if x.ndim != 2 or poly.ndim != 2 or x.shape[1] != poly.shape[1]:
        raise ValueError(f"x and poly must be (T, d) and (n, d) arrays, got shapes {x.shape} and {poly.shape}")
    if poly.shape[0] < 2:
        raise ValueError(f"poly needs at least 2 vertices, got {poly.shape[0]}")
    if not (np.isfinite(x).all() and np.isfinite(poly).all()):
        raise ValueError("x and poly must be finite")
    return x, poly


def distance_to_polyline_reference(x: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance from each row of ``x`` (T, d) to the polyline through ``poly`` (n, d), SciPy.

    The nearest vertex comes from a k-d tree, then the distance is refined by projecting onto the
    two chords beside it.
    """
    x, poly = _check(x, poly)
    best, idx = cKDTree(poly).query(x)
    for off in (-1, 0):
        i0 = np.clip(idx + off, 0, poly.shape[0] - 2)
        a, b = poly[i0], poly[i0 + 1]
        ab = b - a
        t = np.clip(((x - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(x - (a + t[:, None] * ab), axis=1))
    return best


_kernel = None
_njit = optional_njit()

if _njit is not None:

    @_njit(cache=True, nogil=True)
    def _kernel(x, poly, out):  # noqa: F811
        n, d = poly.shape
        longest = 0.0
        for j in range(n - 1):
            s = 0.0
            for c in range(d):
                e = poly[j + 1, c] - poly[j, c]
                s += e * e
            longest = max(longest, s)
        # A little longer than the longest chord, so that rounding never makes a skip unsafe.
        step = math.sqrt(longest) * (1.0 + 1e-9) + 1e-300
        guess = 0
        for i in range(x.shape[0]):
            best2 = 0.0
            for c in range(d):
                e = x[i, c] - poly[guess, c]
                best2 += e * e
            idx = guess
            best = math.sqrt(best2)
            j = 0
            while j < n:
                d2 = 0.0
                for c in range(d):
                    e = x[i, c] - poly[j, c]
                    d2 += e * e
                if d2 < best2 or (d2 == best2 and j < idx):
                    best2, idx = d2, j
                    best = math.sqrt(best2)
                # Vertex j + k is at least dist - k step away: with m = floor(gap / step), the
                # vertices j + 1 .. j + m - 1 are farther than the nearest so far (a margin
                # against rounding is in gap), so the scan goes on at j + m.
                gap = math.sqrt(d2) - best - 1e-9 * (best + step)
                j += int(gap / step) if gap > step else 1
            guess = idx
            # The two chords beside the nearest vertex.
            for off in (-1, 0):
                i0 = min(max(idx + off, 0), n - 2)
                num = 0.0
                den = 0.0
                for c in range(d):
                    ab = poly[i0 + 1, c] - poly[i0, c]
                    num += (x[i, c] - poly[i0, c]) * ab
                    den += ab * ab
                t = num / max(den, 1e-300)
                t = min(max(t, 0.0), 1.0)
                s = 0.0
                for c in range(d):
                    ab = poly[i0 + 1, c] - poly[i0, c]
                    e = x[i, c] - (poly[i0, c] + t * ab)
                    s += e * e
                best = min(best, math.sqrt(s))
            out[i] = best


def distance_to_polyline(x: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance from each row of ``x`` (T, d) to the polyline through ``poly`` (n, d).

    The measure of :func:`distance_to_polyline_reference` (nearest vertex, refined on the two
    chords beside it), compiled; the reference without Numba.
    """
    if _kernel is None:
        return distance_to_polyline_reference(x, poly)
    x, poly = _check(x, poly)
    out = np.empty(x.shape[0])
    _kernel(x, poly, out)
    return out
