"""Shared plotting helpers: headless figures and consistent figure styling.

Plot functions take a :class:`~flexmech.studies.StudyData` and return the Figure, so tests can
inspect axes, labels and scales; nothing here computes. Figures are Matplotlib's object API
(:class:`~matplotlib.figure.Figure` on an Agg canvas), not pyplot: they render and save without
a display, and the user's Matplotlib backend and pyplot figures are left alone.
"""

from __future__ import annotations

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure


def figure(rows: int = 1, cols: int = 1, *, width: float = 7.0, height: float = 4.5,
           **kwargs) -> tuple[Figure, object]:
    """A ``width`` x ``height`` [in] figure on an Agg canvas and its ``rows`` x ``cols`` axes
    (one ``Axes`` when both are 1); ``kwargs`` go to :meth:`Figure.subplots`."""
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=True, **kwargs)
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
