"""Closest points between 3-D line segments, vectorised with NumPy.

The segments are ``P(s) = p0 + s (p1 - p0)`` and ``Q(t) = q0 + t (q1 - q0)`` with
``s, t`` in ``[0, 1]``. The minimiser is found with the clamped scheme of Ericson,
*Real-Time Collision Detection*, section 5.1.9: take the closest point of the
infinite lines, clamp ``s``, optimise ``t`` for that ``s`` and clamp it, then
optimise ``s`` for that ``t`` and clamp it. Compared with the textbook version,
three changes make it robust in floating point:

* The line parameter is computed from vectors orthogonalised against ``Q``'s
  direction (``s = (w_perp . d1_perp) / |d1_perp|^2``) instead of from
  ``a e - b^2``, whose cancellation loses all digits for nearly parallel
  segments. The error in the resulting distance is then a few ulps of the
  coordinates' scale even at angles of ``1e-9`` and below.
* Segments whose directions have ``sin(angle) < PARALLEL_TOLERANCE`` are treated
  as parallel (a relative test, so it does not depend on units); any ``s`` is then
  optimal and ``s = 0`` is used, as in Ericson.
* Zero-length segments need no special branch: their numerators vanish with
  them, so the squared lengths are only floored by a tiny positive number
  (segments shorter than ~1e-138 act as points) to avoid ``0 / 0``. No input
  with finite coordinates of magnitude up to `MAX_COORDINATE` produces NaN.

The final ``s`` is recomputed by projecting ``Q(t)`` onto ``P``, and the distance
is measured as ``|P(s) - Q(t)|`` from the points themselves rather than from the
quadratic form, which would lose half the digits near contact.

Against an exact rational oracle the absolute error stays within a few ulps of
the largest coordinate magnitude (about ``6e-16`` relative in the test suite),
for any scale from ``1e-130`` to `MAX_COORDINATE`; below that, squared lengths
underflow and the absolute error is bounded by ~``1e-150`` instead.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "MAX_COORDINATE",
    "PARALLEL_TOLERANCE",
    "closest_points",
    "pairwise_segment_distance",
    "segment_distance",
    "validate_points",
]

FloatArray = NDArray[np.float64]

#: Largest supported coordinate magnitude; squared lengths of larger values overflow.
MAX_COORDINATE = 1e150

#: Segments with ``sin(angle between them) <`` this are treated as parallel.
PARALLEL_TOLERANCE = 4.0 * float(np.finfo(np.float64).eps)

# 0-d arrays instead of Python floats: ufuncs skip the scalar conversion (~0.1 us each).
_PAR2 = np.asarray(PARALLEL_TOLERANCE**2)
# Floor for squared lengths, chosen so that _FLOOR * _PAR2 is still a normal number,
# which keeps every divisor below strictly positive.
_FLOOR = np.asarray(float(np.finfo(np.float64).tiny) / PARALLEL_TOLERANCE**2)
_ZERO = np.zeros(())
_ONE = np.ones(())

if hasattr(np, "vecdot"):  # NumPy >= 2.0: a single fast gufunc call
    _vecdot = np.vecdot
else:  # pragma: no cover - exercised only on NumPy 1.x

    def _vecdot(x: FloatArray, y: FloatArray) -> FloatArray:
        return np.einsum("...i,...i->...", x, y)


def validate_points(name: str, array: ArrayLike, *, ndim: int | None = None) -> FloatArray:
    """Convert ``array`` to a float64 array of 3-D points and check it.

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    array : array_like
        Points with shape ``(..., 3)``.
    ndim : int, optional
        If given, the exact number of dimensions required (e.g. 2 for ``(n, 3)``).

    Returns
    -------
    numpy.ndarray
        ``array`` as float64 (no copy if it already is one).

    Raises
    ------
    ValueError
        If the array is not numeric, the last axis is not of length 3, the number
        of dimensions differs from ``ndim``, a value is NaN or infinite, or a
        magnitude exceeds `MAX_COORDINATE`. The message names ``name``.
    """
    try:
        arr = np.asarray(array, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{name} must be a numeric array of 3-D points, got {type(array).__name__}"
        ) from exc
    if ndim is None:
        if arr.ndim == 0 or arr.shape[-1] != 3:
            raise ValueError(f"{name} must have shape (..., 3), got shape {arr.shape}")
    elif arr.ndim != ndim or arr.shape[-1] != 3:
        expected = "(3,)" if ndim == 1 else "(" + "n, " * (ndim - 1) + "3)"
        raise ValueError(f"{name} must have shape {expected}, got shape {arr.shape}")
    # One reduction checks finiteness and range: NaN compares false.
    if arr.size and not np.abs(arr).max() <= MAX_COORDINATE:
        bad = ~np.isfinite(arr)
        if bad.any():
            index = tuple(int(i) for i in np.argwhere(bad)[0])
            raise ValueError(f"{name} contains NaN or infinite values (first at index {index})")
        raise ValueError(
            f"{name} has a coordinate of magnitude {np.abs(arr).max():.3g}; "
            f"at most {MAX_COORDINATE:.0e} is supported"
        )
    return arr


def _solve(
    d1: FloatArray,
    d2: FloatArray,
    p0: FloatArray,
    q0: FloatArray,
    shape: tuple[int, ...],
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Core solver on broadcastable inputs; ``shape`` is the broadcast leading shape.

    ``d1 = p1 - p0`` and ``d2 = q1 - q0``. Written for a minimal number of NumPy
    calls: on a few dozen pairs each costs ~0.5 us, far more than the arithmetic.
    """
    # Stack d1 and w = q0 - p0 so that both are orthogonalised against d2 in one go.
    x = np.empty((2, *shape, 3))
    x[0] = d1
    w = np.subtract(q0, p0, out=x[1])
    a = _vecdot(d1, d1) + _FLOOR
    e = _vecdot(d2, d2) + _FLOOR
    # ratios = (d1.d2 / |d2|^2, w.d2 / |d2|^2): coefficients of the projections onto d2.
    ratios = _vecdot(x, d2) / e
    perp = x - ratios[..., None] * d2  # (d1_perp, w_perp), both orthogonal to d2
    dots = _vecdot(perp, perp[0])  # (|d1_perp|^2, w_perp . d1_perp)
    # Closest point of the infinite lines; s = 0 if (nearly) parallel, as any s is optimal.
    skew = dots[0] > a * _PAR2
    s = np.divide(dots[1], dots[0], out=np.zeros(shape), where=skew).clip(_ZERO, _ONE)
    # Best t for that s, clamped; then best s for that t, clamped (Ericson 5.1.9).
    t = (ratios[0] * s - ratios[1]).clip(_ZERO, _ONE)
    u = w + t[..., None] * d2  # Q(t) - p0
    s = (_vecdot(u, x[0]) / a).clip(_ZERO, _ONE)
    v = s[..., None] * x[0] - u  # P(s) - Q(t)
    return np.sqrt(_vecdot(v, v)), s, t


def closest_points(
    p0: ArrayLike,
    p1: ArrayLike,
    q0: ArrayLike,
    q1: ArrayLike,
    *,
    check: bool = True,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Distance and closest-point parameters between segments ``p0-p1`` and ``q0-q1``.

    Parameters
    ----------
    p0, p1 : array_like, shape (..., 3)
        End points of the first segments, ``P(s) = p0 + s (p1 - p0)``.
    q0, q1 : array_like, shape (..., 3)
        End points of the second segments, ``Q(t) = q0 + t (q1 - q0)``.
        The leading axes of all four arguments broadcast against each other.
    check : bool, default True
        Validate shapes and values with `validate_points`. Pass False only for
        inputs already known to be finite arrays of the right shape.

    Returns
    -------
    dist : numpy.ndarray or numpy.float64
        ``min |P(s) - Q(t)|`` over ``s, t`` in ``[0, 1]``, with the broadcast
        leading shape (a NumPy scalar for single segments).
    s, t : numpy.ndarray or numpy.float64
        Parameters in ``[0, 1]`` of a pair of closest points, same shape. When
        the minimiser is not unique (parallel overlapping segments) one of the
        minimising pairs is returned; for a zero-length segment its parameter is 0.

    Raises
    ------
    ValueError
        If ``check`` is true and an argument has a wrong shape or non-finite
        values, or if the leading shapes do not broadcast.
    """
    if check:
        p0 = validate_points("p0", p0)
        p1 = validate_points("p1", p1)
        q0 = validate_points("q0", q0)
        q1 = validate_points("q1", q1)
    else:
        p0 = np.asarray(p0, dtype=np.float64)
        p1 = np.asarray(p1, dtype=np.float64)
        q0 = np.asarray(q0, dtype=np.float64)
        q1 = np.asarray(q1, dtype=np.float64)
    try:
        shape = np.broadcast_shapes(p0.shape[:-1], p1.shape[:-1], q0.shape[:-1], q1.shape[:-1])
    except ValueError:
        raise ValueError(
            "p0, p1, q0, q1 must broadcast against each other, got shapes "
            f"{p0.shape}, {p1.shape}, {q0.shape}, {q1.shape}"
        ) from None
    return _solve(p1 - p0, q1 - q0, p0, q0, shape)


def segment_distance(
    p0: ArrayLike,
    p1: ArrayLike,
    q0: ArrayLike,
    q1: ArrayLike,
    *,
    check: bool = True,
) -> FloatArray:
    """Minimum distance between segments ``p0-p1`` and ``q0-q1``.

    Same arguments and broadcasting as `closest_points`; returns only ``dist``.
    """
    return closest_points(p0, p1, q0, q1, check=check)[0]


def pairwise_segment_distance(
    A0: ArrayLike,
    A1: ArrayLike,
    B0: ArrayLike,
    B1: ArrayLike,
    *,
    check: bool = True,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Distances between every segment of one set and every segment of another.

    Parameters
    ----------
    A0, A1 : array_like, shape (n, 3)
        End points of the first set of segments.
    B0, B1 : array_like, shape (m, 3)
        End points of the second set of segments.
    check : bool, default True
        Validate the inputs. The per-cycle hot path should pass False; the
        inputs are then only converted to float64 arrays, and wrong shapes or
        non-finite values give undefined results (NaN, or a NumPy error).

    Returns
    -------
    dist, s, t : numpy.ndarray, shape (n, m)
        ``dist[i, j]`` is the distance between segment ``i`` of A and segment
        ``j`` of B, reached at ``A0[i] + s[i, j] (A1[i] - A0[i])`` and
        ``B0[j] + t[i, j] (B1[j] - B0[j])``.

    Raises
    ------
    ValueError
        If ``check`` is true and an argument is not of shape (n, 3), contains
        non-finite values, or ``A1``/``B1`` differ in shape from ``A0``/``B0``.
    """
    if check:
        A0 = validate_points("A0", A0, ndim=2)
        A1 = validate_points("A1", A1, ndim=2)
        B0 = validate_points("B0", B0, ndim=2)
        B1 = validate_points("B1", B1, ndim=2)
        if A1.shape != A0.shape:
            raise ValueError(f"A1 must have the same shape as A0 {A0.shape}, got {A1.shape}")
        if B1.shape != B0.shape:
            raise ValueError(f"B1 must have the same shape as B0 {B0.shape}, got {B1.shape}")
    else:  # a no-op for float64 arrays (~50 ns each), but lets lists through
        A0 = np.asarray(A0, dtype=np.float64)
        A1 = np.asarray(A1, dtype=np.float64)
        B0 = np.asarray(B0, dtype=np.float64)
        B1 = np.asarray(B1, dtype=np.float64)
    # Pair (i, j) sits at [i, j]: A broadcasts along axis 1, B along axis 0.
    return _solve((A1 - A0)[:, None], B1 - B0, A0[:, None], B0, (A0.shape[0], B0.shape[0]))
