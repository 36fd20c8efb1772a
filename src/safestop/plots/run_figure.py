"""Fig. 2 of the paper for one run: joints, speeds, safety-zone radii, stop time, person."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

from safestop.supervisor.supervisor import STATE_CODES, State  # noqa: E402

_STOP_CODES = {STATE_CODES[State.STOPPING], STATE_CODES[State.STOPPED]}


def _intervals(mask: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    out = []
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    for s, e in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        out.append((t[s], t[min(e, t.size - 1)]))
    return out


def plot_run(series: dict[str, np.ndarray], summary: dict, path: str | Path,
             waypoint_gammas: np.ndarray | None = None) -> Path:
    """Write the five-panel figure of a run (:func:`run_figure`) to ``path`` (PNG or PDF by suffix)."""
    fig = run_figure(series, summary, waypoint_gammas)
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def run_figure(series: dict[str, np.ndarray], summary: dict, waypoint_gammas: np.ndarray | None = None):
    """The five-panel figure of a run (a Matplotlib ``Figure``; the caller closes it).

    Panels: joint positions, joint velocities, safety-zone radii, stop time, the person's
    coordinates; the stops (``stopping`` and ``stopped``) shaded, the arrivals at the waypoints
    (from ``waypoint_gammas``) as vertical lines.
    """
    t = series["t"]
    stops = _intervals(np.isin(series["state"], list(_STOP_CODES)), t)
    arrivals = []
    if waypoint_gammas is not None:
        g = np.nan_to_num(series["gamma"], nan=-1.0)
        gm = np.maximum.accumulate(g)
        for wg in waypoint_gammas[1:]:
            idx = np.flatnonzero(gm >= wg - 1e-9)
            if idx.size:
                arrivals.append(t[idx[0]])
    fig, axes = plt.subplots(5, 1, figsize=(8.0, 10.5), sharex=True, constrained_layout=True)
    nq = series["q"].shape[1]
    colors = plt.cm.tab10(np.arange(nq))
    for j in range(nq):
        axes[0].plot(t, series["q"][:, j], color=colors[j], lw=1.1, label=f"$q_{j + 1}$")
        axes[1].plot(t, series["qd"][:, j], color=colors[j], lw=1.1)
    axes[0].set_ylabel("joint position [rad]")
    axes[0].legend(ncol=7, fontsize=7, loc="upper center", frameon=False, bbox_to_anchor=(0.5, 1.22))
    axes[1].set_ylabel("joint velocity [rad/s]")
    rsz = series["r_sz"]
    for k in range(rsz.shape[1]):
        axes[2].plot(t, rsz[:, k], lw=1.1, label=f"$r_{{SZ,{k + 1}}}$")
    axes[2].set_ylabel("safety-zone radius [m]")
    # A fixed place: "best" searches every vertex of every line (seconds for a long run).
    axes[2].legend(ncol=4, fontsize=7, frameon=False, loc="upper right")
    axes[3].plot(t, series["t_s"] * 1e3, color="k", lw=1.1)
    axes[3].set_ylabel("stop time $t_s$ [ms]")
    pose = series["human_pose"]
    axes[4].plot(t, pose[:, 0], lw=1.1, label="x")
    axes[4].plot(t, pose[:, 1], lw=1.1, label="y")
    axes[4].set_ylabel("human coordinates [m]")
    axes[4].legend(ncol=2, fontsize=7, frameon=False, loc="upper right")
    axes[4].set_xlabel("time [s]")
    for ax in axes:
        # The stops as one collection per panel, outside the layout: a patch per stop (axvspan)
        # made a long run's figure take seconds, in drawing and in constrained layout.
        shade = PolyCollection([[(s, 0.0), (e, 0.0), (e, 1.0), (s, 1.0)] for s, e in stops],
                               transform=ax.get_xaxis_transform(), facecolors="tab:red", alpha=0.13,
                               linewidths=0)
        shade.set_in_layout(False)
        ax.add_collection(shade, autolim=False)
        for a in arrivals:
            ax.axvline(a, color="k", lw=0.8)
        ax.grid(alpha=0.3, lw=0.5)
    names = {"path_consistent": "(1) path-consistent", "quintic": "(2) joint quintic",
             "time_optimal": "(3) time-optimal", "time_optimal_smooth": "(3s) time-optimal, smooth"}
    title = (f"approach {names.get(summary.get('approach'), summary.get('approach'))} / "
             f"{summary.get('constraints')} limits, seed "
             f"{summary.get('seed', '?')}: T-TIME {summary.get('t_time', float('nan')):.2f} s, "
             f"{summary.get('r_stops')} stops (shaded)")
    fig.suptitle(title, fontsize=10)
    return fig
