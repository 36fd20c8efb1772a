"""Fig. 2 of one run: every stop shaded in every panel, the waypoint arrivals marked."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import PolyCollection

from safestop.plots import plot_run, run_figure
from safestop.supervisor.supervisor import STATE_CODES, State


def _series(n: int = 2000) -> dict[str, np.ndarray]:
    t = np.arange(n) * 1e-3
    state = np.full(n, STATE_CODES[State.MOVING])
    # Three stops: one that ends in a resume, one held at rest, one still stopping at the end.
    state[200:260] = STATE_CODES[State.STOPPING]
    state[700:750] = STATE_CODES[State.STOPPING]
    state[750:900] = STATE_CODES[State.STOPPED]
    state[1990:] = STATE_CODES[State.STOPPING]
    rng = np.random.default_rng(0)
    return {"t": t, "state": state, "gamma": np.linspace(0.0, 1.0, n), "q": rng.normal(size=(n, 7)),
            "qd": rng.normal(size=(n, 7)), "r_sz": rng.uniform(0.1, 0.3, (n, 4)), "t_s": rng.uniform(0, 0.3, n),
            "human_pose": rng.normal(size=(n, 3))}


def test_every_panel_shades_every_stop_once():
    series = _series()
    fig = run_figure(series, {"approach": "quintic", "constraints": "paper", "r_stops": 3, "t_time": 2.0},
                     np.array([0.0, 0.5, 1.0]))
    try:
        for ax in fig.axes:
            shades = [c for c in ax.collections if isinstance(c, PolyCollection)]
            assert len(shades) == 1
            spans = sorted((p.vertices[:, 0].min(), p.vertices[:, 0].max()) for p in shades[0].get_paths())
            np.testing.assert_allclose(spans, [(0.2, 0.26), (0.7, 0.9), (1.99, 1.999)])
            # The waypoint arrivals: gamma reaches 0.5 and 1.0.
            assert len(ax.lines) - sum(1 for ln in ax.lines if len(ln.get_xdata()) == series["t"].size) == 2
    finally:
        plt.close(fig)


def test_the_figure_is_written_to_the_given_file(tmp_path):
    summary = {"approach": "path_consistent", "constraints": "franka", "r_stops": 3}
    out = plot_run(_series(), summary, tmp_path / "f.png")
    assert out == tmp_path / "f.png" and out.stat().st_size > 10_000
