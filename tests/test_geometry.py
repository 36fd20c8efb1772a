"""Tests for safestop.geometry: segment-segment distances and sphere-swept lines.

The main oracle is an exact one: inputs are converted to rationals and the
quadratic ``|P(s) - Q(t)|^2`` is minimised exactly over the unit square (interior
critical point plus the clamped minimiser on each of the four edges). A second,
numerical oracle samples ``(s, t)`` on a grid and refines with SciPy's bounded
L-BFGS-B. Optional oracles compare capsule clearances with FCL / Coal.
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from safestop.geometry import (
    MAX_COORDINATE,
    SSL,
    SSLSet,
    closest_points,
    pairwise_segment_distance,
    segment_distance,
    validate_points,
)

# Accuracy target: 1e-12 of the coordinates' scale (the solver reaches ~1e-15).
REL_TOL = 1e-12
# Squares of coordinates below ~1e-154 underflow, so tiny absolute errors are unavoidable.
ABS_TOL = 1e-130

FAST = settings(max_examples=300, deadline=None)
THOROUGH = settings(max_examples=500, deadline=None)


# --------------------------------------------------------------------------- oracles


def _fraction_sqrt(x: Fraction) -> float:
    """Square root of a non-negative rational, correctly scaled even far outside float range."""
    if x == 0:
        return 0.0
    n, d = x.numerator, x.denominator
    shift = (d.bit_length() - n.bit_length()) // 2 + 64  # gives a root of ~64 bits
    q = (n << (2 * shift)) // d if shift >= 0 else n // (d << (-2 * shift))
    return math.ldexp(float(math.isqrt(q)), -shift)


def exact_squared_distance(p0, p1, q0, q1) -> Fraction:
    """Exact minimum of ``|P(s) - Q(t)|^2`` over the unit square, in rational arithmetic."""
    P0, P1, Q0, Q1 = ([Fraction(float(c)) for c in v] for v in (p0, p1, q0, q1))
    d1 = [y - x for x, y in zip(P0, P1, strict=True)]
    d2 = [y - x for x, y in zip(Q0, Q1, strict=True)]
    w = [y - x for x, y in zip(P0, Q0, strict=True)]  # q0 - p0

    def dot(u, v):
        return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]

    a, b, c, e, f, g = dot(d1, d1), dot(d1, d2), dot(d1, w), dot(d2, d2), dot(d2, w), dot(w, w)

    def value(s, t):  # |s d1 - t d2 - w|^2 expanded; exact, so no cancellation issue
        return g - 2 * s * c + 2 * t * f + s * s * a + t * t * e - 2 * s * t * b

    def clamp(x):
        return min(max(x, Fraction(0)), Fraction(1))

    zero, one = Fraction(0), Fraction(1)
    candidates = []
    for t in (zero, one):  # edges t = 0 and t = 1
        candidates.append(value(clamp((c + t * b) / a) if a else zero, t))
    for s in (zero, one):  # edges s = 0 and s = 1
        candidates.append(value(s, clamp((s * b - f) / e) if e else zero))
    det = a * e - b * b
    if det:  # interior critical point, if inside the square
        s, t = (c * e - b * f) / det, (b * c - a * f) / det
        if 0 <= s <= 1 and 0 <= t <= 1:
            candidates.append(value(s, t))
    return min(candidates)


def exact_distance(p0, p1, q0, q1) -> float:
    return _fraction_sqrt(exact_squared_distance(p0, p1, q0, q1))


def scipy_distance(p0, p1, q0, q1, grid: int = 21) -> float:
    """Brute force: best point of a dense (s, t) grid, refined by bounded L-BFGS-B."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    g = np.linspace(0.0, 1.0, grid)
    diff = r + g[:, None, None] * d1 - g[None, :, None] * d2
    i, j = np.unravel_index(np.argmin((diff * diff).sum(-1)), (grid, grid))

    def fun(x):
        v = r + x[0] * d1 - x[1] * d2
        return v @ v, np.array([2.0 * v @ d1, -2.0 * v @ d2])

    res = minimize(
        fun,
        [g[i], g[j]],
        jac=True,
        method="L-BFGS-B",
        bounds=[(0.0, 1.0), (0.0, 1.0)],
        options={"ftol": 1e-300, "gtol": 1e-300, "maxiter": 200},
    )
    v = r + res.x[0] * d1 - res.x[1] * d2
    return float(np.sqrt(v @ v))


def scale_of(*points) -> float:
    return float(max(np.abs(np.asarray(p, dtype=float)).max() for p in points))


def tolerance(*points) -> float:
    return REL_TOL * scale_of(*points) + ABS_TOL


# ------------------------------------------------------------------ case generators

KINDS = (
    "random",
    "parallel",
    "parallel_integer",
    "nearly_parallel",
    "nearly_parallel_crossing",
    "collinear_overlapping",
    "collinear_disjoint",
    "collinear_integer",
    "touching_endpoints",
    "crossing",
    "one_degenerate",
    "both_degenerate",
    "nearly_degenerate",
)


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation of ``v`` about the unit vector ``axis``."""
    return (
        v * math.cos(angle)
        + np.cross(axis, v) * math.sin(angle)
        + axis * (axis @ v) * (1.0 - math.cos(angle))
    )


def _unit_perpendicular(u: np.ndarray, hint: np.ndarray) -> np.ndarray:
    """A unit vector orthogonal to ``u``, built from ``hint`` (falls back to a fixed axis)."""
    for h in (hint, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        n = np.cross(u, h)
        if np.linalg.norm(n) > 1e-6 * np.linalg.norm(u) * np.linalg.norm(h):
            return n / np.linalg.norm(n)
    return np.array([0.0, 0.0, 1.0])


def make_case(kind: str, rng: np.random.Generator):
    """One adversarial segment pair (p0, p1, q0, q1) of roughly unit scale."""
    p0, p1, q0, q1 = rng.uniform(-1.0, 1.0, (4, 3))
    d1 = p1 - p0
    if kind == "random":
        pass
    elif kind == "parallel":
        q1 = q0 + rng.uniform(-2.0, 2.0) * d1
    elif kind == "parallel_integer":  # exactly parallel, exactly representable
        p0, p1, q0 = rng.integers(-8, 9, (3, 3)).astype(float)
        q1 = q0 + float(rng.integers(-3, 4)) * (p1 - p0)
    elif kind == "nearly_parallel":
        angle = 10.0 ** rng.uniform(-16.0, -4.0)
        q1 = q0 + rng.uniform(-2.0, 2.0) * _rotate(d1, _unit_perpendicular(d1, q1), angle)
    elif kind == "nearly_parallel_crossing":  # the hardest case for the textbook formula
        angle = 10.0 ** rng.uniform(-16.0, -4.0)
        crossing = p0 + rng.uniform(-0.5, 1.5) * d1
        v = rng.uniform(-2.0, 2.0) * _rotate(d1, _unit_perpendicular(d1, q1), angle)
        q0 = crossing - rng.uniform(-1.0, 1.5) * v
        q1 = q0 + v
    elif kind == "collinear_overlapping":
        lo, hi = rng.uniform(-1.0, 0.5), rng.uniform(0.5, 2.0)
        q0, q1 = (p0 + lo * d1, p0 + hi * d1)[:: rng.choice([-1, 1])]
    elif kind == "collinear_disjoint":
        lo = rng.uniform(1.1, 2.0)
        q0, q1 = p0 + lo * d1, p0 + (lo + rng.uniform(0.1, 1.0)) * d1
    elif kind == "collinear_integer":
        p0, p1 = rng.integers(-8, 9, (2, 3)).astype(float)
        lo, hi = rng.integers(-3, 4, 2).astype(float)
        q0, q1 = p0 + lo * (p1 - p0), p0 + hi * (p1 - p0)
    elif kind == "touching_endpoints":
        q0 = p1.copy()
    elif kind == "crossing":
        crossing = rng.uniform(-1.0, 1.0, 3)
        u, v = rng.normal(size=(2, 3))
        p0 = crossing - rng.uniform(0.0, 1.0) * u
        q0 = crossing - rng.uniform(0.0, 1.0) * v
        p1, q1 = p0 + u, q0 + v
    elif kind == "one_degenerate":
        q1 = q0.copy()
    elif kind == "both_degenerate":
        p1, q1 = p0.copy(), q0.copy()
    elif kind == "nearly_degenerate":
        q1 = q0 + rng.normal(size=3) * 10.0 ** rng.uniform(-200.0, -5.0)
    else:  # pragma: no cover
        raise ValueError(kind)
    if rng.random() < 0.5:  # either segment may play either role
        p0, p1, q0, q1 = q0, q1, p0, p1
    return p0, p1, q0, q1


coordinate = st.floats(-100.0, 100.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coordinate, coordinate, coordinate).map(lambda c: np.array(c, dtype=float))


@st.composite
def segment_pairs(draw):
    """Segment pairs from every adversarial family, at scales 1e-6, 1 and 1e6."""
    kind = draw(st.sampled_from(KINDS))
    p0, p1, q0, q1 = draw(point), draw(point), draw(point), draw(point)
    lam = draw(st.floats(-3.0, 3.0))
    mu = draw(st.floats(-3.0, 3.0))
    d1 = p1 - p0
    if kind in ("parallel", "parallel_integer"):
        q1 = q0 + lam * d1
    elif kind in ("nearly_parallel", "nearly_parallel_crossing"):
        angle = 10.0 ** draw(st.floats(-16.0, -3.0))
        v = lam * _rotate(d1, _unit_perpendicular(d1, q1), angle)
        if kind == "nearly_parallel_crossing":
            q0 = p0 + draw(st.floats(-0.5, 1.5)) * d1 - mu * v
        q1 = q0 + v
    elif kind.startswith("collinear"):
        q0, q1 = p0 + lam * d1, p0 + mu * d1
    elif kind == "touching_endpoints":
        q0 = draw(st.sampled_from([p0, p1])).copy()
    elif kind == "crossing":
        v = q1 - q0
        q0 = p0 + draw(st.floats(0.0, 1.0)) * d1 - draw(st.floats(0.0, 1.0)) * v
        q1 = q0 + v
    elif kind == "one_degenerate":
        q1 = q0.copy()
    elif kind == "both_degenerate":
        p1, q1 = p0.copy(), q0.copy()
    elif kind == "nearly_degenerate":
        q1 = q0 + 10.0 ** draw(st.floats(-200.0, -5.0)) * (q1 - q0)
    scale = draw(st.sampled_from([1.0, 1e-6, 1e6]))
    return p0 * scale, p1 * scale, q0 * scale, q1 * scale


@st.composite
def rigid_motions(draw):
    """A rotation matrix (from a random quaternion) and a translation vector."""
    q = np.array([draw(st.floats(-1.0, 1.0)) for _ in range(4)])
    norm = np.linalg.norm(q)
    w, x, y, z = q / norm if norm > 1e-3 else (1.0, 0.0, 0.0, 0.0)
    rotation = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    return rotation, draw(point)


# ----------------------------------------------------------- agreement with oracles


def test_exact_oracle_reproduces_hand_computed_distances():
    assert exact_distance([0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]) == 1.0
    assert exact_distance([0, 0, 0], [2, 0, 0], [1, -1, 1], [1, 1, 1]) == 1.0
    assert exact_distance([0, 0, 0], [0, 0, 0], [3, 4, 0], [3, 4, 0]) == 5.0
    assert exact_distance([0, 0, 0], [1, 0, 0], [4, 4, 0], [5, 4, 0]) == 5.0
    assert exact_distance([0] * 3, [1e-200, 0, 0], [0, 3e-200, 0], [0, 3e-200, 0]) == 3e-200


@pytest.mark.parametrize("offset", [0.0, 1e6], ids=["at_origin", "translated_1e6"])
@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e6])
@pytest.mark.parametrize("kind", KINDS)
def test_matches_exact_oracle_on_random_adversarial_batches(kind, scale, offset):
    rng = np.random.default_rng([KINDS.index(kind), round(math.log10(scale)) + 6, int(offset)])
    cases = np.array([make_case(kind, rng) for _ in range(40)]) * scale + offset
    dist, s, t = closest_points(*cases.transpose(1, 0, 2))
    for case, d in zip(cases, dist, strict=True):
        expected = exact_distance(*case)
        # Relative to the segments' own extent, not to the offset, when translated.
        local = case - case.mean(axis=(0, 1)) if offset else case
        assert abs(d - expected) <= REL_TOL * scale_of(local) + ABS_TOL
    assert np.all((s >= 0) & (s <= 1) & (t >= 0) & (t <= 1))


@THOROUGH
@given(segment_pairs())
def test_matches_exact_oracle_on_generated_cases(case):
    dist = segment_distance(*case)
    assert abs(dist - exact_distance(*case)) <= tolerance(*case)


@pytest.mark.parametrize("kind", KINDS)
def test_never_worse_than_grid_search_refined_by_scipy(kind):
    rng = np.random.default_rng(1000 + KINDS.index(kind))
    for _ in range(10):
        case = make_case(kind, rng)
        dist = segment_distance(*case)
        found = scipy_distance(*case)
        # The solver must be at least as good as any point the optimiser found ...
        assert dist <= found + tolerance(*case)
        # ... and, away from near-parallel valleys where L-BFGS-B stalls, just as good.
        d1, d2 = case[1] - case[0], case[3] - case[2]
        cross = np.linalg.norm(np.cross(d1, d2))
        if cross > 1e-3 * np.linalg.norm(d1) * np.linalg.norm(d2):
            assert found <= dist + 1e-9 * scale_of(*case)


def _case(p0, p1, q0, q1):
    return tuple(np.array(v, dtype=float) for v in (p0, p1, q0, q1))


# Closed-form answers: (p0, p1, q0, q1, distance, s or None, t or None).
NAMED_CASES = {
    "parallel_overlapping": ([0, 0, 0], [2, 0, 0], [1, 1, 0], [3, 1, 0], 1.0, None, None),
    "parallel_disjoint": ([0, 0, 0], [1, 0, 0], [3, 1, 0], [4, 1, 0], math.sqrt(5), 1.0, 0.0),
    "antiparallel_disjoint": ([0, 0, 0], [1, 0, 0], [4, 1, 0], [3, 1, 0], math.sqrt(5), 1.0, 1.0),
    "collinear_overlapping": ([0, 0, 0], [2, 0, 0], [1, 0, 0], [3, 0, 0], 0.0, None, None),
    "collinear_disjoint": ([0, 0, 0], [1, 0, 0], [3, 0, 0], [2, 0, 0], 1.0, 1.0, 1.0),
    "collinear_contained": ([0, 0, 0], [4, 0, 0], [1, 0, 0], [2, 0, 0], 0.0, None, None),
    "touching_at_endpoints": ([0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 5, 3], 0.0, 1.0, 0.0),
    "crossing": ([-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 3, 0], 0.0, 0.5, 0.25),
    "skew_interior": ([-1, 0, 0], [1, 0, 0], [0, -1, 2], [0, 1, 2], 2.0, 0.5, 0.5),
    "skew_clamped": ([0, 0, 0], [1, 0, 0], [2, -1, 1], [2, 1, 1], math.sqrt(2), 1.0, 0.5),
    "t_junction": ([0, 0, 0], [2, 0, 0], [1, 1, 0], [1, 3, 0], 1.0, 0.5, 0.0),
    "point_to_segment": ([0, 0, 0], [0, 0, 0], [-1, 2, 0], [1, 2, 0], 2.0, 0.0, 0.5),
    "segment_to_point": ([-1, 2, 0], [1, 2, 0], [0, 0, 0], [0, 0, 0], 2.0, 0.5, 0.0),
    "point_beyond_segment_end": ([5, 0, 0], [5, 0, 0], [0, 0, 0], [1, 0, 0], 4.0, 0.0, 1.0),
    "point_to_point": ([1, 2, 3], [1, 2, 3], [4, 6, 3], [4, 6, 3], 5.0, 0.0, 0.0),
    "coincident_points": ([1, 2, 3], [1, 2, 3], [1, 2, 3], [1, 2, 3], 0.0, 0.0, 0.0),
    "identical_segments": ([0, 0, 0], [1, 1, 1], [0, 0, 0], [1, 1, 1], 0.0, None, None),
}


@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e6])
@pytest.mark.parametrize("name", NAMED_CASES)
def test_known_configurations_give_closed_form_answers(name, scale):
    *points, expected, s_expected, t_expected = NAMED_CASES[name]
    case = tuple(v * scale for v in _case(*points))
    dist, s, t = closest_points(*case)
    assert dist == pytest.approx(expected * scale, rel=1e-14, abs=1e-15 * scale)
    if s_expected is not None:
        assert s == pytest.approx(s_expected, abs=1e-14)
        assert t == pytest.approx(t_expected, abs=1e-14)


@pytest.mark.parametrize("angle", [1e-6, 1e-9, 1e-12, 1e-15, 1e-18])
def test_nearly_parallel_crossing_segments_are_accurate(angle):
    # Segments crossing at a tiny angle: the textbook a*e - b*b formula loses every digit here.
    p0, p1 = np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    direction = np.array([math.cos(angle), math.sin(angle), 0.0])
    q0, q1 = -0.7 * direction + [0.3, 0, 0], 1.3 * direction + [0.3, 0, 0]
    dist = segment_distance(p0, p1, q0, q1)
    assert abs(dist - exact_distance(p0, p1, q0, q1)) <= 1e-15


def test_degenerate_and_extreme_inputs_never_produce_nan():
    tiny, big = 1e-300, 1e150
    cases = [
        ([0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]),
        ([0, 0, 0], [tiny, 0, 0], [0, tiny, 0], [0, 0, tiny]),
        ([0, 0, 0], [tiny, 0, 0], [1, 1, 1], [1, 1, 1]),
        ([0, 0, 0], [big, 0, 0], [0, big, 0], [big, big, big]),
        ([-big, -big, -big], [big, big, big], [0, 0, 0], [tiny, 0, 0]),
        ([0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1 + 1e-16, 0]),
    ]
    for case in cases:
        dist, s, t = closest_points(*case)
        assert np.isfinite([dist, s, t]).all(), case
        assert 0 <= s <= 1 and 0 <= t <= 1


# -------------------------------------------------------------------------- invariants


@FAST
@given(segment_pairs())
def test_distance_is_symmetric(case):
    p0, p1, q0, q1 = case
    assert abs(segment_distance(p0, p1, q0, q1) - segment_distance(q0, q1, p0, p1)) <= tolerance(
        *case
    )


@FAST
@given(segment_pairs())
def test_distance_is_invariant_under_swapping_endpoints(case):
    p0, p1, q0, q1 = case
    ref = segment_distance(p0, p1, q0, q1)
    for swapped in ((p1, p0, q0, q1), (p0, p1, q1, q0), (p1, p0, q1, q0)):
        assert abs(segment_distance(*swapped) - ref) <= tolerance(*case)


@FAST
@given(segment_pairs(), rigid_motions())
def test_distance_is_invariant_under_rigid_motion(case, motion):
    rotation, translation = motion
    translation = translation * scale_of(*case) / 100.0  # keep the motion at the case's scale
    moved = tuple(rotation @ v + translation for v in case)
    d_moved = segment_distance(*moved)
    # Rounding the moved inputs perturbs them by ~eps * scale; distance is 1-Lipschitz.
    assert abs(d_moved - segment_distance(*case)) <= 10 * tolerance(*case, *moved)


@FAST
@given(segment_pairs())
def test_parameters_lie_in_unit_interval_and_reproduce_distance(case):
    p0, p1, q0, q1 = case
    dist, s, t = closest_points(p0, p1, q0, q1)
    assert 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0
    gap = (p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0))
    assert abs(np.linalg.norm(gap) - dist) <= tolerance(*case)


@FAST
@given(segment_pairs())
def test_distance_is_not_larger_than_any_endpoint_distance(case):
    p0, p1, q0, q1 = case
    dist = segment_distance(p0, p1, q0, q1)
    bound = min(np.linalg.norm(p - q) for p in (p0, p1) for q in (q0, q1))
    assert dist <= bound + tolerance(*case)


# -------------------------------------------------------------- broadcasting and shapes


def test_closest_points_broadcasts_leading_axes():
    rng = np.random.default_rng(7)
    p0, p1 = rng.normal(size=(2, 5, 1, 3))
    q0 = rng.normal(size=(1, 4, 3))
    q1 = rng.normal(size=3)
    dist, s, t = closest_points(p0, p1, q0, q1)
    assert dist.shape == s.shape == t.shape == (5, 4)
    for i in range(5):
        for j in range(4):
            ref = closest_points(p0[i, 0], p1[i, 0], q0[0, j], q1)
            np.testing.assert_allclose((dist[i, j], s[i, j], t[i, j]), ref, rtol=0, atol=1e-14)


def test_single_segments_give_numpy_scalars():
    dist, s, t = closest_points([0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 1])
    for value in (dist, s, t):
        assert isinstance(value, np.float64)


def test_accepts_lists_and_integer_arrays():
    d = segment_distance([0, 0, 0], [2, 0, 0], np.array([1, 1, 0]), (1, 3, 0))
    assert d == 1.0


# ------------------------------------------------------------------------- pairwise

segment_sets = st.integers(0, 5).flatmap(
    lambda n: st.lists(point, min_size=2 * n, max_size=2 * n).map(
        lambda pts: np.array(pts, dtype=float).reshape(2, n, 3)
    )
)


@FAST
@given(segment_sets, segment_sets)
def test_pairwise_agrees_with_scalar_function_elementwise(A, B):
    dist, s, t = pairwise_segment_distance(A[0], A[1], B[0], B[1])
    n, m = A.shape[1], B.shape[1]
    assert dist.shape == s.shape == t.shape == (n, m)
    ref = np.zeros((3, n, m))
    for i in range(n):
        for j in range(m):
            ref[:, i, j] = closest_points(A[0, i], A[1, i], B[0, j], B[1, j])
    # Same kernel on differently broadcast arrays: identical in practice, allow an ulp or so.
    np.testing.assert_allclose(np.array([dist, s, t]), ref, rtol=0, atol=1e-12)


def test_pairwise_matches_exact_oracle_for_robot_sized_sets():
    rng = np.random.default_rng(3)
    A0, A1 = rng.uniform(-1, 1, (2, 4, 3))
    B0, B1 = rng.uniform(-1, 1, (2, 6, 3))
    B1[2] = B0[2]  # a degenerate limb (e.g. a head modelled as a sphere)
    B1[3] = B0[3] + 0.5 * (A1[0] - A0[0])  # parallel to link 0
    dist, _, _ = pairwise_segment_distance(A0, A1, B0, B1, check=False)
    for i in range(4):
        for j in range(6):
            assert dist[i, j] == pytest.approx(
                exact_distance(A0[i], A1[i], B0[j], B1[j]), abs=1e-14
            )


def test_pairwise_handles_empty_sets():
    dist, s, t = pairwise_segment_distance(
        np.zeros((0, 3)), np.zeros((0, 3)), [[0, 0, 0]], [[1, 0, 0]]
    )
    assert dist.shape == s.shape == t.shape == (0, 1)


# ------------------------------------------------------------------------ validation

BAD_VALUES = {
    "wrong_last_axis": (np.zeros(2), "shape"),
    "wrong_last_axis_2d": (np.zeros((4, 2)), "shape"),
    "scalar": (np.float64(1.0), "shape"),
    "nan": (np.array([0.0, np.nan, 0.0]), "NaN"),
    "inf": (np.array([np.inf, 0.0, 0.0]), "infinite"),
    "too_large": (np.array([0.0, 0.0, 10 * MAX_COORDINATE]), "magnitude"),
    "not_numeric": (["a", "b", "c"], "numeric"),
}


@pytest.mark.parametrize("bad", BAD_VALUES, ids=list(BAD_VALUES))
@pytest.mark.parametrize("position", range(4))
@pytest.mark.parametrize("function", [closest_points, segment_distance])
def test_validation_errors_name_the_argument(function, position, bad):
    value, fragment = BAD_VALUES[bad]
    args = [np.zeros(3), np.ones(3), np.zeros(3), np.ones(3)]
    args[position] = value
    name = ("p0", "p1", "q0", "q1")[position]
    with pytest.raises(ValueError, match=rf"^{name} .*{fragment}"):
        function(*args)


def test_shape_error_reports_the_shape():
    with pytest.raises(ValueError, match=r"q1 must have shape \(\.\.\., 3\), got shape \(4, 2\)"):
        closest_points(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros((4, 2)))


def test_broadcast_mismatch_names_all_arguments_and_shapes():
    with pytest.raises(ValueError, match=r"p0, p1, q0, q1 must broadcast.*\(2, 3\), \(5, 3\)"):
        closest_points(np.zeros((2, 3)), np.zeros((5, 3)), np.zeros(3), np.zeros(3))


@pytest.mark.parametrize("position", range(4))
def test_pairwise_validation_errors_name_the_argument(position):
    name = ("A0", "A1", "B0", "B1")[position]
    args = [np.zeros((4, 3)), np.ones((4, 3)), np.zeros((6, 3)), np.ones((6, 3))]
    flat = list(args)
    flat[position] = np.zeros(3)
    with pytest.raises(ValueError, match=rf"^{name} must have shape \(n, 3\), got shape \(3,\)"):
        pairwise_segment_distance(*flat)
    nan = list(args)
    nan[position] = args[position].copy()
    nan[position][1, 2] = np.nan
    with pytest.raises(ValueError, match=rf"^{name} contains NaN .*\(1, 2\)"):
        pairwise_segment_distance(*nan)


def test_pairwise_rejects_mismatched_end_point_arrays():
    with pytest.raises(
        ValueError, match=r"A1 must have the same shape as A0 \(4, 3\), got \(3, 3\)"
    ):
        pairwise_segment_distance(
            np.zeros((4, 3)), np.zeros((3, 3)), np.zeros((1, 3)), np.zeros((1, 3))
        )
    with pytest.raises(
        ValueError, match=r"B1 must have the same shape as B0 \(2, 3\), got \(1, 3\)"
    ):
        pairwise_segment_distance(
            np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((2, 3)), np.zeros((1, 3))
        )


def test_check_false_skips_validation():
    # The hot path trusts its caller: no exception, the NaN simply propagates.
    with np.errstate(invalid="ignore"):
        dist = segment_distance([0, 0, np.nan], [1, 0, 0], [0, 1, 0], [1, 1, 0], check=False)
    assert np.isnan(dist)


def test_validate_points_returns_float_array_without_copying():
    arr = np.zeros((4, 3))
    assert validate_points("x", arr) is arr
    converted = validate_points("x", [[1, 2, 3]])
    assert converted.dtype == np.float64 and converted.shape == (1, 3)
    with pytest.raises(ValueError, match=r"^x must have shape \(n, 3\), got shape \(3,\)"):
        validate_points("x", [1, 2, 3], ndim=2)


# ------------------------------------------------------------------------------- SSL


def test_ssl_stores_read_only_float_arrays_and_is_frozen():
    capsule = SSL([0, 0, 0], (1, 0, 0), 1)
    assert capsule.a.dtype == np.float64 and capsule.a.shape == (3,)
    assert isinstance(capsule.radius, float)
    with pytest.raises(ValueError):
        capsule.a[0] = 5.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        capsule.radius = 2.0  # type: ignore[misc]
    assert capsule == SSL(np.zeros(3), [1.0, 0.0, 0.0], 1.0)
    assert hash(capsule) == hash(SSL(np.zeros(3), [1.0, 0.0, 0.0], 1.0))
    assert capsule.length == 1.0


def test_ssl_does_not_alias_the_caller_array():
    a = np.zeros(3)
    capsule = SSL(a, np.ones(3), 0.1)
    a[0] = 7.0
    assert capsule.a[0] == 0.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"a": [0, 0], "b": [1, 0, 0], "radius": 0.1},
            r"SSL\.a must have shape \(3,\), got shape \(2,\)",
        ),
        ({"a": [0, 0, 0], "b": [[1, 0, 0]], "radius": 0.1}, r"SSL\.b must have shape \(3,\)"),
        ({"a": [0, np.nan, 0], "b": [1, 0, 0], "radius": 0.1}, r"SSL\.a must be finite.*nan"),
        ({"a": [0, 0, 0], "b": [np.inf, 0, 0], "radius": 0.1}, r"SSL\.b must be finite.*inf"),
        ({"a": [0, 0, 0], "b": [1, 0, 0], "radius": -0.1}, r"SSL\.radius must be >= 0, got -0\.1"),
        (
            {"a": [0, 0, 0], "b": [1, 0, 0], "radius": np.nan},
            r"SSL\.radius must be finite, got nan",
        ),
        (
            {"a": [0, 0, 0], "b": [1, 0, 0], "radius": "big"},
            r"SSL\.radius must be a real number, got 'big'",
        ),
        ({"a": [0, 0, 0], "b": [1, 0, 0], "radius": True}, r"SSL\.radius must be a real number"),
    ],
)
def test_ssl_validation_errors_name_field_and_value(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SSL(**kwargs)


def test_ssl_distance_to_subtracts_both_radii_and_goes_negative_on_overlap():
    a = SSL([0, 0, 0], [2, 0, 0], 0.25)
    b = SSL([1, 1, -1], [1, 1, 1], 0.5)
    assert a.distance_to(b) == pytest.approx(0.25)
    c = SSL([1, 0.5, -1], [1, 0.5, 1], 0.5)
    assert a.distance_to(c) == pytest.approx(-0.25)
    with pytest.raises(TypeError):
        a.distance_to("not an SSL")  # type: ignore[arg-type]


# ---------------------------------------------------------------------------- SSLSet


def _robot_and_human():
    robot = SSLSet(
        a=[[0, 0, 0], [0, 0, 0.5], [0.3, 0, 0.5], [0.6, 0, 0.5]],
        b=[[0, 0, 0.5], [0.3, 0, 0.5], [0.6, 0, 0.5], [0.6, 0, 0.2]],
        radius=[0.1, 0.08, 0.07, 0.05],
        names=("base", "upper_arm", "forearm", "tool"),
    )
    human = SSLSet(
        a=[
            [1.0, 0, 0],
            [1.0, 0, 1.0],
            [1.0, -0.2, 1.4],
            [1.0, 0.2, 1.4],
            [1.0, 0, 1.6],
            [0.9, 0, 0.3],
        ],
        b=[
            [1.0, 0, 1.0],
            [1.0, 0, 1.4],
            [0.7, -0.2, 1.0],
            [1.0, 0.2, 1.0],
            [1.0, 0, 1.6],
            [0.7, 0, 0.3],
        ],
        radius=[0.15, 0.12, 0.05, 0.05, 0.1, 0.04],
    )
    return robot, human


def test_sslset_distance_to_is_segment_distance_minus_both_radii():
    robot, human = _robot_and_human()
    clearance = robot.distance_to(human)
    dist, _, _ = pairwise_segment_distance(robot.a, robot.b, human.a, human.b)
    np.testing.assert_allclose(clearance, dist - robot.radius[:, None] - human.radius[None, :])
    assert clearance.shape == (len(robot), len(human)) == (4, 6)
    for i, link in enumerate(robot):
        for j, limb in enumerate(human):
            assert clearance[i, j] == pytest.approx(link.distance_to(limb), abs=1e-14)


def test_sslset_clearance_is_negative_when_capsules_overlap():
    robot, _ = _robot_and_human()
    hand = SSLSet([[0.62, 0.0, 0.3]], [[0.8, 0.0, 0.3]], [0.05])
    clearance = robot.distance_to(hand)
    assert clearance[3, 0] == pytest.approx(0.02 - 0.05 - 0.05)
    assert clearance[3, 0] < 0


def test_min_clearance_returns_value_and_indices_of_closest_pair():
    robot, human = _robot_and_human()
    value, i, j = robot.min_clearance(human)
    clearance = robot.distance_to(human)
    assert value == clearance.min()
    assert clearance[i, j] == value
    assert (robot.names[i], j) == ("tool", 5)
    assert isinstance(value, float) and isinstance(i, int) and isinstance(j, int)


def test_min_clearance_rejects_empty_sets():
    robot, _ = _robot_and_human()
    empty = SSLSet(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    assert len(empty) == 0
    assert robot.distance_to(empty).shape == (4, 0)
    with pytest.raises(ValueError, match="non-empty"):
        robot.min_clearance(empty)


def test_sslset_accepts_a_scalar_radius_and_round_trips_through_ssls():
    robot, _ = _robot_and_human()
    rebuilt = SSLSet.from_ssls(list(robot), names=robot.names)
    assert rebuilt == robot
    shared = SSLSet(robot.a, robot.b, 0.1)
    np.testing.assert_array_equal(shared.radius, np.full(4, 0.1))
    assert robot[1] == SSL(robot.a[1], robot.b[1], 0.08)


def test_sslset_arrays_are_read_only_copies():
    a = np.zeros((2, 3))
    ssls = SSLSet(a, np.ones((2, 3)), [0.1, 0.2])
    a[0, 0] = 3.0
    assert ssls.a[0, 0] == 0.0
    for field in (ssls.a, ssls.b, ssls.radius):
        assert not field.flags.writeable
    with pytest.raises(dataclasses.FrozenInstanceError):
        ssls.names = ("x", "y")  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"radius": [0.1, 0.2, -0.1]}, r"^SSLSet\.radius\[2\] must be >= 0, got -0\.1$"),
        ({"radius": [0.1, np.nan, 0.1]}, r"^SSLSet\.radius\[1\] must be finite, got nan$"),
        ({"radius": [0.1, 0.2]}, r"^SSLSet\.radius must have shape \(3,\), got shape \(2,\)$"),
        ({"radius": "wide"}, r"^SSLSet\.radius must be a numeric array, got 'wide'$"),
        ({"a": np.zeros(3)}, r"^SSLSet\.a must have shape \(n, 3\), got shape \(3,\)$"),
        ({"b": np.zeros((2, 3))}, r"^SSLSet\.b must have shape \(3, 3\), got shape \(2, 3\)$"),
        ({"b": [[0, 0, 0], [0, 0, np.inf], [0, 0, 0]]}, r"^SSLSet\.b\[1\] must be finite"),
        ({"names": ("a", "b")}, r"^SSLSet\.names must have 3 entries \(one per SSL\), got 2$"),
        ({"names": ("a", "b", 3)}, r"^SSLSet\.names\[2\] must be a str, got int 3$"),
        ({"names": "abc"}, r"^SSLSet\.names must be a sequence of str"),
    ],
)
def test_sslset_validation_errors_name_field_index_and_value(kwargs, message):
    fields = {"a": np.zeros((3, 3)), "b": np.ones((3, 3)), "radius": [0.1, 0.1, 0.1]}
    fields.update(kwargs)
    with pytest.raises(ValueError, match=message):
        SSLSet(**fields)


def test_sslset_rejects_non_sslset_other():
    robot, _ = _robot_and_human()
    with pytest.raises(TypeError):
        robot.distance_to(robot[0])  # type: ignore[arg-type]


# ----------------------------------------------------------- optional external oracles


def _capsule_pose(p0: np.ndarray, p1: np.ndarray):
    """Rotation taking +z to the segment direction, and the segment midpoint."""
    d = p1 - p0
    length = float(np.linalg.norm(d))
    z = d / length if length > 0 else np.array([0.0, 0.0, 1.0])
    axis = np.cross([0.0, 0.0, 1.0], z)
    sin, cos = float(np.linalg.norm(axis)), float(z[2])
    if sin < 1e-12:
        rotation = np.eye(3) if cos > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        rotation = np.eye(3) + k + k @ k * ((1.0 - cos) / sin**2)
    return rotation, (p0 + p1) / 2.0, length


# Both libraries drift from the exact answer for nearly parallel capsules (by up to
# ~1e-9 for python-fcl 0.7 and ~1e-7 for Coal 3.0, where the exact oracle sides with
# this implementation), hence the loose tolerance of the two comparisons below.
EXTERNAL_TOL = 1e-6


def _separated_capsule_pairs(count: int):
    rng = np.random.default_rng(11)
    kinds = ("random", "parallel", "nearly_parallel", "one_degenerate", "both_degenerate")
    pairs = []
    for attempt in range(20 * count):
        p0, p1, q0, q1 = make_case(kinds[attempt % len(kinds)], rng)
        r1, r2 = rng.uniform(0.0, 0.2, 2)
        first, second = SSL(p0, p1, r1), SSL(q0, q1, r2)
        clearance = first.distance_to(second)
        if clearance > 1e-3:  # penetration depths are defined differently; skip overlaps
            pairs.append((first, second, clearance))
            if len(pairs) == count:
                break
    return pairs


def test_capsule_clearance_matches_fcl():
    fcl = pytest.importorskip("fcl")

    def obj(c: SSL):
        rotation, centre, length = _capsule_pose(c.a, c.b)
        return fcl.CollisionObject(fcl.Capsule(c.radius, length), fcl.Transform(rotation, centre))

    for first, second, clearance in _separated_capsule_pairs(200):
        found = fcl.distance(obj(first), obj(second), fcl.DistanceRequest(), fcl.DistanceResult())
        assert found == pytest.approx(clearance, abs=EXTERNAL_TOL)


def test_capsule_clearance_matches_coal():
    coal = pytest.importorskip("coal")

    def obj(c: SSL):
        rotation, centre, length = _capsule_pose(c.a, c.b)
        return coal.CollisionObject(
            coal.Capsule(c.radius, length), coal.Transform3s(rotation, centre)
        )

    for first, second, clearance in _separated_capsule_pairs(200):
        found = coal.distance(
            obj(first), obj(second), coal.DistanceRequest(), coal.DistanceResult()
        )
        assert found == pytest.approx(clearance, abs=EXTERNAL_TOL)
