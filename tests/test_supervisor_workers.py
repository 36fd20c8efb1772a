"""The planning process's hand-over: what crosses the pipe, and that every result arrives once."""

from __future__ import annotations

import io
import multiprocessing
import time

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from safestop.supervisor.causes import StopCause, StopReason
from safestop.supervisor.stop_schedule import PlanJob, ScheduledStop
from safestop.supervisor.wire import SharedPickler, SharedUnpickler, shared_table
from safestop.supervisor.workers import ProcessWorker, _Ring

DTYPES = st.sampled_from([np.float64, np.int64, np.bool_, np.float32, np.dtype(">f8"), np.complex128])


def _round_trip(obj, shared=()):
    table = shared_table(shared)
    buf = io.BytesIO()
    SharedPickler(buf, {id(o): k for k, o in enumerate(table)}).dump(obj)
    return SharedUnpickler(io.BytesIO(buf.getvalue()), table).load()


@settings(max_examples=60, deadline=None)
@given(a=hnp.arrays(DTYPES, hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4)),
       fortran=st.booleans())
def test_an_array_crosses_with_its_values_dtype_and_shape_and_can_be_written(a, fortran):
    if fortran:
        a = np.asfortranarray(a)
    b = _round_trip({"x": a, "again": a})
    assert b["x"].dtype == a.dtype and b["x"].shape == a.shape
    assert np.array_equal(b["x"], a, equal_nan=a.dtype.kind in "fc")
    assert b["again"] is b["x"]  # one array referred to twice stays one array
    assert b["x"].flags.writeable
    if b["x"].size:
        b["x"].flat[0] = b["x"].flat[-1]  # its own buffer


def test_an_array_made_by_compiled_code_crosses_as_float64():
    # A dtype equal to float64 but another instance (as compiled code's arrays have) is sent by index.
    a = np.frombuffer(np.arange(6.0).tobytes(), dtype=np.dtype("<f8")).reshape(2, 3)
    b = _round_trip(a)
    assert b.dtype == np.float64 and np.array_equal(a, b)


def test_stop_causes_cross_as_the_same_members_and_shared_objects_are_not_copied():
    shared = (object(), np.zeros(3))
    cause = list(StopCause)[-1]
    reason = StopReason(cause, "detail")
    back = _round_trip((reason, StopCause.NONE, shared[0], shared[1]), shared)
    assert back[0] == reason and back[0].cause is cause
    assert back[1] is StopCause.NONE
    assert back[2] is shared[0] and back[3] is shared[1]


def _plan(job: PlanJob) -> ScheduledStop:
    time.sleep(0.001)  # a planning that takes a while
    # Each job reaches the child with its generation's law (sent with the generation's first job).
    error = StopReason() if job.law == f"law {job.generation}" else StopReason(list(StopCause)[-1], str(job.law))
    return ScheduledStop(job.generation, job.index, job.brake_time, 0.1 * job.index, 0.0, 0.0, None,
                         np.full(3, float(job.index)), 0.001, error, counters={"n": job.index})


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="the process worker forks")
@pytest.mark.parametrize("ring", [True, False], ids=["shared memory", "pipes"])
def test_the_process_worker_delivers_every_result_once_in_order_and_drops_cancelled_ones(ring):
    w = ProcessWorker(ring=ring)
    w.bind(_plan)
    try:
        w.start()
        w.submit([PlanJob(1, j, "law 1", 0.01 * j) for j in range(5)])
        w.cancel_before(2)  # generation 1 is cancelled: at most the job being planned comes back, and is dropped
        w.submit([PlanJob(2, j, "law 2", 0.01 * j) for j in range(8)])
        got = []
        deadline = time.monotonic() + 20.0
        while len(got) < 8 and time.monotonic() < deadline:
            got += w.poll()  # (one result per call at most)
            time.sleep(0.0005)
        time.sleep(0.05)
        got += w.poll() + w.poll()
        assert [(e.generation, e.index) for e in got] == [(2, j) for j in range(8)]
        assert all(np.array_equal(e.stopping_distance, np.full(3, float(e.index))) for e in got)
        assert all(not e.error for e in got), [e.error for e in got]
        assert w.poll() == []
    finally:
        w.close()


@settings(max_examples=80, deadline=None)
@example(ops=[193, None, 89, 193, 0])  # a wrap's gap still held when the next message is refused
@given(ops=st.lists(st.one_of(st.integers(0, 200), st.none()), max_size=120))
def test_the_ring_gives_back_every_message_it_took_in_order_and_refuses_only_when_full(ops):
    ring = _Ring(512)
    model: list[bytes] = []
    k = 0
    for op in ops:
        if op is None:  # get
            got = ring.get()
            assert got == (model.pop(0) if model else None)
        else:
            data = bytes([k % 251]) * op
            k += 1
            needs = [8 + (len(m) + 7) // 8 * 8 for m in model]
            need = 8 + (op + 7) // 8 * 8
            if ring.put(data):
                model.append(data)
            else:  # refused only for want of room: the bytes held, this message, and the one gap
                # a wrap may leave at the buffer's end (shorter than the message that wrapped)
                assert sum(needs) + need + max([*needs, need]) > 512
    while model:
        assert ring.get() == model.pop(0)
    assert ring.get() is None


def test_the_ring_refuses_a_message_larger_than_half_of_it():
    with pytest.raises(ValueError, match="does not fit"):
        _Ring(256).put(bytes(200))


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="the process worker forks")
def test_a_dropped_supervisor_does_not_wait_for_its_planning_process():
    # The child is stopped (SIGSTOP), so it cannot end: close() waits 2 s for it, then ends it.
    # A supervisor dropped without close() is finalized by a collection, which may run inside
    # another supervisor's cycle: that must tell the child to end and return at once.
    import gc
    import os
    import signal

    from safestop.factory import make_supervisor
    from safestop.paths.quintic_path import QuinticPath
    from safestop.robot.panda import PANDA_READY, build_panda

    robot = build_panda()

    def supervisor():
        return make_supervisor(robot, QuinticPath(np.array([PANDA_READY, PANDA_READY + 0.05])), duration=1.0,
                               worker="process")

    sup = supervisor()
    child = sup._ahead.worker._proc
    os.kill(child.pid, signal.SIGSTOP)
    try:
        t0 = time.perf_counter()
        gc.collect()  # what a collection costs a loaded test process without the supervisor's end
        base = time.perf_counter() - t0
        t0 = time.perf_counter()
        del sup
        gc.collect()
        dropped = time.perf_counter() - t0
    finally:
        os.kill(child.pid, signal.SIGCONT)
    child.join(timeout=5.0)
    # (waiting for the stopped child would take 2 s more than the collection)
    assert dropped < base + 1.0 and not child.is_alive()  # it took the message and ended on its own
    sup = supervisor()
    child = sup._ahead.worker._proc
    os.kill(child.pid, signal.SIGSTOP)
    try:
        t0 = time.perf_counter()
        sup.close()  # waits, then ends the child that does not end
        closed = time.perf_counter() - t0
    finally:
        os.kill(child.pid, signal.SIGCONT)
    child.join(timeout=5.0)  # (its SIGTERM is delivered once it runs again)
    assert closed >= 1.9 and not child.is_alive()
