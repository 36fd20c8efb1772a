"""Sphere-swept lines (capsules) and sets of them.

An SSL is the set of points within ``radius`` of the segment ``a-b``. Robot links
and human limbs are each enclosed in one; the clearance between two SSLs is the
distance between their segments minus both radii, negative when they overlap.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from safestop.geometry.segment_distance import (
    MAX_COORDINATE,
    FloatArray,
    pairwise_segment_distance,
    segment_distance,
)

__all__ = ["SSL", "SSLSet"]


def _frozen_array(field: str, value: Any, shape: tuple[int | None, ...]) -> FloatArray:
    """Copy ``value`` into a read-only float64 array of ``shape`` (None = any length)."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{field} must be a numeric array, got {value!r}") from exc
    if arr.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(arr.shape, shape, strict=True)
    ):
        expected = "(" + ", ".join("n" if d is None else str(d) for d in shape)
        expected += ",)" if len(shape) == 1 else ")"
        raise ValueError(f"{field} must have shape {expected}, got shape {arr.shape}")
    # Read-only so that the frozen dataclass is immutable all the way down.
    arr.flags.writeable = False
    return arr


def _check_coordinates(field: str, arr: FloatArray) -> None:
    """Raise if a coordinate is NaN, infinite or beyond `MAX_COORDINATE`."""
    bad = ~(np.abs(arr) <= MAX_COORDINATE)  # NaN compares false
    if bad.any():
        if arr.ndim == 1:
            raise ValueError(f"{field} must be finite and within {MAX_COORDINATE:.0e}, got {arr}")
        row = int(np.argwhere(bad)[0][0])
        raise ValueError(
            f"{field}[{row}] must be finite and within {MAX_COORDINATE:.0e}, got {arr[row]}"
        )


def _radius_error(field: str, value: float) -> str | None:
    """Return the error message for an invalid radius, or None if it is valid."""
    if not np.isfinite(value):
        return f"{field} must be finite, got {value}"
    if value < 0:
        return f"{field} must be >= 0, got {value}"
    return None


@dataclass(frozen=True, eq=False)
class SSL:
    """A sphere-swept line: all points within ``radius`` of the segment ``a-b``.

    Parameters
    ----------
    a, b : array_like, shape (3,)
        End points of the core segment; ``a == b`` gives a sphere. Stored as
        read-only float64 arrays.
    radius : float
        Sweep radius, finite and ``>= 0``.

    Raises
    ------
    ValueError
        If a field has the wrong shape or an invalid value; the message names it.
    """

    a: FloatArray
    b: FloatArray
    radius: float

    def __post_init__(self) -> None:
        a = _frozen_array("SSL.a", self.a, (3,))
        b = _frozen_array("SSL.b", self.b, (3,))
        _check_coordinates("SSL.a", a)
        _check_coordinates("SSL.b", b)
        if isinstance(self.radius, (bool, np.bool_)):
            raise ValueError(f"SSL.radius must be a real number, got {self.radius!r}")
        try:
            radius = float(self.radius)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"SSL.radius must be a real number, got {self.radius!r}") from exc
        message = _radius_error("SSL.radius", radius)
        if message:
            raise ValueError(message)
        # Frozen dataclass: the normalised values are stored through object.__setattr__.
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "radius", radius)

    @property
    def length(self) -> float:
        """Length of the core segment."""
        return float(np.linalg.norm(self.b - self.a))

    def distance_to(self, other: SSL) -> float:
        """Surface-to-surface clearance to ``other``; negative when they overlap."""
        if not isinstance(other, SSL):
            raise TypeError(f"other must be an SSL, got {type(other).__name__}")
        d = segment_distance(self.a, self.b, other.a, other.b, check=False)
        return float(d) - self.radius - other.radius

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SSL):
            return NotImplemented
        return (
            self.radius == other.radius
            and np.array_equal(self.a, other.a)
            and np.array_equal(self.b, other.b)
        )

    def __hash__(self) -> int:
        return hash((self.a.tobytes(), self.b.tobytes(), self.radius))


@dataclass(frozen=True, eq=False)
class SSLSet:
    """A fixed collection of ``n`` SSLs stored as arrays, for vectorised queries.

    Parameters
    ----------
    a, b : array_like, shape (n, 3)
        End points of the core segments.
    radius : array_like, shape (n,) or scalar
        Sweep radii, finite and ``>= 0``; a scalar applies to every SSL.
    names : iterable of str, optional
        One label per SSL (e.g. link or limb names), stored as a tuple.

    Raises
    ------
    ValueError
        If a field has the wrong shape or an invalid entry; the message names the
        field and, for per-SSL problems, the index, e.g.
        ``"SSLSet.radius[2] must be >= 0, got -0.1"``.
    """

    a: FloatArray
    b: FloatArray
    radius: FloatArray
    names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        a = _frozen_array("SSLSet.a", self.a, (None, 3))
        n = a.shape[0]
        b = _frozen_array("SSLSet.b", self.b, (n, 3))
        _check_coordinates("SSLSet.a", a)
        _check_coordinates("SSLSet.b", b)
        radius = self.radius
        if np.ndim(radius) == 0:  # one radius shared by all SSLs
            radius = np.full(n, _frozen_array("SSLSet.radius", radius, ()))
        radius = _frozen_array("SSLSet.radius", radius, (n,))
        for i, value in enumerate(radius.tolist()):
            message = _radius_error(f"SSLSet.radius[{i}]", value)
            if message:
                raise ValueError(message)
        names = self.names
        if names is not None:
            if isinstance(names, str):
                raise ValueError(f"SSLSet.names must be a sequence of str, got {names!r}")
            names = tuple(names)
            if len(names) != n:
                raise ValueError(
                    f"SSLSet.names must have {n} entries (one per SSL), got {len(names)}"
                )
            for i, name in enumerate(names):
                if not isinstance(name, str):
                    raise ValueError(
                        f"SSLSet.names[{i}] must be a str, got {type(name).__name__} {name!r}"
                    )
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "names", names)

    @classmethod
    def from_ssls(cls, ssls: Iterable[SSL], names: Iterable[str] | None = None) -> SSLSet:
        """Build a set from individual `SSL` objects (in order)."""
        items = list(ssls)
        for i, item in enumerate(items):
            if not isinstance(item, SSL):
                raise TypeError(f"ssls[{i}] must be an SSL, got {type(item).__name__}")
        a = np.array([s.a for s in items]).reshape(len(items), 3)
        b = np.array([s.b for s in items]).reshape(len(items), 3)
        radius = np.array([s.radius for s in items], dtype=np.float64)
        return cls(a, b, radius, None if names is None else tuple(names))

    def __len__(self) -> int:
        return self.a.shape[0]

    def __getitem__(self, index: int) -> SSL:
        return SSL(self.a[index], self.b[index], float(self.radius[index]))

    def __iter__(self) -> Iterator[SSL]:
        return (self[i] for i in range(len(self)))

    def distance_to(self, other: SSLSet) -> FloatArray:
        """Surface-to-surface clearance between every SSL here and every SSL in ``other``.

        Parameters
        ----------
        other : SSLSet
            The ``m`` SSLs to measure against.

        Returns
        -------
        numpy.ndarray, shape (n, m)
            ``segment distance - radius_i - radius_j``; negative where the
            capsules overlap (then it is minus the overlap along the segments'
            closest points, not a penetration depth in general).
        """
        if not isinstance(other, SSLSet):
            raise TypeError(f"other must be an SSLSet, got {type(other).__name__}")
        # Inputs were validated on construction, so skip the checks in the hot path.
        dist = pairwise_segment_distance(self.a, self.b, other.a, other.b, check=False)[0]
        dist -= self.radius[:, None] + other.radius
        return dist

    def min_clearance(self, other: SSLSet) -> tuple[float, int, int]:
        """Smallest clearance to ``other`` and the indices of the SSLs attaining it.

        Returns
        -------
        value : float
            ``distance_to(other).min()``.
        i, j : int
            Index into this set and into ``other`` of the closest pair (the first
            one in row-major order on ties).

        Raises
        ------
        ValueError
            If either set is empty.
        """
        if not isinstance(other, SSLSet):
            raise TypeError(f"other must be an SSLSet, got {type(other).__name__}")
        if len(self) == 0 or len(other) == 0:
            raise ValueError(
                f"min_clearance needs non-empty sets, got {len(self)} and {len(other)} SSLs"
            )
        clearance = self.distance_to(other)
        i, j = np.unravel_index(int(np.argmin(clearance)), clearance.shape)
        return float(clearance[i, j]), int(i), int(j)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SSLSet):
            return NotImplemented
        return (
            self.names == other.names
            and np.array_equal(self.a, other.a)
            and np.array_equal(self.b, other.b)
            and np.array_equal(self.radius, other.radius)
        )

    def __hash__(self) -> int:
        return hash((self.a.tobytes(), self.b.tobytes(), self.radius.tobytes(), self.names))
