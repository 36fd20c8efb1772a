"""The soak test, over a few simulated seconds: tasks chain, samples are written, invariants hold."""

from __future__ import annotations

import csv
import json
import math
import time

import numpy as np
import pytest
import yaml

from safestop.cli import main
from safestop.config import default_config, parse_config
from safestop.soak import Soak, rss_bytes, write_soak
from safestop.soak import runner as soak_runner
from safestop.soak.phases import PARTS
from safestop.soak.runner import run_soak

# Under pytest-xdist's --dist loadgroup the module's tests share one worker, so that its
# module-scoped fixtures (an eight-second soak) run once.
pytestmark = pytest.mark.xdist_group("soak")


def short_tasks() -> dict:
    """One random point in 2 s per task, so that a few seconds hold several tasks."""
    d = default_config().model_dump(mode="json")
    d["trajectory"].update(n_points=1, duration=2.0)
    return d


@pytest.fixture(scope="module")
def soak_result(tmp_path_factory):
    cfg = parse_config(short_tasks())
    res = Soak(cfg, seed=3, sample_every=2.0).run(8.0 / 3600.0)
    out = tmp_path_factory.mktemp("soak")
    write_soak(res, out)
    return res, out


def test_tasks_chain_continuously_and_invariants_hold(soak_result):
    res, _ = soak_result
    s = res.summary
    assert s["cycles"] == 8000 and s["samples"] == 4
    assert s["tasks_completed"] >= 2
    inv = s["invariants"]
    assert inv["ok"], s["first_violations"]
    assert all(n == 0 for k, n in inv.items() if k != "ok")
    # One continuous time: each task starts the cycle after the last one ended.
    for a, b in zip(res.tasks, res.tasks[1:]):
        assert b["t_start"] == pytest.approx(a["t_end"] + 1e-3)
    assert res.tasks[-1]["t_end"] == pytest.approx(8.0)
    # Every executed stop was verified; none breaks the torque limits.
    assert s["verified_stops"] == s["stops"]
    assert s["worst_torque_ratio"] <= 1.0 + 1e-3
    assert s["min_clearance_moving_m"] > 0
    assert len({t["seed"] for t in res.tasks}) == len(res.tasks)


def test_samples_summary_and_figure_are_written(soak_result):
    res, out = soak_result
    rows = list(csv.DictReader((out / "samples.csv").open()))
    assert len(rows) == 4
    assert [float(r["t_sim_s"]) for r in rows] == pytest.approx([2.0, 4.0, 6.0, 8.0])
    for r in rows:
        assert float(r["rss_mb"]) > 10 and int(r["python_blocks"]) > 0
        # Not mean <= p99: a few cycles stalled by the machine (under 1 % of them) can lift the
        # mean above the 99th percentile, as beside the other xdist worker at load average 10.
        assert 0 < float(r["cycle_mean_us"]) <= float(r["cycle_max_us"])
        assert 0 < float(r["cycle_p99_us"]) <= float(r["cycle_max_us"])
        assert int(r["cycles"]) == 2000
    summary = json.loads((out / "summary.json").read_text())
    for key in ("rss_growth_mb_per_hour", "python_blocks_growth_per_hour"):
        assert key in summary["memory"]
    assert np.isfinite(summary["cycle_time_us"]["mean_drift"]["drift_percent"])
    assert summary["invariants"]["ok"] is True
    assert len(list(csv.DictReader((out / "tasks.csv").open()))) == len(res.tasks)
    assert (out / "soak.png").stat().st_size > 10_000
    assert rss_bytes() > 10 * 2**20


def test_a_supervisor_that_raises_is_a_violation(monkeypatch):
    calls = {"n": 0}
    update = soak_runner.Supervisor.update

    def flaky(self, t, human, q=None, qd=None):
        calls["n"] += 1
        if calls["n"] == 500:
            raise RuntimeError("injected")
        return update(self, t, human, q, qd)

    monkeypatch.setattr(soak_runner.Supervisor, "update", flaky)
    res = Soak(parse_config(short_tasks()), sample_every=1.0).run(1.0 / 3600.0)
    inv = res.summary["invariants"]
    assert not inv["ok"] and inv["supervisor_raised"] == 1
    assert res.summary["first_violations"][0]["message"] == "RuntimeError: injected"


def test_soak_command_line(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(short_tasks()))
    out = tmp_path / "soak"
    rc = main(["soak", "--hours", str(3.0 / 3600.0), "--config", str(cfg), "--sample-every", "1",
               "--out", str(out), "--no-progress"])
    assert rc == 0
    assert "invariants: all held" in capsys.readouterr().out
    assert len(list(csv.DictReader((out / "samples.csv").open()))) == 3
    for bad, words in [(["--hours", "0"], "--hours"), (["--approach", "teleport"], "--approach"),
                       (["--seed", "-1"], "--seed"), (["--sample-every", "0"], "--sample-every")]:
        with pytest.raises(SystemExit, match=words):
            main(["soak", *bad, "--out", str(out)])


@pytest.mark.parametrize("at_rest", [False, True])
def test_a_task_that_starts_next_to_the_person(at_rest):
    # The soak found it: a task that starts with the person inside the protective distance
    # moves for t_r + t_s before it stops (the supervisor starts on the nominal law). Held at
    # rest behind the resume check, the robot does not move until the person has gone.
    soak = Soak(parse_config(short_tasks()), start_at_rest=at_rest)
    start = soak.robot.ready.copy()  # trajectory.start is None: the description's ready pose
    sup = soak._new_task(0, start, 0.0).sup
    tcp = soak.chain.point_kinematics(start, np.zeros(7))[0][-1] if soak.chain is not None else \
        soak_runner.frame_points(soak.robot, soak.robot.create_data(), start)[-1]
    moved = 0.0
    for k in range(40):
        t = k * 1e-3
        out = sup.update(t, soak_runner.HumanObservation(tcp[None] + [0.15, 0, 0], tcp[None] + [0.15, 0, 0],
                                                         np.array([0.1]), t), start)
        moved = max(moved, float(np.abs(out.command.qd).max()), float(np.abs(out.command.q - start).max()) - 1e-9)
    if at_rest:
        assert moved == 0.0 and out.diagnostics.state is soak_runner.State.STOPPED
        far = np.array([[5.0, 5.0, 1.0]])
        for k in range(40, 60):
            t = k * 1e-3
            out = sup.update(t, soak_runner.HumanObservation(far, far, np.array([0.1]), t), start)
        assert out.diagnostics.state is soak_runner.State.RESUMING
    else:
        assert moved > 0.0 and sup.n_stops == 1


def test_tasks_started_at_rest_still_complete():
    res = Soak(parse_config(short_tasks()), seed=3, sample_every=2.0, start_at_rest=True).run(6.0 / 3600.0)
    assert res.summary["invariants"]["ok"], res.summary["first_violations"]
    assert res.summary["tasks_completed"] >= 1 and res.summary["start_at_rest"] is True


def test_drift_of_a_quantity_that_the_first_quarter_never_measured_is_not_a_crash():
    from safestop.soak.runner import drift_between_quarters

    t = np.arange(1.0, 13.0)
    zeros = drift_between_quarters(t, np.zeros(12))
    assert zeros["drift_percent"] == 0.0
    late = np.r_[np.zeros(6), np.ones(6)]
    assert math.isnan(drift_between_quarters(t, late)["drift_percent"])
    grown = drift_between_quarters(t, np.r_[np.full(6, 2.0), np.full(6, 3.0)])
    assert grown["first_quarter"] == 2.0 and grown["last_quarter"] == 3.0
    assert grown["drift_percent"] == pytest.approx(50.0)
    unmeasured = drift_between_quarters(t, np.full(12, np.nan))
    assert math.isnan(unmeasured["drift_percent"])


@pytest.fixture(scope="module")
def library_soak():
    """The library's safe supervisor (stops planned ahead, in the cycle's worker), 20 s, the
    machine's noise floor timed after each update, the collector off."""
    return run_soak(hours=20 / 3600, supervisor="library", floor_us=10.0, gc_mode="off")


def test_a_stop_planned_ahead_reacts_within_its_grid_lead_and_the_soak_holds(library_soak):
    # A planned stop brakes at its instant on the planning grid: up to plan_spacing periods
    # after t + t_r (docs/method.md). The soak's limit on the reacting state counts that lead.
    s = library_soak.summary
    assert s["stops"] >= 3
    assert s["invariants"]["ok"], s["first_violations"]


def test_the_noise_floor_is_timed_once_per_update_and_the_collector_is_restored(library_soak):
    import gc

    s = library_soak.summary
    f = s["noise_floor_us"]
    assert f["calls"] == s["cycles"] and f["target"] == 10.0
    assert 0 < f["median"] <= f["p999"] <= f["max"] and f["over_budget"] >= 0
    assert s["update_time_us"]["gc_mode"] == "off" and gc.isenabled()
    assert s["update_time_us"]["with_collection"] == {"calls": 0, "own_max": 0.0, "own_over_budget": 0}


def test_the_noise_floor_is_sized_to_its_target():
    from safestop.soak.floor import NoiseFloor

    small, large = NoiseFloor(5.0), NoiseFloor(40.0)
    assert large.repeats > 4 * small.repeats
    assert 0 < small.own_seconds() and 0 < large.median_us
    with pytest.raises(ValueError, match="target_us"):
        NoiseFloor(0.0)


@pytest.mark.parametrize("kwargs, field", [({"gc_mode": "sometimes"}, "gc_mode"), ({"floor_us": -1.0}, "floor_us")])
def test_a_soak_with_a_bad_collector_or_floor_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Soak(**kwargs)


def test_soak_command_line_rejects_a_floor_that_is_not_positive(tmp_path):
    with pytest.raises(SystemExit, match="--floor"):
        main(["soak", "--hours", "0.001", "--floor", "0", "--out", str(tmp_path)])


def test_the_calls_over_the_budget_are_logged_with_the_floor_around_them():
    # A budget of 1 us: every update is over it, so the log fills to its cap with the first ones.
    d = short_tasks()
    d["supervisor"]["budget"] = 1e-6
    res = Soak(parse_config(d), seed=3, sample_every=0.5, floor_us=5.0).run(1.2 / 3600.0)
    u = res.summary["update_time_us"]
    log = u["own_over_budget_calls"]
    assert u["own_over_budget"] == res.summary["cycles"] and len(log) == soak_runner._MAX_OVER_LOGGED
    assert [e["t"] for e in log] == pytest.approx([k * 1e-3 for k in range(len(log))])
    for e in log:
        assert e["own_us"] > 1.0 and e["wall_us"] > 0 and e["state_after"] in {"moving", "reacting", "stopping",
                                                                                 "stopped", "resuming", "done"}
        assert 2 <= len(e["floor_us"]) <= 3 and all(f > 0 for f in e["floor_us"])
        assert min(e["minor_faults"], e["major_faults"], e["preempted"], e["waited"]) >= 0
    # Every call is logged, so each one's state before is the state after the one before it.
    assert log[0]["state_before"] == ""
    assert [e["state_before"] for e in log[1:]] == [e["state_after"] for e in log[:-1]]


@pytest.mark.skipif(not hasattr(__import__("resource"), "RUSAGE_THREAD"), reason="getrusage per thread: Linux")
def test_an_update_that_touches_fresh_memory_is_logged_with_its_page_faults(monkeypatch):
    import mmap

    from safestop.supervisor.supervisor import Supervisor

    update = Supervisor.update

    def touching(self, *a, **k):
        m = mmap.mmap(-1, 64 * 4096)  # fresh anonymous pages: each faults when first written
        m.write(b"x" * (64 * 4096))
        m.close()
        return update(self, *a, **k)

    monkeypatch.setattr(Supervisor, "update", touching)
    d = short_tasks()
    d["supervisor"]["budget"] = 1e-6
    u = Soak(parse_config(d), seed=3, sample_every=0.1).run(0.1 / 3600.0).summary["update_time_us"]
    assert u["with_faults"]["minor"] + u["with_faults"]["major"] >= 90
    assert all(e["minor_faults"] + e["major_faults"] >= 64 for e in u["own_over_budget_calls"])


@pytest.mark.skipif(not hasattr(__import__("resource"), "RUSAGE_THREAD"), reason="getrusage per thread: Linux")
def test_an_update_that_sleeps_is_logged_as_waiting_not_as_preempted(monkeypatch):
    # A sleep gives the processor up: a voluntary switch, counted apart from the preemptions,
    # so a call whose wall time is far above its own time can be told a wait from a theft.
    from safestop.supervisor.supervisor import Supervisor

    update = Supervisor.update
    sleeps = []

    def sleeping(self, t, *a, **k):
        if round(t * 1e3) % 20 == 7:
            time.sleep(0.002)
            sleeps.append(t)
        return update(self, t, *a, **k)

    monkeypatch.setattr(Supervisor, "update", sleeping)
    d = short_tasks()
    d["supervisor"]["budget"] = 1e-6
    res = Soak(parse_config(d), seed=3, sample_every=0.1).run(0.1 / 3600.0)
    u = res.summary["update_time_us"]
    assert len(sleeps) == 5 and u["with_faults"]["waited"] >= 5
    slept = {round(t, 6) for t in sleeps}
    for e in u["own_over_budget_calls"]:
        if e["t"] in slept:
            assert e["waited"] >= 1 and e["wall_us"] >= 2000.0
    m = res.summary["machine"]
    assert m["steal_seconds"] >= 0.0 and 0.0 <= m["steal_share"] <= 1.0


@pytest.mark.parametrize("mode", ["freeze", "off"])
def test_collecting_at_rest_frees_the_last_tasks_cycles_and_keeps_the_mode(mode):
    import gc
    import weakref

    from safestop.soak.collector import collect_at_rest, collector

    class Node:
        pass

    with collector(mode):
        a = Node()
        a.self = a  # a reference cycle: only the collector frees it
        dead = weakref.ref(a)
        if mode == "freeze":
            gc.freeze()  # frozen while it was alive, as the last task's objects are
        del a
        collect_at_rest(mode)
        assert dead() is None
        assert gc.isenabled() == (mode == "freeze")
        if mode == "freeze":
            assert gc.get_freeze_count() > 0
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_a_paced_soak_waits_out_each_task_set_up_instead_of_catching_up():
    # Cycle k is due k periods after the start plus the set-ups and ends of the tasks so far: the
    # wall time is the simulated time plus those, not the simulated time alone.
    res = Soak(parse_config(short_tasks()), seed=3, sample_every=0.5, pace=True).run(2.5 / 3600.0)
    s = res.summary
    setups = sum(tk["setup_seconds"] for tk in res.tasks)
    assert s["tasks_started"] >= 1 and setups > 0
    assert s["wall_seconds"] >= 2.5 + setups


def test_the_parts_of_an_update_find_a_slow_hand_over(monkeypatch):
    # Every 7th poll of the planning worker is made 300 us slower (a busy wait, CPU time): the
    # calls over the budget that hold such a poll show it in that part and in the refill and the
    # compiled cycle's call that hold it; those that do not hold one show no such poll.
    import time as _time

    from safestop.factory import library_supervisor
    from safestop.supervisor import wire
    from safestop.supervisor.workers import InlineWorker

    poll, calls, slow = InlineWorker.poll, [0], 300e-6

    def slow_poll(self):
        calls[0] += 1
        if calls[0] % 7 == 0:
            end = _time.perf_counter() + slow
            while _time.perf_counter() < end:
                pass
        return poll(self)

    monkeypatch.setattr(InlineWorker, "poll", slow_poll)
    read = wire.read_stop
    d = short_tasks()
    d["supervisor"]["budget"] = 250e-6
    cfg = library_supervisor(parse_config(d))  # the compiled cycle, its stops planned ahead (inline)
    u = Soak(cfg, seed=3, sample_every=0.5, phases=True, start_at_rest=True).run(1.0 / 3600.0).summary[
        "update_time_us"]
    assert wire.read_stop is read  # the timed read is gone with the run
    slowed = [e for e in u["own_over_budget_calls"] if e["parts_us"].get("poll", 0.0) >= slow * 1e6]
    assert len(slowed) >= 5
    for e in slowed:
        p = e["parts_us"]
        outer = p.get("fast_update", 0.0) + p.get("python_cycle", 0.0)  # (update calls one, or both)
        assert outer >= p["refill"] >= p["poll"] + p.get("submit", 0.0) and e["wall_us"] >= outer
    assert all(e["parts_us"].get("poll", 0.0) < 50.0 for e in u["own_over_budget_calls"] if e not in slowed)
    assert set(u["parts_mean_us"]) == set(PARTS) and u["parts_mean_us"]["poll"] > 0


def test_a_soak_without_parts_logs_none():
    d = short_tasks()
    d["supervisor"]["budget"] = 1e-6
    u = Soak(parse_config(d), seed=3, sample_every=0.1).run(0.1 / 3600.0).summary["update_time_us"]
    assert "parts_mean_us" not in u and all("parts_us" not in e for e in u["own_over_budget_calls"])


def test_soak_command_line_prints_the_parts_of_the_calls_over_the_budget(tmp_path, capsys):
    d = short_tasks()
    d["supervisor"]["budget"] = 1e-6
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(d))
    out = tmp_path / "soak"
    main(["soak", "--hours", str(0.2 / 3600.0), "--config", str(cfg), "--supervisor", "library", "--phases",
          "--out", str(out), "--no-progress"])
    assert "    parts: fast" in capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert s["update_time_us"]["parts_mean_us"]["compiled_moving"] >= 0.0


def test_each_task_closes_its_supervisor_when_it_ends(monkeypatch):
    from safestop.supervisor.supervisor import Supervisor

    closed = []
    close = Supervisor.close
    monkeypatch.setattr(Supervisor, "close", lambda self: (closed.append(self), close(self))[1])
    res = Soak(parse_config(short_tasks()), seed=3, sample_every=1.0).run(5.0 / 3600.0)
    assert len(closed) == len(res.tasks) >= 2 and len(set(map(id, closed))) == len(closed)


@pytest.mark.parametrize("rest_in_period", ["mean", "stop"])
def test_a_stop_shorter_than_a_period_leaves_the_arm_at_rest_only_with_its_mean_command(rest_in_period):
    # The library supervisor, approach (3), paper limits, seed 0: at 43.2 s a time-optimal stop
    # of 2.6 ms, then one shorter than a period. Commanding the stop's own deceleration for the
    # last period drives the plant past rest (0.91 rad/s, a latched rest fault: the robot stays
    # at rest); the mean acceleration over that period lands it at rest and the tasks go on. The
    # plant and the soak's invariants judge, not the supervisor's own check.
    from safestop.factory import library_supervisor

    cfg = library_supervisor(default_config())
    cfg = cfg.model_copy(update={"supervisor": cfg.supervisor.model_copy(update={"rest_in_period": rest_in_period})})
    res = Soak(cfg, approach="time_optimal", seed=0, sample_every=5.0, start_at_rest=True,
               stuck_after=3.0).run(50.0 / 3600.0)
    inv = res.summary["invariants"]
    if rest_in_period == "mean":
        assert inv["ok"] and res.summary["tasks_completed"] >= 4
    else:
        assert inv["state_stuck"] >= 1 and res.summary["tasks_completed"] == 3
