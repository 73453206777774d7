"""One self-contained HTML page about a run: provenance, effective config, headline metrics,
interactive time series and the animated mechanism (play/pause, time slider).

Plotly draws the figures; its JavaScript is inlined (``include_plotlyjs=True``) and nothing
else is loaded, so the page opens without a network. :func:`report_figures` builds the plotly
figures (inspectable), :func:`report_html` the page.
"""

from __future__ import annotations

import html
import math
from typing import Any

import numpy as np

from flexmech.viz.recorded import RecordedRun
from flexmech.viz.shapes import (
    MechanismShapes,
    auto_exaggeration,
    exaggerated,
    frame_indices,
    shapes_of_run,
)

LINK_COLOURS = {"crank": "#4d4d4d", "coupler": "#1f5fa8", "rocker": "#2a8c4a"}
#: Curvature colour scale of the mechanism (blue negative, red positive), as in the animation.
CURVATURE_SCALE = "RdBu_r"


# ---------------------------------------------------------------------------- compute
def time_series(run: RecordedRun) -> list[tuple[str, str, list[tuple[str, np.ndarray]]]]:
    """The plotted panels: ``(title, unit, [(label, values (K,)), ...])``."""
    s = run.series
    panels = []

    def pick(*names: str) -> list[tuple[str, np.ndarray]]:
        return [(name, s[name][0]) for name in names if name in s]

    speed = pick("theta2_dot", "theta2_dot_ref", "theta2_dot_measured", "theta2_dot_est",
                 "crank_rate")
    if speed:
        panels.append(("crank speed", "rad/s", speed))
    torque = pick("torque", "crank_torque")
    if torque:
        panels.append(("crank torque", "N m", torque))
    for link, values in run.curvatures.items():
        x = run.abscissae[link]
        k = int(np.argmin(np.abs(x - x[-1] / 2)))
        panels.append((f"{link} curvature at x = {x[k]:.3f} m (midspan)", "1/m",
                       [(f"{link} u''({x[k]:.3f} m)", values[:, k])]))
    residual = pick("loop_residual")
    if residual:
        panels.append(("loop-closure residual", "m", residual))
    return panels


def headline_metrics(summary: dict[str, Any]) -> list[tuple[str, str]]:
    """Scalar entries of ``summary.json`` (numbers, strings, flags) as ``(name, text)``."""
    rows = []
    for key, value in summary.items():
        if key in ("provenance", "files", "notes"):
            continue
        if isinstance(value, bool) or isinstance(value, str):
            rows.append((key, str(value)))
        elif isinstance(value, (int, float)):
            rows.append((key, f"{value:.6g}"))
        elif isinstance(value, dict) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                             for v in value.values()) and value:
            rows += [(f"{key}.{k}", f"{v:.6g}") for k, v in value.items()]
    return rows


# ---------------------------------------------------------------------------- plot
def time_series_figure(run: RecordedRun):
    """A plotly figure, one panel per :func:`time_series` entry, sharing the time axis."""
    from plotly.subplots import make_subplots

    panels = time_series(run)
    figure = make_subplots(rows=len(panels), cols=1, shared_xaxes=True, vertical_spacing=0.06,
                           subplot_titles=[title for title, _, _ in panels])
    for row, (_, unit, lines) in enumerate(panels, start=1):
        for label, values in lines:
            figure.add_scatter(x=run.time, y=values, name=label, mode="lines", row=row, col=1,
                               legendgroup=str(row))
        figure.update_yaxes(title_text=f"[{unit}]", row=row, col=1)
    figure.update_xaxes(title_text="time [s]", row=len(panels), col=1)
    figure.update_layout(height=230 * len(panels) + 80, margin={"l": 70, "r": 20, "t": 40,
                                                                "b": 50},
                         legend={"orientation": "h", "y": -0.08}, template="plotly_white")
    return figure


#: Every MARKER_STRIDE-th drawn point of a link carries a curvature-coloured marker.
MARKER_STRIDE = 4


def _frame_data(shapes: MechanismShapes, k: int) -> list[dict]:
    """The trace updates of frame ``k``, in the order of :func:`mechanism_figure`'s traces."""
    traces = []
    for name, pts in shapes.points.items():
        traces.append({"x": pts[k, :, 0], "y": pts[k, :, 1]})
        # A link that never bends (a rigid one) carries no curvature markers.
        marked = slice(0, None, MARKER_STRIDE) if np.any(shapes.curvature[name]) else slice(0)
        traces.append({"x": pts[k, marked, 0], "y": pts[k, marked, 1],
                       "marker": {"color": shapes.curvature[name][k, marked]}})
    traces.append({"x": shapes.joints[k, :, 0], "y": shapes.joints[k, :, 1]})
    return traces


def mechanism_figure(shapes: MechanismShapes, *, title: str = "", fps: float = 25.0):
    """The animated mechanism: one plotly frame per shape frame, play/pause buttons and a
    time slider; each link a line in its colour with markers coloured by its curvature."""
    import plotly.graph_objects as go

    from flexmech.viz.animation import curvature_limit, frame_label, view_box

    limit = curvature_limit(shapes)
    xmin, xmax, ymin, ymax = view_box(shapes)
    first = _frame_data(shapes, 0)
    data = []
    for i, name in enumerate(shapes.points):
        line, marks = first[2 * i], first[2 * i + 1]
        data.append(go.Scatter(x=line["x"], y=line["y"], mode="lines", name=name,
                               legendgroup=name, line={"color": LINK_COLOURS[name], "width": 4},
                               hoverinfo="skip"))
        data.append(go.Scatter(
            x=marks["x"], y=marks["y"], mode="markers", name=f"{name} curvature",
            legendgroup=name, showlegend=False,
            marker={"size": 9, "color": marks["marker"]["color"], "colorscale": CURVATURE_SCALE,
                    "cmin": -limit, "cmax": limit, "showscale": i == 0,
                    "line": {"color": "#333333", "width": 0.8},
                    "colorbar": {"title": {"text": "u'' [1/m]"}}},
            hovertemplate=f"{name}<br>x=%{{x:.4f}} m, y=%{{y:.4f}} m<br>u''=%{{marker.color:.4g}}"
                          " 1/m<extra></extra>"))
    data.append(go.Scatter(x=first[-1]["x"], y=first[-1]["y"], mode="markers",
                           name="joints O2, A, B, O4",
                           marker={"size": 10, "color": "white",
                                   "line": {"color": "black", "width": 2}}))
    frames = [go.Frame(name=str(k), data=_frame_data(shapes, k),
                       layout={"title": {"text": f"{title}<br><sub>{frame_label(shapes, k)}"
                                                 "</sub>"}})
              for k in range(shapes.time.size)]
    step_ms = 1000.0 / fps
    play = {"label": "Play", "method": "animate",
            "args": [None, {"frame": {"duration": step_ms, "redraw": True}, "fromcurrent": True,
                            "transition": {"duration": 0}, "mode": "immediate"}]}
    pause = {"label": "Pause", "method": "animate",
             "args": [[None], {"frame": {"duration": 0, "redraw": True}, "mode": "immediate",
                               "transition": {"duration": 0}}]}
    steps = [{"label": f"{shapes.time[k]:.2f}", "method": "animate",
              "args": [[str(k)], {"frame": {"duration": 0, "redraw": True},
                                  "mode": "immediate", "transition": {"duration": 0}}]}
             for k in range(shapes.time.size)]
    figure = go.Figure(data=data, frames=frames)
    figure.update_layout(
        title={"text": f"{title}<br><sub>{frame_label(shapes, 0)}</sub>"},
        xaxis={"range": [xmin, xmax], "title": "x [m]", "constrain": "domain"},
        yaxis={"range": [ymin, ymax], "title": "y [m]", "scaleanchor": "x", "scaleratio": 1},
        height=620, template="plotly_white", margin={"l": 60, "r": 20, "t": 80, "b": 40},
        legend={"orientation": "h", "x": 1.0, "xanchor": "right", "y": 1.0, "yanchor": "bottom"},
        updatemenus=[{"type": "buttons", "direction": "left", "showactive": False,
                      "x": 0.0, "y": -0.08, "xanchor": "left", "yanchor": "top",
                      "buttons": [play, pause]}],
        sliders=[{"active": 0, "steps": steps, "x": 0.16, "len": 0.84, "y": -0.06,
                  "currentvalue": {"prefix": "t = ", "suffix": " s"},
                  "transition": {"duration": 0}}])
    return figure


def mechanism_page(shapes: MechanismShapes, *, title: str = "", fps: float = 25.0) -> str:
    """A self-contained HTML page holding only the animated mechanism (plotly inlined)."""
    figure = mechanism_figure(shapes, title=title, fps=fps)
    body = figure.to_html(full_html=False, include_plotlyjs=True, div_id="mechanism",
                          auto_play=False, post_script=COUNTER_SCRIPT)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title or "flexmech")}</title>
<style>{STYLE}</style></head><body>
<p><span id="frame-status">frame <span id="frame-counter">0</span> of
{shapes.time.size - 1}</span></p>
{body}
</body></html>
"""


def report_figures(run: RecordedRun, *, max_frames: int = 150,
                   exaggeration: float | None = None) -> dict[str, Any]:
    """``{"time_series", "mechanism", "shapes"}``: the two figures and the drawn shapes."""
    indices = frame_indices(run.time, fps=25.0, speed=1.0, max_frames=max_frames)
    shapes = shapes_of_run(run, indices)
    factor = exaggeration or auto_exaggeration(shapes)
    drawn = exaggerated(shapes, factor)
    return {"time_series": time_series_figure(run),
            "mechanism": mechanism_figure(drawn, title=_title(run)), "shapes": drawn}


def _title(run: RecordedRun) -> str:
    summary = run.summary
    if run.kind == "closed-loop":
        return f"closed loop: {summary.get('controller')} on the {run.plant}"
    return f"open loop: drive {summary.get('drive')}"


def _table(rows: list[tuple[str, str]]) -> str:
    body = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>"
                   for k, v in rows)
    return f"<table>{body}</table>"


STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0 auto;
       max-width: 1100px; padding: 0 20px 40px; color: #222; }
h1 { font-size: 1.5em; margin-top: 1em; } h2 { font-size: 1.2em; margin-top: 1.6em;
     border-bottom: 1px solid #ddd; padding-bottom: 4px; }
table { border-collapse: collapse; font-size: 0.9em; }
th, td { text-align: left; padding: 3px 12px 3px 0; vertical-align: top; }
th { font-weight: 600; color: #444; white-space: nowrap; }
pre { background: #f6f6f6; padding: 10px; font-size: 0.8em; max-height: 420px; overflow: auto; }
.columns { display: flex; gap: 40px; flex-wrap: wrap; }
#frame-status { font-family: monospace; color: #555; }
"""

# Keeps a visible frame counter in step with the animation (and exposes it to tests), and
# keeps plotly's signal for an interrupted animation out of the console: Plotly.animate rejects
# the promise of an animation that Pause or the slider interrupts, with no reason, on purpose
# (plotly.js issue 2438), and its buttons do not catch it. Only that reason-less rejection is
# silenced; any other error still reaches the console.
COUNTER_SCRIPT = """
window.addEventListener('unhandledrejection', function (event) {
  if (event.reason === undefined) { event.preventDefault(); }
});
var gd = document.getElementById('{plot_id}');
var counter = document.getElementById('frame-counter');
function show(name) { counter.textContent = name; }
gd.on('plotly_animatingframe', function (e) { show(e.name); });
gd.on('plotly_sliderchange', function (e) { show(String(e.step._index)); });
"""


def report_html(run: RecordedRun, *, max_frames: int = 150,
                exaggeration: float | None = None) -> str:
    """The report page as one string (every script and style inline)."""
    figures = report_figures(run, max_frames=max_frames, exaggeration=exaggeration)
    shapes = figures["shapes"]
    record = run.summary.get("provenance", {})
    meta = [("folder", str(run.folder)), ("run", f"{run.kind}, {run.plant}"),
            ("command", str(record.get("command", ""))), ("date", str(record.get("date", ""))),
            ("flexmech", str(record.get("flexmech_version", ""))),
            ("python", str(record.get("python", ""))),
            ("preset", str(record.get("preset", ""))), ("seed", str(record.get("seed", "")))]
    meta += [(name, str(version)) for name, version in record.get("libraries", {}).items()]
    animation = figures["mechanism"].to_html(full_html=False, include_plotlyjs=True,
                                             div_id="mechanism", auto_play=False,
                                             post_script=COUNTER_SCRIPT)
    series = figures["time_series"].to_html(full_html=False, include_plotlyjs=False,
                                            div_id="time-series")
    gap = float(shapes.closure_gap.max())
    angle_span = math.degrees(float(shapes.crank_angle[-1] - shapes.crank_angle[0]))
    notes = (f"{shapes.time.size} frames (t = {shapes.time[0]:g} .. {shapes.time[-1]:g} s, crank "
             f"turned {angle_span:.1f} deg). Links drawn to scale; each link's deflection from "
             f"its chord is magnified x{shapes.exaggeration:g}, the joints are where the loop "
             f"closure puts them (largest gap of the drawn chain at B: {gap:.1e} m).")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>flexmech report: {html.escape(run.folder.name)}</title>
<style>{STYLE}</style></head>
<body>
<h1>flexmech report: {html.escape(_title(run))}</h1>
<div class="columns"><div><h2>Run</h2>{_table(meta)}</div>
<div><h2>Headline metrics</h2>{_table(headline_metrics(run.summary))}</div></div>
<h2>Mechanism</h2>
<p>{html.escape(notes)} <span id="frame-status">frame <span id="frame-counter">0</span>
of {shapes.time.size - 1}</span></p>
{animation}
<h2>Time series</h2>
{series}
<h2>Effective config (config.toml)</h2>
<details open><summary>config.toml: <code>flexmech simulate --config config.toml</code> runs it
again</summary><pre>{html.escape(run.config_text)}</pre></details>
</body></html>
"""
