"""Studies end to end: command line, reproducibility, resuming, Dask, bad input."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml

from safestop.cli import main
from safestop.config import ConfigError, default_config, load_config, parse_config
from safestop.study.runner import RESULTS_FILE, load_rows, run_study

VOLATILE = {"wall_seconds", "verify_seconds", "median_solve_us"}


def small_config(n: int = 2, approaches=("path_consistent", "quintic")) -> dict:
    d = default_config().model_dump(mode="json")
    d["study"].update(n_simulations=n, approaches=list(approaches), constraint_sets=["paper"])
    d["simulation"].update(time_cap=2.5, ideal_tracking=True, verify_stops=False)
    return d


def _stable(rows):
    def clean(v):
        return None if isinstance(v, float) and math.isnan(v) else v

    return sorted(({k: clean(v) for k, v in r.items() if k not in VOLATILE} for r in rows),
                  key=lambda r: (r["seed"], r["approach"], r["constraints"]))


def test_small_study_through_the_command_line_writes_loadable_tables(tmp_path, capsys):
    cfg = tmp_path / "study.yaml"
    cfg.write_text(yaml.safe_dump(small_config()))
    out = tmp_path / "out"
    assert main(["study", str(cfg), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    df = pd.read_csv(out / "simulations.csv")
    assert len(df) == 4 and set(df["approach"]) == {"path_consistent", "quintic"}
    t1 = pd.read_csv(out / "table1_paper.csv")
    assert not t1.empty
    assert "±" in (out / "table1_paper.md").read_text()
    assert (out / "fig3_paper.png").stat().st_size > 10_000
    assert (out / "example" / "fig2_paper_path_consistent.png").exists()
    assert "table1_paper.md" in capsys.readouterr().out


def test_same_seeds_give_the_same_table(tmp_path):
    cfg = parse_config(small_config(approaches=("path_consistent",)))
    a = run_study(cfg, tmp_path / "a", workers=1, progress=False)
    b = run_study(cfg, tmp_path / "b", workers=2, progress=False)
    assert _stable(a) == _stable(b)


def test_interrupted_study_resumes_where_it_stopped(tmp_path):
    cfg_path = tmp_path / "study.yaml"
    cfg_path.write_text(yaml.safe_dump(small_config(n=3, approaches=("path_consistent",))))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "safestop.cli", "study", str(cfg_path), "--out", str(out), "--workers", "1",
           "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    store = out / RESULTS_FILE
    deadline = time.time() + 120
    while time.time() < deadline and len(load_rows(store)) < 1:
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    first = load_rows(store)
    assert 1 <= len(first) < 3
    # Starting again finishes the study without redoing what is stored.
    rows = run_study(load_config(cfg_path), out, workers=1, progress=False)
    assert len(rows) == 3 and len(load_rows(store)) == 3
    fresh = run_study(load_config(cfg_path), tmp_path / "fresh", workers=1, progress=False)
    assert _stable(rows) == _stable(fresh)


def test_study_runs_on_a_dask_cluster(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    cfg = parse_config(small_config(approaches=("path_consistent",)))
    local = run_study(cfg, tmp_path / "local", workers=1, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = run_study(cfg, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
    assert _stable(local) == _stable(remote)


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"study": {"n_simulations": 0}}, "study.n_simulations"),
        ({"study": {"approaches": ["teleport"]}}, "study.approaches"),
        ({"stop": {"t_min": 3.0, "t_max": 2.0}}, "t_min (3.0) must be below t_max (2.0)"),
        ({"supervisor": {"reaction_time": -1}}, "supervisor.reaction_time"),
        ({"robot": {"colour": "red"}}, "robot.colour"),
        ({"human": {"v_peak": "fast"}}, "human.v_peak"),
    ],
)
def test_invalid_configurations_fail_with_a_clear_message(tmp_path, change, words, capsys):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(yaml.safe_dump(change))
    with pytest.raises(ConfigError, match=words.replace("(", r"\(").replace(")", r"\)")):
        load_config(cfg)
    assert main(["study", str(cfg), "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert words in capsys.readouterr().err


def test_unknown_approach_and_bad_counts_fail_at_once(tmp_path):
    with pytest.raises(SystemExit, match="approach"):
        main(["run", "--approach", "3b", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="--n must be a positive count"):
        main(["reproduce", "--n", "0", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="--workers must be >= 1"):
        main(["reproduce", "--n", "1", "--workers", "0", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match=r"study.approaches\[1\].*got '9'"):
        main(["reproduce", "--approaches", "1", "9", "--out", str(tmp_path)])


def test_the_default_study_is_the_papers_two_approaches_on_both_constraint_sets():
    s = default_config().study
    assert s.approaches == ("path_consistent", "quintic")
    assert s.constraint_sets == ("paper", "franka") and s.n_simulations == 100


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write anywhere")
def test_unwritable_output_folder_fails_at_once(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    with pytest.raises(SystemExit, match="not writable"):
        main(["reproduce", "--n", "1", "--out", str(ro / "x")])


def test_output_path_that_is_a_file_fails_at_once(tmp_path):
    f = tmp_path / "file"
    f.write_text("")
    with pytest.raises(SystemExit, match="not writable"):
        main(["reproduce", "--n", "1", "--out", str(f / "x")])


def test_config_command_prints_a_file_that_loads_back(tmp_path, capsys):
    assert main(["config"]) == 0
    text = capsys.readouterr().out
    p = Path(tmp_path / "c.yaml")
    p.write_text(text)
    assert load_config(p) == default_config()
    assert json.loads(json.dumps(yaml.safe_load(text)))["stop"]["w1"] == 0.1
