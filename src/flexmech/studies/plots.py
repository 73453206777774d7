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


#: Line style of each role a curve plays in a time-series figure. Where the curves coincide
#: each stays visible: the true signal is a wide light band underneath, the noisy measurement
#: a thin grey line with dots, the estimate a dashed line on top and the reference a dotted
#: black line; the colours also differ.
STYLES = {
    "true": {"color": "C0", "lw": 3.0, "ls": "-", "alpha": 0.55, "zorder": 2},
    "measured": {"color": "0.35", "lw": 0.5, "ls": "-", "marker": ".", "ms": 1.5,
                 "markevery": 4, "zorder": 1},
    "estimate": {"color": "C3", "lw": 1.2, "ls": "--", "zorder": 3},
    "reference": {"color": "k", "lw": 1.0, "ls": ":", "zorder": 4},
    "signal": {"color": "C0", "lw": 1.0, "ls": "-", "zorder": 2},
}


def time_series(data, columns: list[tuple[str, ...]], title: str, ylabel: str, *,
                table: str = "run", difference_from: str | None = None) -> Figure:
    """Curves ``(column, label[, role])`` of ``data.tables[table]`` against its ``time``
    column [s], each in the style of its ``role`` (:data:`STYLES`, default ``"signal"``);
    columns the table does not hold are skipped.

    With ``difference_from`` (a column, the true signal), a second panel below shows every
    measured and estimated curve minus that column, so that curves that coincide on the scale
    of the signal can still be told apart."""
    run = data.tables[table]
    curves = [(c[0], c[1], c[2] if len(c) > 2 else "signal") for c in columns if c[0] in run]
    errors = [(name, label, role) for name, label, role in curves
              if difference_from in run and role in ("measured", "estimate")]
    if errors:
        fig, (ax, low) = figure(2, 1, height=6.0, sharex=True,
                                gridspec_kw={"height_ratios": (3, 1.4)})
    else:
        fig, ax = figure()
    for name, label, role in curves:
        ax.plot(run["time"], run[name], label=label, **STYLES[role])
    if not errors:
        return finish(fig, ax, title=title, xlabel="time t [s]", ylabel=ylabel)
    for name, label, role in errors:
        low.plot(run["time"], run[name] - run[difference_from],
                 label=f"{label} − true", **STYLES[role])
    low.axhline(0.0, **STYLES["true"])
    finish(fig, ax, title=title, xlabel="", ylabel=ylabel)
    unit = ylabel[ylabel.rfind("["):] if "[" in ylabel else ""
    return finish(fig, low, title="", xlabel="time t [s]",
                  ylabel=f"difference from true {unit}".strip())
