"""The chain kernels' vectorisable sine and cosine against NumPy's (the C library's)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safestop.robot.chain import SerialChain
from safestop.robot.trig import REDUCTION_LIMIT, sincos

numba = pytest.importorskip("numba")


@numba.njit
def _many(x, s, c):
    for k in range(x.shape[0]):
        s[k], c[k] = sincos(x[k])


def _ulps(ours: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """|ours - ref| in units in the last place of ref (of the smallest normal near zero)."""
    return np.abs(ours - ref) / np.spacing(np.maximum(np.abs(ref), np.finfo(float).tiny))


def _angles(rng: np.random.Generator, bound: float) -> np.ndarray:
    """Uniform angles, and the doubles nearest the multiples of pi/2 and their neighbours
    (where sin or cos is near zero and the argument reduction cancels most)."""
    x = rng.uniform(-bound, bound, 200_000)
    k = np.arange(-int(bound / (np.pi / 2)), int(bound / (np.pi / 2)) + 1)
    near = k * (np.pi / 2)
    return np.concatenate([x, near, np.nextafter(near, np.inf), np.nextafter(near, -np.inf),
                           [0.0, -0.0, 1e-300, -5e-324, 1e-9, np.pi / 4, -np.pi / 4]])


@pytest.mark.parametrize("bound", [1e-3, np.pi, 10.0, 1e3, REDUCTION_LIMIT])
def test_sincos_is_within_one_ulp_of_the_c_library(bound):
    x = _angles(np.random.default_rng(7), bound)
    s = np.empty_like(x)
    c = np.empty_like(x)
    _many(x, s, c)
    assert _ulps(s, np.sin(x)).max() <= 1.0
    assert _ulps(c, np.cos(x)).max() <= 1.0
    # The exact values: sin 0 = 0 and cos 0 = 1; sin x = x for a tiny x.
    assert s[x.size - 7] == 0.0 and c[x.size - 7] == 1.0
    assert s[x.size - 5] == 1e-300 and c[x.size - 5] == 1.0


def test_sincos_compiled_equals_its_python_source_bit_for_bit():
    """No contraction into FMAs or other fast-math in the compiled version."""
    x = _angles(np.random.default_rng(8), 20.0)[::97]
    s = np.empty_like(x)
    c = np.empty_like(x)
    _many(x, s, c)
    py = np.array([sincos.py_func(v) for v in x])
    assert np.array_equal(py[:, 0], s)
    assert np.array_equal(py[:, 1], c)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.sampled_from([1e7, -3e9, 1e300, np.inf, -np.inf, np.nan]), min_size=1, max_size=3),
       st.integers(0, 6), st.integers(1, 30), st.integers(0, 2**32 - 1))
def test_rnea_hands_the_angles_it_cannot_reduce_to_the_c_library(panda, big, joint, n_t, seed):
    """Angles beyond REDUCTION_LIMIT, infinities and NaN, in any place of a chunk: the kernel's
    torques are Pinocchio's (whose rotations use the C library's sin and cos), NaN where its are."""
    chain = SerialChain.from_robot(panda)
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2.0, 2.0, (n_t, 7))
    qd = rng.uniform(-1.0, 1.0, (n_t, 7))
    qdd = rng.uniform(-1.0, 1.0, (n_t, 7))
    q[rng.integers(0, n_t, len(big)), joint] = big
    out = chain.rnea(q, qd, qdd, friction=False, vector_trig=True)
    data = panda.pin_model.createData()
    ref = np.array([pin.rnea(panda.pin_model, data, a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])
    finite = np.all(np.isfinite(ref), axis=1)
    np.testing.assert_allclose(out[finite], ref[finite], rtol=1e-10, atol=1e-9)
    assert not np.any(np.all(np.isfinite(out[~finite]), axis=1))


@pytest.mark.parametrize("seed", [0, 1])
def test_the_kernels_with_the_vectorised_sine_agree_with_pinocchio(panda, seed):
    """RNEA and point kinematics with ``vector_trig=True``, over batches that end inside a chunk,
    against Pinocchio (whose rotations use the C library's sine and cosine) to rounding."""
    chain = SerialChain.from_robot(panda)
    rng = np.random.default_rng(seed)
    lim = panda.limits
    n_t = 301
    q = rng.uniform(lim.q_min, lim.q_max, (n_t, panda.nq))
    qd = rng.uniform(-lim.qd_max, lim.qd_max, (n_t, panda.nq))
    qdd = rng.uniform(-lim.qdd_max, lim.qdd_max, (n_t, panda.nq))
    model = panda.pin_model
    data = model.createData()
    ref = np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])
    np.testing.assert_allclose(chain.rnea(q, qd, qdd, friction=False, vector_trig=True), ref, rtol=1e-10, atol=1e-9)
    pos, vel = chain.point_kinematics(q, qd, vector_trig=True)
    pos_lib, vel_lib = chain.point_kinematics(q, qd)
    np.testing.assert_allclose(pos, pos_lib, rtol=0, atol=1e-14)
    np.testing.assert_allclose(vel, vel_lib, rtol=0, atol=1e-13)
    assert not np.array_equal(pos, pos_lib)  # the two sines really differ somewhere
