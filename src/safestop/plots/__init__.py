"""Figures: Fig. 2 (one run) and Fig. 3 (study box plots)."""

from safestop.plots.run_figure import plot_run, run_figure

__all__ = ["plot_run", "run_figure"]
