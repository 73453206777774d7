"""Shared plotting helpers: a headless backend and consistent figure styling.

Plot functions take a :class:`~flexmech.studies.StudyData` and return the Figure, so tests can
inspect axes, labels and scales; nothing here computes.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402


def figure(rows: int = 1, cols: int = 1, *, width: float = 7.0, height: float = 4.5,
           **kwargs) -> tuple[Figure, object]:
    fig, axes = plt.subplots(rows, cols, figsize=(width, height), squeeze=True, **kwargs)
    return fig, axes


def finish(fig: Figure, ax, *, title: str, xlabel: str, ylabel: str, legend: bool = True
           ) -> Figure:
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend()
    fig.tight_layout()
    return fig


def time_series(data, columns: list[tuple[str, str]], title: str, ylabel: str, *,
                table: str = "run") -> Figure:
    """Curves ``(column, label)`` of ``data.tables[table]`` against its ``time`` column [s];
    columns the table does not hold are skipped."""
    run = data.tables[table]
    fig, ax = figure()
    for name, label in columns:
        if name in run:
            ax.plot(run["time"], run[name], label=label, lw=1.0)
    return finish(fig, ax, title=title, xlabel="time t [s]", ylabel=ylabel)
