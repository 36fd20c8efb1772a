"""The supervisor's latency as a control loop sees it: ``safestop latency``.

The library's safe supervisor (:func:`safestop.make_supervisor`, ``safe=True``) is driven as a
1 kHz control loop drives it: one :meth:`~safestop.supervisor.Supervisor.update` per period,
paced on the wall clock, the default walking person, ideal tracking (the measured joint
positions are the last command), and random paths of the default generator (seed after seed;
when a path is done the next one starts with a new supervisor, built outside the timed calls).

Each call is timed twice: on the wall clock (what the loop waits for, scheduling noise of the
machine included) and on the calling thread's CPU clock (the supervisor's own computation).
The summary gives the median, p99, p99.9 and maximum of both, and the calls over the period and
over the budget; per kind of call (its state before and after, whether it ran compiled, whether
it was a run's first), the own time's median, p99 and maximum (:func:`kinds_table`), which says
where the tail is.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from safestop.soak.collector import GC_MODES, Collections, check_gc_mode, collector
from safestop.soak.floor import NoiseFloor


@dataclass(frozen=True)
class LatencyResult:
    """The latency of one robot x approach x constraint set (times in microseconds)."""

    robot: str
    approach: str
    constraints: str
    seeds: tuple[int, ...]
    seconds: float
    calls: int
    median: float
    p99: float
    p999: float
    max: float
    own_median: float
    own_p99: float
    own_p999: float
    own_max: float
    over_period: int
    over_budget: int
    own_over_budget: int
    budget_us: float
    stops: int
    late_plans: int
    paths_done: int
    gc_mode: str
    worker: str
    #: Whether the supervisor ran its ordinary cycles compiled, how many calls did, and their
    #: median (wall clock; NaN for none).
    fast_cycle: bool = True
    fast_calls: int = 0
    fast_median: float = math.nan
    #: Per kind of call (:func:`call_kind`: states, first call, Python, a garbage collection
    #: inside), slowest first in own time: dicts of ``kind``,
    #: ``calls``, ``own_median``, ``own_p99``, ``own_max`` and ``own_over_budget``.
    kinds: tuple = ()
    #: The machine's noise floor (:mod:`safestop.soak.floor`), timed after every call when asked
    #: for: its own time's median and maximum, and its calls over the budget (0 calls: not run).
    floor_calls: int = 0
    floor_median: float = math.nan
    floor_max: float = math.nan
    floor_over_budget: int = 0

    def as_dict(self) -> dict:
        return asdict(self)


def _percentiles(us: np.ndarray) -> tuple[float, float, float, float]:
    return (float(np.median(us)), float(np.percentile(us, 99)), float(np.percentile(us, 99.9)), float(us.max()))


def call_kind(before: str, after: str, compiled: bool, first: bool, collected: bool = False) -> str:
    """The name of a kind of call: its state before and after (one name when it stays), then
    whether it was a run's first call, whether it ran in Python, and whether a garbage
    collection ran inside it."""
    name = before if before == after else f"{before} -> {after}"
    return (name + (", first call" if first else "") + ("" if compiled else ", Python")
            + (", a collection" if collected else ""))


def _kinds(own: np.ndarray, before: np.ndarray, after: np.ndarray, compiled: np.ndarray, first: np.ndarray,
           collected: np.ndarray, states: list[str], budget_us: float) -> tuple:
    keys, which = np.unique(np.stack([before, after, compiled, first, collected], axis=1).astype(np.int64), axis=0,
                            return_inverse=True)
    rows = []
    for k, (b, a, c, f, g) in enumerate(keys):
        x = own[which.ravel() == k]
        rows.append({"kind": call_kind(states[b], states[a], bool(c), bool(f), bool(g)), "calls": int(x.size),
                     "own_median": float(np.median(x)), "own_p99": float(np.percentile(x, 99)),
                     "own_max": float(x.max()), "own_over_budget": int(np.count_nonzero(x > budget_us))})
    return tuple(sorted(rows, key=lambda r: -r["own_max"]))


def measure(robot: str = "panda", approach: str = "path_consistent", constraints: str = "paper", *,
            seconds: float = 15.0, seeds: tuple[int, ...] = (0,), gc_mode: str = "freeze",
            worker: str = "process", pace: bool = True, fast_cycle: bool = True,
            floor_us: float | None = None) -> LatencyResult:
    """Drive the safe supervisor for ``seconds`` of calls per seed and time every call.

    Parameters
    ----------
    robot, approach, constraints
        A bundled robot, the stop approach and the constraint set.
    seconds
        Control-loop time per seed [s].
    seeds
        Seeds of the default path generator (one path each; a path that ends early is followed
        by the next seed's + 1000 k).
    gc_mode
        ``"default"`` (Python's collector as it comes), ``"freeze"`` (``gc.freeze()`` after the
        set-up: the objects built so far are never scanned again) or ``"off"`` (``gc.disable()``
        during the loop, a collection after it).
    worker
        Who plans the stops ahead (``"process"``, ``"thread"``).
    pace
        Call once per period of the wall clock, as a control loop does (else back to back).
    fast_cycle
        Run the ordinary cycles compiled (the supervisor's default; False: every cycle in Python).
    floor_us
        Time the machine's noise floor after every call, sized to this much CPU time [us]
        (:class:`~safestop.soak.floor.NoiseFloor`; None: not timed). Give about the calls'
        median, so that both expose the same window to the machine.
    """
    from safestop.config import default_config
    from safestop.factory import make_constraints, make_generator, make_human, make_supervisor
    from safestop.robot.bundled import load_robot
    from safestop.supervisor import HumanObservation, State

    check_gc_mode(gc_mode)
    if not (math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be a positive number, got {seconds!r}")
    cfg = default_config()
    model = load_robot(robot)
    gen = make_generator(cfg, model)
    human = make_human(cfg)
    cs = make_constraints(cfg, model, constraints)
    period = cfg.supervisor.period
    n_per_seed = int(round(seconds / period))
    wall = np.empty(n_per_seed * len(seeds))
    own = np.empty_like(wall)
    noise = None if floor_us is None else NoiseFloor(floor_us)
    floor = np.empty_like(wall) if noise is not None else np.empty(0)
    compiled = np.zeros(wall.shape, dtype=bool)
    states = [s.value for s in State]
    index = {s: k for k, s in enumerate(State)}
    before, after = np.zeros(wall.shape, dtype=np.int8), np.zeros(wall.shape, dtype=np.int8)
    first = np.zeros(wall.shape, dtype=bool)
    collected = np.zeros(wall.shape, dtype=bool)
    stops = late = done = 0
    budget = None
    k_all = 0
    for seed in seeds:
        n_left, extra = n_per_seed, 0
        while n_left > 0:
            path = gen.sample(seed + 1000 * extra).path
            sup = make_supervisor(model, path, cs, approach=approach, config=cfg, worker=worker, fast_cycle=fast_cycle)
            budget = sup.settings.budget
            q = np.asarray(path.q(0.0), dtype=float)
            t0 = time.perf_counter()
            clock, cpu = time.perf_counter_ns, time.thread_time_ns
            k = 0
            with collector(gc_mode), Collections() as gcs:
                while k < n_left:
                    t = k * period
                    h = human.ssls(t)
                    obs = HumanObservation(h.a, h.b, h.radius, t)
                    n_fast = sup.n_fast_cycles
                    s0 = sup.state
                    n_gc = gcs.count
                    c0, p0 = clock(), cpu()
                    out = sup.update(t, obs, q)
                    p1, c1 = cpu(), clock()
                    collected[k_all] = gcs.count != n_gc
                    wall[k_all], own[k_all] = (c1 - c0) / 1e3, (p1 - p0) / 1e3
                    if noise is not None:
                        floor[k_all] = noise.own_seconds() * 1e6
                    compiled[k_all] = sup.n_fast_cycles > n_fast
                    before[k_all], after[k_all], first[k_all] = index[s0], index[out.diagnostics.state], k == 0
                    k_all += 1
                    k += 1
                    q = out.command.q
                    if out.diagnostics.state.value == "done":
                        done += 1
                        break
                    if pace:
                        while time.perf_counter() - t0 < k * period:
                            pass
            stops += sup.n_stops
            late += sup.n_late_plans
            sup.close()
            n_left -= k
            extra += 1
    wall, own, compiled = wall[:k_all], own[:k_all], compiled[:k_all]
    fast_median = float(np.median(wall[compiled])) if compiled.any() else math.nan
    b_us = budget * 1e6
    kinds = _kinds(own, before[:k_all], after[:k_all], compiled, first[:k_all], collected[:k_all], states, b_us)
    floor = floor[:k_all]
    floor_stats = (int(floor.size), float(np.median(floor)), float(floor.max()),
                   int(np.count_nonzero(floor > b_us))) if floor.size else (0, math.nan, math.nan, 0)
    return LatencyResult(robot, approach, constraints, tuple(seeds), seconds, int(k_all), *_percentiles(wall),
                         *_percentiles(own), int(np.count_nonzero(wall > period * 1e6)),
                         int(np.count_nonzero(wall > b_us)), int(np.count_nonzero(own > b_us)), b_us, stops, late,
                         done, gc_mode, worker, fast_cycle, int(np.count_nonzero(compiled)), fast_median, kinds,
                         *floor_stats)


def table(results: list[LatencyResult]) -> str:
    """A Markdown table of ``results`` (microseconds; counts of calls).

    With the noise floor timed (``floor_us``), two more columns: the floor's own-time median
    and its calls over the budget, the machine's count to read the supervisor's against.
    """
    floor = any(r.floor_calls for r in results)
    head = ("| robot | approach | set | calls | median | p99 | p99.9 | max | own p99.9 | own max | > period "
            "| > budget | own > budget | stops | late plans |" + (" floor median | floor > budget |" if floor else "")
            + "\n" + "|---" * (17 if floor else 15) + "|")
    rows = [f"| {r.robot} | {r.approach} | {r.constraints} | {r.calls} | {r.median:.1f} | {r.p99:.1f} | {r.p999:.1f} "
            f"| {r.max:.0f} | {r.own_p999:.1f} | {r.own_max:.0f} | {r.over_period} | {r.over_budget} "
            f"| {r.own_over_budget} | {r.stops} | {r.late_plans} |"
            + (f" {r.floor_median:.1f} | {r.floor_over_budget} |" if floor else "") for r in results]
    return "\n".join([head, *rows])


def kinds_table(results: list[LatencyResult], top: int = 8) -> str:
    """A Markdown table of the ``top`` kinds of call with the largest own time over ``results``
    (the combinations pooled: calls and calls over the budget summed, the range of the
    combinations' medians and p99s, the largest maximum)."""
    pooled: dict[str, list[dict]] = {}
    for r in results:
        for row in r.kinds:
            pooled.setdefault(row["kind"], []).append(row)
    rows = sorted(pooled.items(), key=lambda kv: -max(x["own_max"] for x in kv[1]))[:top]

    def span(xs: list[float]) -> str:
        lo, hi = min(xs), max(xs)
        return f"{lo:.0f}" if round(lo) == round(hi) else f"{lo:.0f}-{hi:.0f}"

    head = ("| kind of call | calls | own median | own p99 | own max | own > budget |\n" + "|---" * 6 + "|")
    body = [f"| {kind} | {sum(x['calls'] for x in xs)} | {span([x['own_median'] for x in xs])} "
            f"| {span([x['own_p99'] for x in xs])} | {max(x['own_max'] for x in xs):.0f} "
            f"| {sum(x['own_over_budget'] for x in xs)} |" for kind, xs in rows]
    return "\n".join([head, *body])


__all__ = ["GC_MODES", "LatencyResult", "call_kind", "kinds_table", "measure", "table"]
