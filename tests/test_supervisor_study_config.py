"""The study configuration keeps the paper's behaviour: Table 1's numbers do not change.

``tests/data/study_baseline_3_seeds.json`` holds the rows of seeds 0-2, approaches (1) and (2),
both constraint sets, computed with ``default_config()`` before the library got its safe
supervisor defaults (fallback chain, verified stops, monitors, start at rest), but for the
diagnostic t_s / t_s,opt columns, recomputed when the time-optimal law (their reference, not a
stop the study executes) began to check its step at rest. The study
configuration sets the paper's behaviour explicitly, so the same runs must give the same
numbers. They run on the reference path (``simulation.cycle: reference``: every cycle through
``Supervisor.update``, Pinocchio's plant), the code the rows came from; the compiled cycle is
compared with it in tests/test_compiled_cycle.py.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import fields
from pathlib import Path

import pytest

from safestop.config import default_config
from safestop.factory import library_supervisor, make_supervisor_settings
from safestop.study.runner import Task, run_task
from safestop.supervisor import SupervisorSettings

BASELINE = json.loads((Path(__file__).parent / "data" / "study_baseline_3_seeds.json").read_text())["rows"]

#: Columns decided by the plant's chaotic friction band, not by the code: a shift of the initial
#: configuration by 1e-15 rad moves ``max_tracking_error`` by 7-50 % in 11 of these 12 rows
#: (``python scripts/tracking_error_sensitivity.py``), and libraries that round differently move it
#: as much. Only its size is checked: within a factor of 2 of the stored value.
CHAOTIC = {"max_tracking_error"}
#: The other columns, relative. The rows were stored to 1e-12 on the machine that wrote them; a
#: VM whose libraries round differently moved one row's RMS columns by 1e-14 and its worst dense
#: torque ratio (a maximum over stops that start from the plant's state) by 2e-12
#: (docs/performance.md, "The reference path").
RTOL = 1e-9


def test_the_study_configuration_sets_the_papers_behaviour():
    s = make_supervisor_settings(default_config())
    assert s.start_stopped is False and s.fallback == "t_max" and s.verified_stops is False
    assert s.tracking_limit is None and s.rest_speed_limit is None and s.human_speed_max is None
    assert s.rest_in_period == "stop"  # (the stop's own acceleration, sampled as the paper does)


def test_the_study_configuration_is_the_paper_preset_and_the_library_one_the_defaults():
    cfg = default_config()
    rate = 1.0 / cfg.trajectory.duration
    # The settings the configuration builds are exactly the presets (every field compared).
    assert make_supervisor_settings(cfg) == SupervisorSettings.paper(nominal_rate=rate)
    assert make_supervisor_settings(library_supervisor(cfg)) == SupervisorSettings(nominal_rate=rate)
    lib = SupervisorSettings()
    assert lib.start_stopped and lib.fallback == "braking" and lib.verified_stops
    assert (lib.tracking_limit, lib.rest_speed_limit, lib.human_speed_max) == (0.02, 0.5, 3.2)
    # The paper's preset differs from the library's only in its behaviour, not in its timing.
    paper = SupervisorSettings.paper()
    changed = {f.name for f in fields(SupervisorSettings) if getattr(paper, f.name) != getattr(lib, f.name)}
    assert changed == {"start_stopped", "fallback", "verified_stops", "planning", "tracking_limit", "rest_speed_limit",
                       "human_speed_max", "separation", "rest_in_period"}
    # ... and in the separation, only in how S_h takes the person's speed.
    assert dataclasses.replace(paper.separation, speed_model="iso13855") == lib.separation


def test_the_supervisor_is_built_with_keywords_from_the_configuration():
    cfg = default_config()
    s = cfg.supervisor.model_copy(update=dict(period=2e-3, reaction_time=0.006, human_speed=2.0, xi=0.03,
                                              resume_blend=0.4, max_data_age=0.03, resume_hysteresis=0.01,
                                              resume_dwell=0.2, tracking_monitor=True, tracking_limit=0.03,
                                              human_speed_monitor=True, human_speed_max=3.5,
                                              human_speed_window=0.2, human_speed_memory=5.0,
                                              human_noise_factor=2.0))
    got = make_supervisor_settings(cfg.model_copy(update={"supervisor": s}), duration=8.0)
    assert (got.period, got.separation.reaction_time, got.separation.human_speed, got.separation.xi) == (
        2e-3, 0.006, 2.0, 0.03)
    assert (got.nominal_rate, got.resume_blend, got.max_data_age, got.resume_hysteresis, got.resume_dwell) == (
        1.0 / 8.0, 0.4, 0.03, 0.01, 0.2)
    assert (got.tracking_limit, got.rest_speed_limit, got.human_speed_max) == (0.03, None, 3.5)
    assert (got.human_speed_window, got.human_speed_memory, got.human_noise_factor) == (0.2, 5.0, 2.0)


@pytest.fixture(scope="module")
def cfg_json():
    cfg = default_config()
    cfg = cfg.model_copy(update={"simulation": cfg.simulation.model_copy(update={"cycle": "reference"})})
    return json.dumps(cfg.model_dump(mode="json"), sort_keys=True)


@pytest.mark.parametrize("row", BASELINE, ids=lambda r: f"{r['constraints']}-{r['approach']}-seed{r['seed']}")
def test_study_rows_are_those_of_the_code_before_the_safe_defaults(cfg_json, row):
    got = run_task(cfg_json, Task(row["seed"], row["approach"], row["constraints"], row["solver"]))
    for key, want in row.items():
        have = got[key]
        if isinstance(want, float) and math.isnan(want):
            assert isinstance(have, float) and math.isnan(have), key
        elif key in CHAOTIC:
            assert 0.5 * want <= have <= 2.0 * want, key
        elif isinstance(want, float):
            assert have == pytest.approx(want, rel=RTOL, abs=1e-15), key
        else:
            assert have == want, key
