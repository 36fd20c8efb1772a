"""Saving a run: the 1 ms time series as Parquet (loadable with pandas) and a JSON summary."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from safestop.simulation.run import RunResult
from safestop.supervisor.supervisor import State


def series_table(series: dict[str, np.ndarray], joint_names: int | None = None) -> pa.Table:
    """Flatten the series into named columns (q_1..q_n, r_sz_1.., human_x, ...)."""
    cols: dict[str, np.ndarray] = {}
    names = list(State)
    for k, v in series.items():
        if k == "human_pose":
            for i, n in enumerate(("human_x", "human_y", "human_heading")):
                cols[n] = v[:, i]
        elif v.ndim == 2:
            for i in range(v.shape[1]):
                cols[f"{k}_{i + 1}"] = v[:, i]
        elif k == "state":
            cols["state"] = np.array([names[int(c)].value for c in v])
        else:
            cols[k] = v
    return pa.table(cols)


def _clean(obj):
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, np.generic):
        return _clean(obj.item())
    return obj


def write_summary(summary: dict, path: str | Path) -> None:
    Path(path).write_text(json.dumps(_clean(summary), indent=2) + "\n")


def write_run(result: RunResult, out_dir: str | Path, stem: str = "run") -> dict[str, Path]:
    """Write ``<stem>.parquet`` and ``<stem>.json`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"series": out / f"{stem}.parquet", "summary": out / f"{stem}.json"}
    pq.write_table(series_table(result.series), paths["series"])
    write_summary(result.summary, paths["summary"])
    return paths
