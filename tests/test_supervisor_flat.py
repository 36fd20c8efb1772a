"""A planned stop crosses from the planning process as its attributes' bytes: read back, it is the
object unpickling would give, and what is not flat crosses pickled."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safestop.robot.chain import default_chain
from safestop.stops.constraints import constraint_set
from safestop.stops.planners import PathConsistentPlanner, QuinticPlanner, TimeOptimalPlanner
from safestop.supervisor import wire
from safestop.supervisor.causes import NO_REASON
from safestop.supervisor.flat import MAX_LAYOUTS, TAG_FLAT, TAG_LAYOUT, FlatDecoder, FlatEncoder
from safestop.supervisor.planning import PlannedStop
from safestop.supervisor.stop_schedule import ScheduledStop
from safestop.timing.laws import CubicStopLaw

SHARED = (object(), "a shared str")
IDS = {id(o): k for k, o in enumerate(SHARED)}


class _Thing:
    """An object of any attributes (set after construction, as unpickling sets them)."""


class _Slotted:
    __slots__ = ("x",)


class _OwnState:
    def __getstate__(self):
        return {"x": 1}


class _Base:
    __slots__ = ("hidden",)


class _SlotsInABase(_Base):
    """An instance with a ``__dict__`` too, but ``hidden`` is not in it."""


class _ADict(dict):
    """Its items are not in its ``__dict__``."""


def _same(a, b) -> bool:
    """The same value and type, arrays by dtype, shape and value, objects by their attributes."""
    if type(a) is not type(b):
        return False
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
    if isinstance(a, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if hasattr(a, "__dict__") and not isinstance(a, type):
        da, db = vars(a), vars(b)
        return da.keys() == db.keys() and all(_same(da[k], db[k]) for k in da)
    return a == b


def _cross(obj):
    enc, dec = FlatEncoder(IDS), FlatDecoder(SHARED)
    data = enc.encode(obj)
    assert data is not None, "not flat"
    return dec.decode(dec.learn(data))


ARRAYS = st.one_of(
    st.lists(st.floats(), max_size=9).map(lambda x: np.array(x, dtype=float)),
    st.lists(st.integers(-2**63, 2**63 - 1), max_size=9).map(lambda x: np.array(x, dtype=np.int64)),
    st.lists(st.booleans(), max_size=9).map(lambda x: np.array(x, dtype=bool)),
    st.tuples(st.integers(0, 3), st.integers(0, 3)).map(lambda s: np.arange(s[0] * s[1], dtype=float).reshape(s)),
    st.integers(1, 4).map(lambda n: np.ones((n, 5))[:, ::2]),  # (not contiguous)
)
LEAVES = st.one_of(
    st.floats(), st.integers(-2**63, 2**63 - 1), st.booleans(), st.none(), st.text(max_size=5),
    st.floats().map(np.float64), st.integers(-2**63, 2**63 - 1).map(np.int64), ARRAYS,
    st.sampled_from(SHARED),
)


def _thing(values: dict):
    obj = _Thing()
    obj.__dict__.update(values)
    return obj


THINGS = st.recursive(
    st.dictionaries(st.text("abcdefgh_", min_size=1, max_size=4), LEAVES, max_size=6).map(_thing),
    lambda inner: st.dictionaries(st.text("abcdefgh_", min_size=1, max_size=4), LEAVES | inner,
                                  max_size=6).map(_thing),
    max_leaves=12,
)


@settings(max_examples=300, deadline=None)
@given(obj=THINGS)
def test_a_flat_object_reads_back_as_unpickling_gives_it(obj):
    back = _cross(obj)
    assert _same(back, obj)
    assert _same(back, wire.loads(wire.dumps(obj, IDS), SHARED))  # the pickled path's object

    def arrays(o):
        for v in vars(o).values():
            if isinstance(v, np.ndarray):
                yield v
            elif isinstance(v, _Thing):
                yield from arrays(v)

    for a in arrays(back):  # what compiled code takes as it takes an unpickled array
        assert a.flags.writeable and a.flags.aligned and a.flags.c_contiguous
    for k, v in vars(obj).items():
        if any(v is s for s in SHARED):
            assert vars(back)[k] is v  # referred to, not copied


@settings(max_examples=100, deadline=None)
@given(objs=st.lists(THINGS, min_size=1, max_size=6), read=st.lists(st.booleans(), min_size=6, max_size=6))
def test_a_layout_crosses_once_and_is_learnt_whether_or_not_its_object_is_read(objs, read):
    enc, dec = FlatEncoder(IDS), FlatDecoder(SHARED)
    blobs = []
    for obj in objs:
        first = enc.encode(obj)
        again = enc.encode(obj)
        assert again[:1] == TAG_FLAT  # its layout is known now
        blob = dec.learn(first)
        assert blob == again and dec.learn(again) == again
        blobs.append(blob)
    # Read later, some of them, the last first: each is its object.
    for obj, blob, r in reversed(list(zip(objs, blobs, read))):
        if r:
            assert _same(dec.decode(blob), obj)


@pytest.mark.parametrize("attr", [[1.0], {"a": 1}, (1, 2), np.zeros(2, dtype=np.float32), 2**70, _Slotted(),
                                  _OwnState(), np.array([object()])],
                         ids=["list", "dict", "tuple", "float32", "big int", "slots", "own state", "object array"])
def test_an_object_that_is_not_flat_crosses_pickled(attr):
    obj = _thing({"t_s": 0.4, "x": attr})
    assert FlatEncoder(IDS).encode(obj) is None
    assert FlatEncoder(IDS).encode(_Slotted()) is None and FlatEncoder(IDS).encode(_OwnState()) is None


def test_an_object_whose_state_is_not_all_in_its_dict_crosses_pickled():
    a, b = _SlotsInABase(), _ADict(k=1.0)
    a.hidden, a.x, b.x = 1.0, 2.0, 3.0
    for obj in (a, b):
        assert FlatEncoder(IDS).encode(obj) is None
        assert FlatEncoder(IDS).encode(_thing({"inner": obj})) is None


def test_an_array_held_twice_crosses_pickled():
    # Unpickling gives one array for both attributes; two reads would give two.
    a = np.ones(3)
    assert FlatEncoder(IDS).encode(_thing({"a": a, "b": a})) is None
    assert FlatEncoder(IDS).encode(_thing({"a": a, "inner": _thing({"b": a})})) is None
    assert FlatEncoder(IDS).encode(_thing({"a": a, "b": a.copy()})) is not None


def test_past_the_largest_number_of_layouts_objects_cross_pickled():
    enc = FlatEncoder(IDS)
    for k in range(MAX_LAYOUTS):
        assert enc.encode(_thing({f"x{k}": 1.0}))[:1] == TAG_LAYOUT  # (each a new layout)
    assert enc.encode(_thing({"one_too_many": 1.0})) is None
    assert enc.encode(_thing({"x3": 2.0}))[:1] == TAG_FLAT  # (a known layout still crosses)


def test_an_object_of_a_layout_never_sent_is_an_error_that_names_it():
    enc = FlatEncoder(IDS)
    enc.encode(_thing({"x": 1.0}))
    with pytest.raises(ValueError, match="layout 0 was never sent"):
        FlatDecoder(SHARED).decode(enc.encode(_thing({"x": 2.0})))


# --- the planned stops ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def planners(panda, path_dynamics):
    cs = constraint_set("paper", panda)
    chain = default_chain(panda)
    return {"path_consistent": PathConsistentPlanner(path_dynamics, cs),
            "quintic": QuinticPlanner(path_dynamics, cs, chain=chain),
            "time_optimal": TimeOptimalPlanner(path_dynamics, cs)}


@pytest.mark.parametrize("approach", ["path_consistent", "quintic", "time_optimal"])
def test_each_approachs_stop_crosses_flat_and_moves_as_the_one_planned(planners, approach):
    pl = planners[approach]
    pd = pl.pd
    problem = pl.problem(0.3, 0.4, 0.5, 0.1)
    t_s, ok, _ = problem.first_feasible(np.linspace(0.05, 1.0, 60), 1e-4)
    assert ok
    stop = problem.stop(t_s)
    stop.stopping_distance()  # (what the planning process computes, cached on the stop, crosses too)
    shared = (pd, pd.path, pd.robot, getattr(pl, "chain", None), pl, pl.constraints)
    table = wire.shared_table(shared)
    ids = {id(o): k for k, o in enumerate(table)}
    plan = PlannedStop(None, stop, stop.t_s, stop.t_s, False, NO_REASON, None, True, 0.0, stop.t_s, False,
                       1e-3)
    r = ScheduledStop(1, 2, 0.3, 0.4, 0.5, 0.1, plan, np.asarray(stop.stopping_distance(), dtype=float), 1e-3,
                      NO_REASON, False, {"n_flagged": 0, "n_fallbacks": 0, "n_solver_faults": 0,
                                              "fallback_counts": {}, "n_dense_checks": 1, "verify_seconds": 0.0})
    data = wire.ResultEncoder(ids).encode(r)
    back = wire.ResultDecoder(table).decode(data)
    assert vars(back.plan)["_blob"][:1] == TAG_FLAT  # flat, not pickled
    got = back.plan.stop
    assert type(got) is type(stop) and _same(got, stop)
    assert got.pd is pd if hasattr(stop, "pd") else got.robot is pd.robot
    for t in np.linspace(stop.t_start, stop.t_start + stop.t_s, 23):
        assert all(np.array_equal(x, y) for x, y in zip(got.state_at(t), stop.state_at(t)))


def test_a_law_a_stop_holds_crosses_with_it():
    law = CubicStopLaw(0.3, 0.4, 0.5, 0.1, 0.35)
    back = _cross(_thing({"law": law, "t_s": law.t_s}))
    assert back.law == law and type(back.law) is CubicStopLaw
