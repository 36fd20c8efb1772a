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
