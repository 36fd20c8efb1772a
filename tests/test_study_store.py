"""The study's store loses nothing when a kill cuts off its last line."""

from __future__ import annotations

import json

from safestop.config import default_config, parse_config
from safestop.study.runner import RESULTS_FILE, _append, load_rows, repair_store, run_study


def _tiny() -> dict:
    d = default_config().model_dump(mode="json")
    d["study"].update(n_simulations=3, approaches=["path_consistent"], constraint_sets=["paper"])
    d["simulation"].update(time_cap=0.3, ideal_tracking=True, verify_stops=False, optimal_reference_every=0)
    return d


def test_a_row_cut_mid_line_is_run_again_and_every_row_is_there(tmp_path):
    cfg = parse_config(_tiny())
    rows = run_study(cfg, tmp_path, workers=1, progress=False)
    store = tmp_path / RESULTS_FILE
    text = store.read_text()
    lines = text.splitlines()
    assert len(lines) == 3
    # A kill in the middle of writing the last row: half of it, no newline.
    store.write_text("\n".join(lines[:2]) + "\n" + lines[2][: len(lines[2]) // 2])
    again = run_study(cfg, tmp_path, workers=1, progress=False)
    assert [r["seed"] for r in again] == [0, 1, 2]
    stored = load_rows(store)
    assert sorted(r["seed"] for r in stored) == [0, 1, 2]
    # Every line of the repaired store is a whole row.
    assert all(json.loads(x) for x in store.read_text().splitlines())
    assert again[2]["cycles"] == rows[2]["cycles"]  # the same simulation, run again


def test_append_after_a_fragment_starts_a_new_line(tmp_path):
    store = tmp_path / RESULTS_FILE
    store.write_text('{"seed": 0}\n{"seed": 1, "appr')
    _append(store, {"seed": 2})
    assert [r["seed"] for r in load_rows(store)] == [0, 2]
    assert repair_store(store) == 0  # ends with a newline now
    store.write_text('{"seed": 0}\n{"seed": 1')
    assert repair_store(store) == len('{"seed": 1')
    assert store.read_text() == '{"seed": 0}\n'
