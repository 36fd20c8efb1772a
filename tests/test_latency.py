"""``safestop latency`` and :func:`safestop.soak.latency.measure`: the safe supervisor timed as a
control loop calls it, with every call accounted for, per kind of call too."""

from __future__ import annotations

import json

import numpy as np
import pytest

from safestop.cli import main
from safestop.soak.latency import call_kind, kinds_table, measure, table


@pytest.fixture(scope="module")
def result():
    return measure("panda", "path_consistent", "paper", seconds=0.4)


def test_every_call_is_timed_once_and_the_histogram_is_ordered(result):
    r = result
    assert r.calls == 400 and r.budget_us == 500.0
    assert r.median <= r.p99 <= r.p999 <= r.max and r.own_median <= r.own_p99 <= r.own_p999 <= r.own_max
    assert 0 <= r.own_over_budget and r.over_period <= r.over_budget <= r.calls
    assert 0 < r.fast_calls <= r.calls


def test_the_kinds_of_call_add_up_to_the_calls_and_name_the_first_one(result):
    kinds = result.kinds
    assert sum(k["calls"] for k in kinds) == result.calls
    assert sum(k["own_over_budget"] for k in kinds) == result.own_over_budget
    assert max(k["own_max"] for k in kinds) == result.own_max
    assert [k["own_max"] for k in kinds] == sorted((k["own_max"] for k in kinds), reverse=True)
    first = [k for k in kinds if "first call" in k["kind"]]
    # One run, whose first call starts at rest and resumes, compiled.
    assert [(k["kind"], k["calls"]) for k in first] == [("stopped -> resuming, first call", 1)]
    for k in kinds:
        assert k["own_median"] <= k["own_p99"] <= k["own_max"]


def test_a_kind_is_named_by_its_states_and_where_it_ran():
    assert call_kind("moving", "moving", True, False) == "moving"
    assert call_kind("moving", "done", False, False) == "moving -> done, Python"
    assert call_kind("stopped", "resuming", True, True) == "stopped -> resuming, first call"
    assert call_kind("moving", "moving", True, False, True) == "moving, a collection"


def test_the_kinds_table_pools_combinations(result):
    text = kinds_table([result, result], top=3)
    lines = text.splitlines()
    assert len(lines) == 2 + min(3, len(result.kinds))
    top = result.kinds[0]
    assert lines[2].startswith(f"| {top['kind']} | {2 * top['calls']} |")


def test_the_command_prints_the_table_and_writes_json(tmp_path, capsys):
    out = tmp_path / "latency.json"
    assert main(["latency", "--robot", "panda", "--approach", "quintic", "--constraints", "paper",
                 "--seconds", "0.2", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| panda | quintic | paper | 200 |" in text and "kinds of call with the largest own time" in text
    rows = json.loads(out.read_text())
    assert len(rows) == 1 and rows[0]["calls"] == 200 and rows[0]["kinds"]
    assert np.isfinite(rows[0]["median"])


@pytest.mark.parametrize(("argv", "message"), [
    (["--seconds", "-1"], "--seconds must be a positive number, got -1.0"),
    (["--seconds", "nan"], "--seconds must be a positive number, got nan"),
    (["--kinds", "-2"], "--kinds must be 0 or more, got -2"),
    (["--robot", "no_such_arm"], "--robot: 'no_such_arm' is neither a bundled robot"),
    (["--constraints", "fast"], "--constraints: unknown set 'fast'"),
    (["--approach", "warp"], "--approach:"),
])
def test_bad_options_name_the_option_and_the_value(argv, message):
    with pytest.raises(SystemExit) as exc:
        main(["latency", *argv])
    assert message in str(exc.value)


def test_measure_names_a_bad_argument():
    with pytest.raises(ValueError, match="gc_mode must be one of"):
        measure(gc_mode="sometimes")
    with pytest.raises(ValueError, match="seconds must be a positive number, got 0"):
        measure(seconds=0)


def test_the_noise_floor_is_timed_after_every_call_and_tabled():
    r = measure("panda", "path_consistent", "paper", seconds=0.2, floor_us=10.0)
    assert r.floor_calls == r.calls == 200
    assert 0 < r.floor_median <= r.floor_max and 0 <= r.floor_over_budget <= r.calls
    text = table([r])
    assert "floor > budget" in text and f"| {r.floor_median:.1f} | {r.floor_over_budget} |" in text
    assert "floor" not in table([measure("panda", "path_consistent", "paper", seconds=0.05)])


def test_a_collection_inside_the_update_is_its_own_kind_of_call(monkeypatch):
    # Every 40th call collects (as a threshold crossed inside update would): those calls, and
    # only those, are the kinds that say so.
    import gc

    from safestop.supervisor.supervisor import Supervisor

    update = Supervisor.update
    calls = [0]

    def collecting(self, *a, **k):
        calls[0] += 1
        if calls[0] % 40 == 0:
            gc.collect()
        return update(self, *a, **k)

    monkeypatch.setattr(Supervisor, "update", collecting)
    r = measure("panda", "path_consistent", "paper", seconds=0.2, gc_mode="off")
    with_gc = [k for k in r.kinds if k["kind"].endswith(", a collection")]
    assert sum(k["calls"] for k in with_gc) == 200 // 40
    assert sum(k["calls"] for k in r.kinds) == r.calls == 200
