"""Studies: many seeded simulations per approach and constraint set, and their tables and figures."""

from safestop.study.report import (
    PAPER_TABLE1,
    extras_markdown,
    extras_table,
    plot_extras,
    plot_fig3,
    plot_fig3_per_ssl,
    table1,
    table1_markdown,
    write_extras,
    write_table1,
)

__all__ = [
    "PAPER_TABLE1",
    "extras_markdown",
    "extras_table",
    "plot_extras",
    "plot_fig3",
    "plot_fig3_per_ssl",
    "table1",
    "table1_markdown",
    "write_extras",
    "write_table1",
]
