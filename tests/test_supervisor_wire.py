"""The planning process's messages: every result and job crosses with its values, and a result's
stop is read only when something reads it."""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safestop.supervisor.causes import NO_REASON, StopCause, StopReason
from safestop.supervisor.planning import PlannedStop
from safestop.supervisor.stop_schedule import ScheduledStop
from safestop.supervisor.wire import (
    ReceivedPlan,
    ResultDecoder,
    ResultEncoder,
    decode_message,
    encode_cancel,
    encode_jobs,
    shared_table,
)
from safestop.timing.laws import NominalLaw, ResumeLaw


@dataclasses.dataclass(frozen=True)
class _Stop:
    """A stand-in for a planned stop: something both sides hold (``path``) and its own numbers."""

    path: object
    t_s: float
    q: np.ndarray

    def __eq__(self, other):
        return self.path is other.path and self.t_s == other.t_s and np.array_equal(self.q, other.q)


@dataclasses.dataclass(frozen=True)
class _Fallback:
    stop: _Stop
    kind: str


PATH = object()
TABLE = shared_table((PATH,))
IDS = {id(o): k for k, o in enumerate(TABLE)}
FLOATS = st.floats(allow_nan=False) | st.sampled_from([math.inf, -math.inf, 0.0, -0.0])


@st.composite
def _results(draw):
    """A ScheduledStop as the planner makes one: mostly planned, sometimes with a solver fault, a
    fallback, other fallback counts, or no plan (an error)."""
    f = lambda: draw(FLOATS)  # noqa: E731
    counts = {"braking": draw(st.integers(0, 3)), "joint_brake": draw(st.integers(0, 2)), "none": 0}
    counters = {"n_flagged": draw(st.integers(0, 10**6)), "n_fallbacks": draw(st.integers(0, 9)),
                "n_solver_faults": draw(st.integers(0, 9)), "fallback_counts": counts,
                "n_dense_checks": draw(st.integers(0, 10**9)), "verify_seconds": f()}
    gen, index = draw(st.integers(0, 2**40)), draw(st.integers(0, 2**40))
    s_s = np.array(draw(st.lists(FLOATS, max_size=12)))
    if draw(st.integers(0, 9)) == 0:
        error = StopReason(draw(st.sampled_from(list(StopCause)[1:])), draw(st.text(max_size=20)))
        return ScheduledStop(gen, index, f(), f(), f(), f(), None, None, f(), error, counters=counters)
    stop = _Stop(PATH, f(), np.array(draw(st.lists(FLOATS, max_size=7))))
    fault = draw(st.sampled_from([NO_REASON, StopReason(), StopReason(StopCause.INTERNAL_ERROR, "solver")]))
    fallback = draw(st.sampled_from([None, _Fallback(_Stop(PATH, 0.3, np.zeros(2)), "braking")]))
    plan = PlannedStop(None, stop, f(), f(), draw(st.booleans()), fault, fallback, draw(st.booleans()), f(), f(),
                       draw(st.booleans()), f())
    return ScheduledStop(gen, index, f(), f(), f(), f(), plan, s_s, f(), StopReason(), draw(st.booleans()),
                         counters)


def _same(a, b) -> bool:
    """Equal values (NaN equal to NaN), arrays by value."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (type(a) is type(b) and a.dtype == b.dtype and a.shape == b.shape
                and np.array_equal(a, b, equal_nan=True))
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        return all(_same(getattr(a, x.name), getattr(b, x.name)) for x in dataclasses.fields(a))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return a == b


@settings(max_examples=150, deadline=None)
@given(results=st.lists(_results(), min_size=1, max_size=8))
def test_every_result_crosses_with_its_values_in_a_sequence(results):
    # The fallback counts travel only when they change: a sequence checks they are right anyway.
    enc, dec = ResultEncoder(IDS), ResultDecoder(TABLE)
    for r in results:
        back = dec.decode(enc.encode(r))
        assert _same(back, r)
        if r.plan is not None:
            assert back.plan.stop.path is PATH  # shared objects are referred to, not copied
            assert type(back.plan.t_s) is float and type(back.generation) is int


def test_a_planned_stop_is_read_only_when_read():
    r = ScheduledStop(3, 7, 0.5, 0.2, 0.1, 0.0,
                      PlannedStop(None, _Stop(PATH, 0.4, np.ones(3)), 0.4, 0.39, False, NO_REASON, None, True, 0.01,
                                  0.39, False, 1e-4),
                      np.array([0.1, 0.2]), 1e-3, StopReason(), False,
                      {"n_flagged": 0, "n_fallbacks": 0, "n_solver_faults": 0,
                       "fallback_counts": {"braking": 0, "joint_brake": 0, "none": 0}, "n_dense_checks": 5,
                       "verify_seconds": 0.25})
    back = ResultDecoder(TABLE).decode(ResultEncoder(IDS).encode(r))
    assert isinstance(back.plan, ReceivedPlan) and isinstance(back.plan, PlannedStop)
    assert "_blob" in vars(back.plan) and "_stop" not in vars(back.plan)
    assert back.plan.t_s == 0.4 and back.stopping_distance.flags.writeable
    assert back.plan.stop == r.plan.stop and "_blob" not in vars(back.plan)
    assert back.plan.stop is back.plan.stop  # read once
    # It is equal to the plan it was sent as, replaces fields as a dataclass, and pickles as one.
    assert back.plan == r.plan and r.plan == back.plan
    assert dataclasses.replace(back.plan, t_s=0.5).t_s == 0.5
    again = pickle.loads(pickle.dumps(back.plan))
    assert type(again) is PlannedStop and again.t_s == 0.4 and np.array_equal(again.stop.q, r.plan.stop.q)


LAWS = [None, "a law", NominalLaw(0.25, 0.1, 0.2), ResumeLaw(-1.5, 0.3, 0.2, 0.5), ResumeLaw(0.0, 1.0, 0.0, 1e-9)]


@pytest.mark.parametrize("law", LAWS, ids=lambda x: type(x).__name__)
@given(jobs=st.lists(st.tuples(st.integers(0, 2**62), st.integers(0, 2**62), FLOATS), max_size=5))
def test_jobs_cross_as_numbers_and_a_law_with_them(jobs, law):
    msg = [(g, j, b, law if k == 0 else None) for k, (g, j, b) in enumerate(jobs)]
    data = encode_jobs(msg)
    back = decode_message(data)
    assert back == msg
    if jobs and isinstance(law, (NominalLaw, ResumeLaw)):
        assert type(back[0][3]) is type(law) and data[:1] == b"L"  # as numbers, not pickled
    # A law on a later job too: pickled, whatever the laws.
    if len(jobs) > 1:
        twice = [*msg[:-1], (*msg[-1][:3], NominalLaw(0.0, 0.5, 0.1))]
        assert decode_message(encode_jobs(twice)) == twice


@given(generation=st.integers(0, 2**63 - 1))
def test_a_cancellation_crosses_as_its_generation(generation):
    back = decode_message(encode_cancel(generation))
    assert back == generation and type(back) is int


def test_the_end_crosses_as_none():
    assert decode_message(pickle.dumps(None)) is None
