"""Kinematic model of the human body as six swept-sphere lines (SSLs).

An SSL (capsule) is the set of points within ``radius`` of the segment
``a -> b``; a sphere is the special case ``a == b``.  The body stands on the
floor (world frame, ``z`` up, floor at ``z = 0``) and is placed by a planar
pose ``(x, y, heading)``: ``(x, y)`` is the foot point of the vertical body
axis and ``heading`` is the facing direction, measured counter-clockwise from
the world ``+x`` axis when seen from above.

Body frame convention: ``forward`` is the facing direction, ``left`` is
``+90 deg`` from it (counter-clockwise seen from above), ``z`` is up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

__all__ = ["SSL_NAMES", "HumanBody"]

#: SSL order used by :class:`HumanBody` and everything built on it.
SSL_NAMES: tuple[str, ...] = (
    "chest",
    "head",
    "upper_arm_left",
    "upper_arm_right",
    "forearm_left",
    "forearm_right",
)


def _real(owner: str, name: str, value: object) -> float:
    """Return ``value`` as a finite float, or raise naming ``owner.name``."""
    # bool is an int subclass; a True radius is almost certainly a mistake.
    if isinstance(value, bool):
        raise TypeError(f"{owner}.{name} must be a real number, got {value!r}")
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise TypeError(f"{owner}.{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{owner}.{name} must be finite, got {v!r}")
    return v


def _positive(owner: str, name: str, value: object) -> float:
    v = _real(owner, name, value)
    if v <= 0.0:
        raise ValueError(f"{owner}.{name} must be > 0, got {v!r}")
    return v


def _non_negative(owner: str, name: str, value: object) -> float:
    v = _real(owner, name, value)
    if v < 0.0:
        raise ValueError(f"{owner}.{name} must be >= 0, got {v!r}")
    return v


def _float_array(owner: str, name: str, value: object) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array, or raise naming it."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{owner}.{name} must be an array of real numbers, got {value!r}") from None
    if arr.ndim != 1:
        raise ValueError(f"{owner}.{name} must be 1-D of shape (T,), got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"{owner}.{name} must be finite, got {float(arr[i])!r} at index {i}")
    return arr


@dataclass(frozen=True)
class HumanBody:
    """Dimensions and radii of the six-SSL human model.

    Defaults describe a person about 1.75 m tall (top of the head at
    ``z_head + r_head = 1.74`` m) with both arms hanging straight down.

    Parameters
    ----------
    z_pelvis, z_neck : float
        Heights [m] of the chest SSL end points on the body axis.
    z_head : float
        Height [m] of the head sphere centre on the body axis.
    z_shoulder : float
        Height [m] of both shoulder joints.
    shoulder_offset : float
        Lateral distance [m] of each shoulder from the body axis,
        perpendicular to the facing direction.
    upper_arm_length, forearm_length : float
        Segment lengths [m]; the arms hang straight down.
    r_chest, r_head, r_upper_arm, r_forearm : float
        SSL radii [m].

    Raises
    ------
    TypeError, ValueError
        If a value is not a finite real number, a length or height is
        negative, a radius is not positive, the neck is below the pelvis or
        the hands would be below the floor.
    """

    z_pelvis: float = 0.95
    z_neck: float = 1.45
    z_head: float = 1.62
    z_shoulder: float = 1.40
    shoulder_offset: float = 0.20
    upper_arm_length: float = 0.30
    forearm_length: float = 0.36
    r_chest: float = 0.20
    r_head: float = 0.12
    r_upper_arm: float = 0.06
    r_forearm: float = 0.06
    # Derived, cached arrays: end points in the body frame (12, 3) as rows
    # [a_0..a_5, b_0..b_5] with columns (forward, left, z), and the radii.
    _ab_local: np.ndarray = field(init=False, repr=False, compare=False)
    _radii: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for f in fields(self):
            if not f.init:
                continue
            check = _positive if f.name.startswith("r_") else _non_negative
            # Normalise to float so that equal bodies compare and hash equal.
            object.__setattr__(self, f.name, check(owner, f.name, getattr(self, f.name)))
        if self.z_neck < self.z_pelvis:
            raise ValueError(
                f"{owner}.z_neck must be >= {owner}.z_pelvis, "
                f"got z_neck={self.z_neck!r}, z_pelvis={self.z_pelvis!r}"
            )
        z_hand = self.z_shoulder - self.upper_arm_length - self.forearm_length
        if z_hand < 0.0:
            raise ValueError(
                f"{owner}: hands would be below the floor (z={z_hand!r}): z_shoulder="
                f"{self.z_shoulder!r} - upper_arm_length={self.upper_arm_length!r} - "
                f"forearm_length={self.forearm_length!r} must be >= 0"
            )

        w = self.shoulder_offset
        z_sh = self.z_shoulder
        z_el = z_sh - self.upper_arm_length
        a = [
            (0.0, 0.0, self.z_pelvis),
            (0.0, 0.0, self.z_head),
            (0.0, w, z_sh),
            (0.0, -w, z_sh),
            (0.0, w, z_el),
            (0.0, -w, z_el),
        ]
        b = [
            (0.0, 0.0, self.z_neck),
            (0.0, 0.0, self.z_head),
            (0.0, w, z_el),
            (0.0, -w, z_el),
            (0.0, w, z_hand),
            (0.0, -w, z_hand),
        ]
        ab = np.array(a + b, dtype=float)
        radii = np.array(
            [
                self.r_chest,
                self.r_head,
                self.r_upper_arm,
                self.r_upper_arm,
                self.r_forearm,
                self.r_forearm,
            ],
            dtype=float,
        )
        # Shared between calls, so make them immutable.
        ab.flags.writeable = False
        radii.flags.writeable = False
        object.__setattr__(self, "_ab_local", ab)
        object.__setattr__(self, "_radii", radii)

    @property
    def names(self) -> tuple[str, ...]:
        """SSL names in model order, see :data:`SSL_NAMES`."""
        return SSL_NAMES

    @property
    def radii(self) -> np.ndarray:
        """SSL radii [m], shape (6,), read-only, in :attr:`names` order."""
        return self._radii

    @property
    def horizontal_reach(self) -> float:
        """Largest horizontal distance [m] of any SSL axis point from the body axis.

        Rotating the body about its vertical axis at rate ``omega`` moves no SSL
        axis point faster than ``omega * horizontal_reach`` (segments are convex
        combinations of their end points).
        """
        return float(np.hypot(self._ab_local[:, 0], self._ab_local[:, 1]).max())

    def ssl_endpoints(self, x: float, y: float, heading: float) -> tuple[np.ndarray, np.ndarray]:
        """SSL end points in the world frame for one planar pose.

        Parameters
        ----------
        x, y : float
            World position [m] of the body axis on the floor.
        heading : float
            Facing direction [rad], counter-clockwise from world ``+x``.

        Returns
        -------
        a, b : numpy.ndarray
            End points, each of shape (6, 3), in :attr:`names` order.

        Raises
        ------
        ValueError
            If a pose value is not finite.
        """
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(heading)):
            raise ValueError(
                f"HumanBody.ssl_endpoints: x, y and heading must be finite, "
                f"got x={x!r}, y={y!r}, heading={heading!r}"
            )
        c = math.cos(heading)
        s = math.sin(heading)
        # Row-vector form p_world = p_local @ R(heading).T + (x, y, 0): one matmul, one add.
        rot_t = np.array(((c, s, 0.0), (-s, c, 0.0), (0.0, 0.0, 1.0)))
        ab = self._ab_local @ rot_t
        ab += (x, y, 0.0)
        return ab[:6], ab[6:]

    def ssl_endpoints_many(
        self, x: np.ndarray, y: np.ndarray, heading: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`ssl_endpoints` for ``T`` poses.

        Parameters
        ----------
        x, y, heading : array_like
            Pose components, each of shape (T,).

        Returns
        -------
        a, b : numpy.ndarray
            End points, each of shape (T, 6, 3).

        Raises
        ------
        ValueError
            If the inputs are not 1-D, differ in length or are not finite.
        """
        owner = "HumanBody.ssl_endpoints_many"
        x = _float_array(owner, "x", x)
        y = _float_array(owner, "y", y)
        heading = _float_array(owner, "heading", heading)
        if not (x.shape == y.shape == heading.shape):
            raise ValueError(
                f"{owner}: x, y and heading must have the same shape, "
                f"got {x.shape}, {y.shape}, {heading.shape}"
            )
        c = np.cos(heading)[:, None]
        s = np.sin(heading)[:, None]
        fwd, left, z = self._ab_local.T
        ab = np.empty((x.shape[0], 12, 3))
        ab[:, :, 0] = x[:, None] + fwd * c - left * s
        ab[:, :, 1] = y[:, None] + fwd * s + left * c
        ab[:, :, 2] = z
        return ab[:, :6], ab[:, 6:]
