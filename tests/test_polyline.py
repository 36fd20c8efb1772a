"""Distance to a sampled curve: the compiled scan against SciPy's k-d tree and the definition."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safestop.geometry import polyline
from safestop.geometry.polyline import distance_to_polyline, distance_to_polyline_reference

needs_numba = pytest.mark.skipif(polyline._kernel is None, reason="needs Numba")


def _brute_force(x: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance from each row of x to every chord of the polyline (the definition)."""
    a, b = poly[:-1], poly[1:]
    ab = b - a
    t = np.clip(((x[:, None] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0.0, 1.0)
    return np.linalg.norm(x[:, None] - (a + t[..., None] * ab), axis=-1).min(axis=1)


def _nearest_vertex(x: np.ndarray, poly: np.ndarray) -> np.ndarray:
    return np.linalg.norm(x[:, None] - poly[None], axis=-1).min(axis=1)


def _curve(seed: int, d: int, n: int, loops: float) -> np.ndarray:
    """A smooth curve that winds back near itself ``loops`` times (the case the scan's jumps
    must not get wrong)."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, n)
    freq = rng.uniform(0.5, 2.0, size=d) * loops
    phase = rng.uniform(0, 2 * np.pi, size=d)
    return np.sin(2 * np.pi * freq * s[:, None] + phase)


@pytest.mark.parametrize("fn", [distance_to_polyline, distance_to_polyline_reference])
@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.floats(1e-4, 0.05))
def test_the_distance_equals_the_chord_distance_near_a_smooth_curve(fn, seed, offset):
    rng = np.random.default_rng(seed)
    poly = _curve(seed, 7, 1001, 1.0)
    # Points a little off the curve, as a stop is off its path.
    x = poly[rng.integers(0, 1001, 50)] + offset * rng.standard_normal((50, 7))
    got = fn(x, poly)
    ref = _brute_force(x, poly)
    assert np.all(got >= ref - 1e-12)
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12)


@needs_numba
@settings(max_examples=80, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([3, 7]), st.integers(2, 1500), st.floats(0.2, 8.0),
       st.floats(1e-6, 2.0))
def test_the_compiled_scan_finds_the_k_d_trees_distance(seed, d, n, loops, spread):
    """Same nearest vertex as the tree, so the same measure to rounding: also for curves that come
    back near themselves, points far off the curve, and consecutive points far apart."""
    rng = np.random.default_rng(seed + 1)
    poly = _curve(seed, d, n, loops)
    x = poly[rng.integers(0, n, 40)] + spread * rng.standard_normal((40, d))
    got = distance_to_polyline(x, poly)
    np.testing.assert_allclose(got, distance_to_polyline_reference(x, poly), rtol=0, atol=1e-12)
    assert np.all(got <= _nearest_vertex(x, poly) + 1e-12)


@pytest.mark.parametrize("fn", [distance_to_polyline, distance_to_polyline_reference])
def test_a_point_on_a_vertex_or_beside_a_chord_gets_its_distance(fn):
    poly = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 2.0, 0.0]])
    x = np.array([[1.0, 0.0, 0.0], [0.6, 0.3, 0.0], [1.5, 1.9, 0.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    np.testing.assert_allclose(fn(x, poly), [0.0, 0.3, 0.5, 0.0, 1.0], atol=1e-15)


@pytest.mark.parametrize("fn", [distance_to_polyline, distance_to_polyline_reference])
@pytest.mark.parametrize(("x", "poly", "match"), [
    (np.zeros((3, 2)), np.zeros((5, 3)), r"shapes \(3, 2\) and \(5, 3\)"),
    (np.zeros((3, 3)), np.zeros((1, 3)), "at least 2 vertices, got 1"),
    (np.full((3, 3), np.nan), np.zeros((4, 3)), "finite"),
])
def test_bad_input_names_the_problem(fn, x, poly, match):
    with pytest.raises(ValueError, match=match):
        fn(x, poly)
