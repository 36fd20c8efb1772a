"""Sine and cosine that a compiled loop over states can vectorise.

The chain kernels (:mod:`safestop.robot.kernels`) rotate every joint of every state of a batch,
and a call of the C library's ``sincos`` per joint and state was the largest single item of an
approach-(2) cycle after the RNEA itself (15-18 % of its ``perf`` samples): a library call in a
loop keeps LLVM from vectorising that loop. With ``vector_trig=True``
(:meth:`~safestop.robot.chain.SerialChain.rnea`, ``kernels.SINCOS_VECTOR``) the kernels use
:func:`sincos` instead; the package's own simulations keep the C library's, whose rounding their
stored results depend on (docs/performance.md), and use :func:`sincos` only to screen approach
(2)'s feasibility tests, keeping the C library's values. :func:`sincos` is the same computation written in
arithmetic that LLVM can vectorise: the argument reduction of fdlibm's ``__ieee754_rem_pio2``
(x - n pi/2 in three Cody-Waite steps, each product exact) and fdlibm's kernels ``__kernel_sin``
and ``__kernel_cos`` on [-pi/4, pi/4] (FreeBSD ``k_sin.c``, ``k_cos.c``, < 1 ulp each). It is
not bit for bit the C library's (which rounds correctly in more cases): the two agree to 1 ulp
of the result (tested against NumPy's ``sin`` and ``cos``). Arguments with
``|x| > REDUCTION_LIMIT``, and NaN and infinities, are left to ``math.sin`` / ``math.cos`` by
:func:`sincos_rows` (the three-step reduction is exact only while ``n`` has at most 20 bits).
"""

from __future__ import annotations

import math

import safestop.numba_support  # noqa: F401  (the kernel cache follows this module)

try:  # compiled whenever the chain kernels are (kernels.py decides the same way)
    from numba import njit as _njit
except ImportError:  # pragma: no cover - exercised without numba
    _njit = None

#: Largest |x| the vectorised reduction takes: n = round(x 2/pi) then fits in 20 bits, so that
#: n times each 33-bit part of pi/2 is exact (fdlibm's "medium" case). A joint angle is far below.
REDUCTION_LIMIT = 2.0**19 * math.pi / 2

_INV_PIO2 = 6.36619772367581382433e-01  # 2/pi
_PIO2_1 = 1.57079632673412561417e00  # first 33 bits of pi/2
_PIO2_1T = 6.07710050650619224932e-11  # pi/2 - _PIO2_1
_PIO2_2 = 6.07710050630396597660e-11  # second 33 bits of pi/2
_PIO2_2T = 2.02226624879595063154e-21  # pi/2 - (_PIO2_1 + _PIO2_2)
_PIO2_3 = 2.02226624871116645580e-21  # third 33 bits of pi/2
_PIO2_3T = 8.47842766036889956997e-32  # pi/2 - (_PIO2_1 + _PIO2_2 + _PIO2_3)

_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10

_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11


def sincos(x: float) -> tuple[float, float]:
    """(sin x, cos x) for finite |x| <= :data:`REDUCTION_LIMIT`, within 1 ulp of each.

    Branch-free, so that a loop over states around it vectorises; outside that range the result
    is meaningless (:func:`sincos_rows` sends such arguments to the C library instead).
    """
    fn = math.floor(x * _INV_PIO2 + 0.5)
    # y0 + y1 = x - fn pi/2 to about 2^-150 absolute: three steps of fdlibm's reduction, done
    # unconditionally (fdlibm takes the second and third only after a large cancellation).
    # (fdlibm's first step alone would subtract fn _PIO2_1T; _PIO2_1T = _PIO2_2 + _PIO2_2T.)
    r = x - fn * _PIO2_1
    t = r
    w = fn * _PIO2_2
    r = t - w
    w = fn * _PIO2_2T - ((t - r) - w)
    t = r
    w = fn * _PIO2_3
    r = t - w
    w = fn * _PIO2_3T - ((t - r) - w)
    y0 = r - w
    y1 = (r - y0) - w
    # __kernel_sin(y0, y1, 1) and __kernel_cos(y0, y1).
    z = y0 * y0
    v = z * y0
    p = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    ks = y0 - ((z * (0.5 * y1 - v * p) - y1) - v * _S1)
    zz = z * z
    p = z * (_C1 + z * (_C2 + z * _C3)) + zz * zz * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    kc = w + (((1.0 - w) - hz) + (z * p - y0 * y1))
    # Quadrant fn mod 4: sin = ks, kc, -ks, -kc; cos = kc, -ks, -kc, ks.
    quadrant = fn - 4.0 * math.floor(0.25 * fn)
    odd = quadrant == 1.0 or quadrant == 3.0
    s = kc if odd else ks
    c = ks if odd else kc
    if quadrant >= 2.0:
        s = -s
    if quadrant == 1.0 or quadrant == 2.0:
        c = -c
    return s, c


if _njit is not None:
    sincos = _njit(cache=True, fastmath=False, nogil=True, inline="always")(sincos)
