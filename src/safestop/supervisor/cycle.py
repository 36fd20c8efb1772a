"""The supervisor's per-cycle decisions as formulas: one source for ``Supervisor`` and the compiled cycle.

:class:`~safestop.supervisor.supervisor.Supervisor` calls the Python form of each function
(:func:`~safestop.numba_support.plain`), :mod:`safestop.simulation.compiled_cycle` the compiled
one, so the state machine's transitions at the top of a cycle, the warm start of the solver and
the resume decision are written once. States are the integer codes below (the order of
:class:`~safestop.supervisor.supervisor.State`).
"""

from __future__ import annotations

from safestop.numba_support import formula

#: The codes of the supervisor's states, in the order of ``State``.
MOVING, REACTING, STOPPING, STOPPED, RESUMING, DONE = 0, 1, 2, 3, 4, 5


@formula
def top_of_cycle(state, t, stop_start, stop_end, resume_end, eps):
    """The state after the transitions at the top of a cycle at ``t``.

    ``reacting`` becomes ``stopping`` at t* (``stop_start``), ``stopping`` becomes ``stopped``
    at the stop's end (``stop_end``; both in one cycle when both have passed), ``resuming``
    becomes ``moving`` at the end of the resume blend (``resume_end``); each ``eps`` early, so
    that a time stamp rounded just below the instant does not wait one cycle more.
    """
    if state == REACTING and t >= stop_start - eps:
        state = STOPPING
    if state == STOPPING and t >= stop_end - eps:
        state = STOPPED
    if state == RESUMING and t >= resume_end - eps:
        state = MOVING
    return state


@formula
def warm_start_hint(t, t2, ts2, t1, ts1, t_prev, period):
    """A guess of this cycle's t_s for the solver's warm start.

    ``(t2, ts2, t1, ts1)``: (time, t_s) of the last two successful solves. After two solves on
    the two cycles before ``t``, the linear extrapolation of t_s (typically within 1e-5 s of
    the new t_s while t_s itself moves by 1e-4 s per cycle); otherwise ``t_prev``. The guess
    only decides where the search's refinement starts.
    """
    if abs(t - t1 - period) < 1e-3 * period and abs(t1 - t2 - period) < 1e-3 * period:
        return 2.0 * ts1 - ts2
    return t_prev


@formula
def is_danger(margin):
    """The SSM test's decision: some pair closer than its protective distance (NaN: no)."""
    return margin < 0.0


@formula
def resume_clear(danger, margin, hysteresis):
    """Whether a resume check lets the robot resume (or counts towards the resume dwell)."""
    return not danger and margin >= hysteresis


#: gamma at or beyond which the robot has reached the end of its path (rounding included).
END_OF_PATH = 1.0 - 1e-12


@formula
def path_done(gamma):
    """Whether the law's gamma at this cycle has reached the end of the path (the state ``done``)."""
    return gamma >= END_OF_PATH


@formula
def data_age(t, stamp):
    """How old the person's data is at ``t`` [s], never below 0 (S_h counts it)."""
    return max(t - stamp, 0.0)


@formula
def above_v_h(v, v_h):
    """Whether a check's S_h used a speed above v_h (the observed one: counted, and noted in a stop)."""
    return v > v_h * (1.0 + 1e-6)
