"""Geometry of sphere-swept lines (capsules) for human-robot separation monitoring.

Public API
----------
closest_points, segment_distance
    Distance and closest-point parameters between 3-D segments (broadcasting).
pairwise_segment_distance
    All-pairs distances between two sets of segments; the per-cycle hot path.
validate_points
    Shape and finiteness check used by the functions above.
SSL, SSLSet
    Immutable capsules and capsule sets with clearance queries.
"""

from safestop.geometry.segment_distance import (
    MAX_COORDINATE,
    PARALLEL_TOLERANCE,
    closest_points,
    pairwise_segment_distance,
    segment_distance,
    validate_points,
)
from safestop.geometry.ssl import SSL, SSLSet

__all__ = [
    "MAX_COORDINATE",
    "PARALLEL_TOLERANCE",
    "SSL",
    "SSLSet",
    "closest_points",
    "pairwise_segment_distance",
    "segment_distance",
    "validate_points",
]
