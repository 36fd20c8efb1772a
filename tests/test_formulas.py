"""The shared formulas give the same doubles compiled and in Python.

The supervisor's Python objects call the Python form of each formula
(:func:`safestop.numba_support.plain`) and the compiled cycle its Numba compilation; the two
paths of a simulation agree bit for bit only if the two forms do. Checked here on random
inputs (hypothesis), against each other and against the Python objects that call them.
"""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from safestop.numba_support import optional_njit, plain
from safestop.separation.protective_distance import SPEED_CONSTANT, SPEED_ISO13855, human_separation, zone_radius
from safestop.supervisor import cycle
from safestop.timing import laws

pytestmark = pytest.mark.skipif(optional_njit() is None, reason="compares the compiled forms with Numba")

x = st.floats(-10.0, 10.0, allow_nan=False)
pos = st.floats(1e-3, 5.0, allow_nan=False)


def _bits(v) -> tuple:
    vals = v if isinstance(v, tuple) else (v,)
    return tuple(struct.pack("<d", float(a)) if not (isinstance(a, float) and math.isnan(a)) else b"nan" for a in vals)


def _same(f, *args) -> None:
    assert _bits(f(*args)) == _bits(plain(f)(*args)), (f, args)


@settings(max_examples=200, deadline=None)
@given(x, x, x, pos, x)
def test_the_law_states_are_the_same_compiled_and_in_python(t0, g0, rate, blend, t):
    _same(laws.nominal_state, t0, g0, rate, t)
    _same(laws.resume_state, t0, g0, abs(rate), blend, t)
    assert _bits(laws.ResumeLaw(t0, g0, abs(rate), blend).state(t)) == _bits(laws.resume_state(t0, g0, abs(rate),
                                                                                                 blend, t))


@settings(max_examples=200, deadline=None)
@given(x, x, x, x, pos, x)
def test_the_cubic_stop_is_the_same_compiled_and_in_python(t0, g0, gd0, gdd0, ts, t):
    k = laws.cubic_k(gd0, gdd0, ts)
    _same(laws.cubic_k, gd0, gdd0, ts)
    _same(laws.cubic_gamma_end, g0, gd0, gdd0, ts, k)
    _same(laws.cubic_state, t0, g0, gd0, gdd0, ts, k, t)
    _same(laws.cubic_reversal_gamma, t0, g0, gd0, gdd0, ts, k)
    law = laws.CubicStopLaw(t0, g0, gd0, gdd0, ts)
    assert _bits(law.state(t)) == _bits(laws.cubic_state(t0, g0, gd0, gdd0, ts, k, t))
    assert _bits(law.gamma_end) == _bits(laws.cubic_gamma_end(g0, gd0, gdd0, ts, k))


@settings(max_examples=200, deadline=None)
@given(x, x, x, x, x, x, pos, pos, st.integers(0, 5), x, x)
def test_the_supervisor_formulas_are_the_same_compiled_and_in_python(t, t2, ts2, t1, ts1, tp, dt, v, state, a, b):
    _same(cycle.warm_start_hint, t, t2, ts2, t1, ts1, tp, dt)
    _same(cycle.warm_start_hint, t, t - 2 * dt, ts2, t - dt, ts1, tp, dt)  # the extrapolating branch
    assert cycle.top_of_cycle(state, t, a, b, t1, 1e-9) == plain(cycle.top_of_cycle)(state, t, a, b, t1, 1e-9)
    assert cycle.is_danger(a) == plain(cycle.is_danger)(a)
    assert cycle.resume_clear(a < 0.0, a, abs(b)) == plain(cycle.resume_clear)(a < 0.0, a, abs(b))
    _same(zone_radius, abs(a), abs(b), abs(t1), abs(t2))
    for model in (SPEED_CONSTANT, SPEED_ISO13855):
        _same(human_separation, v, abs(a), abs(b), abs(t), ts1, model)


def test_the_transitions_at_the_top_of_a_cycle():
    top = plain(cycle.top_of_cycle)
    inf = math.inf
    assert top(cycle.REACTING, 1.0, 1.0, 2.0, inf, 1e-9) == cycle.STOPPING
    assert top(cycle.REACTING, 2.0, 1.0, 2.0, inf, 1e-9) == cycle.STOPPED  # both in one cycle
    assert top(cycle.REACTING, 1.0 - 1e-6, 1.0, 2.0, inf, 1e-9) == cycle.REACTING
    assert top(cycle.STOPPING, 2.0 - 1e-10, 1.0, 2.0, inf, 1e-9) == cycle.STOPPED  # eps early
    assert top(cycle.RESUMING, 3.0, 1.0, 2.0, 3.0, 1e-9) == cycle.MOVING
    for state in (cycle.MOVING, cycle.STOPPED, cycle.DONE):
        assert top(state, 10.0, 1.0, 2.0, 3.0, 1e-9) == state  # those change only on a decision


def test_the_state_codes_are_the_order_of_the_state_enumeration():
    from safestop.supervisor.supervisor import STATE_CODES, State

    assert [STATE_CODES[s] for s in (State.MOVING, State.REACTING, State.STOPPING, State.STOPPED, State.RESUMING,
                                     State.DONE)] == [cycle.MOVING, cycle.REACTING, cycle.STOPPING, cycle.STOPPED,
                                                      cycle.RESUMING, cycle.DONE]


steps = st.integers(1, 8).flatmap(lambda n: st.tuples(
    st.lists(st.floats(1e-4, 0.05), min_size=n, max_size=n), *(st.lists(x, min_size=n, max_size=n) for _ in range(4))))


@settings(max_examples=300, deadline=None)
@given(steps, x, st.one_of(st.floats(-0.5, 1.5), st.just(math.nan), st.just(0.0), st.just(1.0)))
# A speed of -0.0 at the start (found by CI): np.maximum(-0.0, 0.0) is +0.0.
@example(([0.03125] * 5, [0.0] * 5, [-0.0] + [0.0] * 4, [-1.0] + [0.0] * 4, [0.0] * 5), 0.0, 0.0)
def test_the_time_optimal_stop_is_the_same_compiled_in_python_and_dense(profile, t_start, u):
    """The stop's per-cycle state (one formula, compiled and in Python) and its dense numpy form
    (np.searchsorted: an independent search of the step) give the same doubles."""
    import numpy as np

    from safestop.stops.time_optimal import TimeOptimalStop, time_optimal_state

    dt, s, xs, a, j = (np.array(v) for v in profile)
    stop = TimeOptimalStop(None, t_start, s, xs, a, j, dt, "time_optimal")
    t = t_start + u * stop.t_s
    _same(time_optimal_state, stop.steps, stop.t_start, stop.t_s, t)
    dense = stop._path_state(np.array([t]))
    assert _bits(stop.path_state(t)) == _bits(tuple(float(d[0]) for d in dense))
