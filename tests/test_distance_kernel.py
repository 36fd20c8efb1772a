"""The compiled all-pairs distance equals the NumPy implementation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from safestop.geometry.distance_kernel import KERNEL_AVAILABLE, pairwise_distances
from safestop.geometry.segment_distance import pairwise_segment_distance

coords = arrays(np.float64, (4, 3), elements=st.floats(-3, 3, allow_nan=False))
hcoords = arrays(np.float64, (6, 3), elements=st.floats(-3, 3, allow_nan=False))


@pytest.mark.skipif(not KERNEL_AVAILABLE, reason="numba not installed")
@settings(max_examples=300, deadline=None)
@given(coords, coords, hcoords, hcoords, st.booleans())
def test_compiled_pairwise_distance_equals_numpy(a0, a1, b0, b1, degenerate):
    if degenerate:
        a1[0] = a0[0]
        b1[1] = b0[1]
        b0[2] = a0[1]
        b1[2] = a1[1]  # collinear with a robot segment
    ref = pairwise_segment_distance(a0, a1, b0, b1)[0]
    np.testing.assert_allclose(pairwise_distances(a0, a1, b0, b1), ref, rtol=1e-12, atol=1e-12)


points = arrays(np.float64, (9, 3), elements=st.floats(-3, 3, allow_nan=False))
offsets4 = arrays(np.float64, (4,), elements=st.floats(0, 1, allow_nan=False))
offsets6 = arrays(np.float64, (6,), elements=st.floats(0, 1, allow_nan=False))


@settings(max_examples=200, deadline=None)
@given(points, hcoords, hcoords, offsets4, offsets6)
def test_closest_pair_is_the_argmin_of_the_margin_matrix(pts, b0, b1, off_a, off_b):
    from safestop.geometry.distance_kernel import closest_pair

    idx = np.array([[0, 2], [2, 4], [4, 5], [6, 8]])
    m, k, j, d = closest_pair(pts, idx, b0, b1, off_a, off_b)
    ref_d = pairwise_segment_distance(pts[idx[:, 0]], pts[idx[:, 1]], b0, b1)[0]
    margin = ref_d - off_a[:, None] - off_b[None, :]
    np.testing.assert_allclose(m, margin.min(), rtol=1e-12, atol=1e-12)
    # The pair found has the smallest margin (ties may pick another pair of equal margin).
    np.testing.assert_allclose(margin[k, j], margin.min(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(d, ref_d[k, j], rtol=1e-12, atol=1e-12)
