"""Drawing the deformed mechanism with matplotlib: one frame, or an animation of them.

Plot functions take :class:`~flexmech.viz.shapes.MechanismShapes` and return the figure (or
the ``FuncAnimation``) so that callers and tests can inspect them; :func:`write_animation`
saves one atomically as GIF (Pillow), MP4 (ffmpeg) or a self-contained HTML page.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
from pathlib import Path

import numpy as np

from flexmech.errors import ConfigError, field_error
from flexmech.viz.shapes import MechanismShapes

#: Output formats of :func:`write_animation`, by file suffix.
FORMATS = (".gif", ".mp4", ".html")
LINK_LABELS = {"crank": "crank", "coupler": "coupler", "rocker": "rocker"}


def curvature_limit(shapes: MechanismShapes) -> float:
    """Largest |curvature| [1/m] over all frames and links (the colour scale's half range)."""
    largest = max(float(np.max(np.abs(c))) for c in shapes.curvature.values())
    return largest if largest > 0 else 1.0


def view_box(shapes: MechanismShapes, margin: float = 0.08) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` [m] holding every drawn point of every frame."""
    everything = np.concatenate([p.reshape(-1, 2) for p in shapes.points.values()]
                                + [shapes.joints.reshape(-1, 2)])
    low, high = everything.min(axis=0), everything.max(axis=0)
    pad = margin * float(np.max(high - low))
    return low[0] - pad, high[0] + pad, low[1] - pad, high[1] + pad


def frame_label(shapes: MechanismShapes, frame: int) -> str:
    angle = math.degrees(shapes.crank_angle[frame]) % 360.0
    return (f"t = {shapes.time[frame]:.3f} s    crank angle {angle:5.1f} deg    "
            f"deflection x{shapes.exaggeration:g}")


def _segments(points: np.ndarray) -> np.ndarray:
    return np.stack([points[:-1], points[1:]], axis=1)


def _segment_values(values: np.ndarray) -> np.ndarray:
    return 0.5 * (values[:-1] + values[1:])


def mechanism_figure(shapes: MechanismShapes, frame: int = 0, *, title: str | None = None,
                     figsize: tuple[float, float] = (8.0, 5.6)):
    """The mechanism at one frame, to scale (equal axes, metres), the links coloured by their
    curvature. Returns ``(figure, artists)``; ``artists`` are updated by
    :func:`draw_frame`."""
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    figure = Figure(figsize=figsize, layout="constrained")
    ax = figure.add_subplot()
    xmin, xmax, ymin, ymax = view_box(shapes)
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, color="0.9", linewidth=0.6)
    ax.set_axisbelow(True)
    limit = curvature_limit(shapes)
    norm = Normalize(-limit, limit)
    ground = shapes.joints[0, [0, 3]]
    ax.plot(ground[:, 0], ground[:, 1], color="0.35", linewidth=1.2, linestyle=(0, (6, 3)),
            zorder=1)
    ax.plot(ground[:, 0], ground[:, 1], linestyle="none", marker="^", markersize=13,
            color="0.3", zorder=4)
    artists = {"chords": {}, "links": {}, "size": max(xmax - xmin, ymax - ymin)}
    for name, pts in shapes.points.items():
        (chord,) = ax.plot([], [], color="0.6", linewidth=0.8, linestyle=":", zorder=2)
        artists["chords"][name] = chord
        # A dark outline under the coloured line: a link at zero curvature (the colour
        # scale's light centre) stays visible.
        outline = LineCollection(_segments(pts[frame]), colors="0.15", linewidths=6.5,
                                 capstyle="round", zorder=3)
        ax.add_collection(outline)
        artists.setdefault("outlines", {})[name] = outline
        lines = LineCollection(_segments(pts[frame]), cmap="coolwarm", norm=norm, linewidths=4.0,
                               capstyle="round", zorder=3.5)
        lines.set_array(_segment_values(shapes.curvature[name][frame]))
        ax.add_collection(lines)
        artists["links"][name] = lines
    (joints,) = ax.plot([], [], linestyle="none", marker="o", markersize=7,
                        markerfacecolor="white", markeredgecolor="black", zorder=5)
    artists["joints"] = joints
    artists["labels"] = {name: ax.text(0, 0, LINK_LABELS[name], fontsize=9, color="0.25",
                                       ha="center", va="center", zorder=6)
                         for name in shapes.points}
    artists["status"] = ax.text(0.01, 0.99, "", transform=ax.transAxes, ha="left", va="top",
                                fontsize=10, family="monospace",
                                bbox={"facecolor": "white", "edgecolor": "0.8", "alpha": 0.9})
    colorbar = figure.colorbar(artists["links"]["coupler"], ax=ax, shrink=0.8, pad=0.02)
    colorbar.set_label("curvature u'' [1/m]")
    ax.set_title(title or "flexible four-bar (links drawn to scale, deflection exaggerated)",
                 fontsize=11)
    draw_frame(shapes, artists, frame)
    return figure, artists


def draw_frame(shapes: MechanismShapes, artists: dict, frame: int) -> list:
    """Move ``artists`` of :func:`mechanism_figure` to ``frame``; returns the changed artists."""
    changed = []
    for name, pts in shapes.points.items():
        current = pts[frame]
        artists["links"][name].set_segments(_segments(current))
        artists["outlines"][name].set_segments(_segments(current))
        artists["links"][name].set_array(_segment_values(shapes.curvature[name][frame]))
        ends = current[[0, -1]]
        artists["chords"][name].set_data(ends[:, 0], ends[:, 1])
        # The label beside the link, on the side away from the mechanism's centre, at a third
        # of the coupler (which crosses the rocker near their middles) and half of the others.
        anchor = current[int((current.shape[0] - 1) * (0.3 if name == "coupler" else 0.5))]
        chord = ends[1] - ends[0]
        normal = np.array([-chord[1], chord[0]]) / max(float(np.linalg.norm(chord)), 1e-12)
        if np.dot(anchor - shapes.joints[frame].mean(axis=0), normal) < 0:
            normal = -normal
        label = artists["labels"][name]
        label.set_position(anchor + 0.025 * artists["size"] * normal)
        label.set_horizontalalignment("left" if normal[0] > 0.3 else
                                      "right" if normal[0] < -0.3 else "center")
        label.set_verticalalignment("bottom" if normal[1] > 0.3 else
                                    "top" if normal[1] < -0.3 else "center")
        changed += [artists["links"][name], artists["outlines"][name], artists["chords"][name],
                    artists["labels"][name]]
    joints = shapes.joints[frame]
    artists["joints"].set_data(joints[1:3, 0], joints[1:3, 1])
    artists["status"].set_text(frame_label(shapes, frame))
    return changed + [artists["joints"], artists["status"]]


def mechanism_animation(shapes: MechanismShapes, *, fps: float = 25.0, title: str | None = None,
                        figsize: tuple[float, float] = (8.0, 5.6)):
    """A ``matplotlib.animation.FuncAnimation`` of every frame of ``shapes`` at ``fps``."""
    from matplotlib.animation import FuncAnimation

    figure, artists = mechanism_figure(shapes, 0, title=title, figsize=figsize)
    return FuncAnimation(figure, lambda k: draw_frame(shapes, artists, k),
                         frames=shapes.time.size, interval=1000.0 / fps, blit=False)


def ffmpeg_executable() -> str | None:
    """``ffmpeg`` on the PATH, else the binary of the optional ``imageio-ffmpeg`` package."""
    found = shutil.which("ffmpeg")
    if found:
        return found
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:
        return None


def check_output_file(path: str | Path, option: str = "-o",
                      suffixes: tuple[str, ...] = FORMATS) -> Path:
    """Refuse an output file that cannot be written, before anything is computed."""
    from flexmech.io.results import check_output_folder

    text = str(path)
    target = Path(text)
    if target.suffix.lower() not in suffixes:
        raise ConfigError(field_error(option, f"must end in {', '.join(suffixes)}", text,
                                      f"e.g. {option} run{suffixes[0]}"))
    if target.is_dir():
        raise ConfigError(field_error(option, "must be a file, not a folder", text,
                                      f"e.g. {option} {target / ('run' + target.suffix)}"))
    check_output_folder(target.parent if str(target.parent) else Path("."), option)
    if target.exists() and not os.access(target, os.W_OK):
        raise ConfigError(field_error(option, "must be writable", text,
                                      "choose a file you can write"))
    if target.suffix.lower() == ".mp4" and ffmpeg_executable() is None:
        raise ConfigError(field_error(option, ".mp4 needs ffmpeg, which is not installed", text,
                                      "pip install 'flexmech[video]' (ships ffmpeg), or apt-get "
                                      "install ffmpeg, or write .gif or .html"))
    return target


def write_animation(animation, path: str | Path, *, fps: float = 25.0, dpi: int = 100) -> Path:
    """Save ``animation`` atomically as ``.gif`` or ``.mp4`` (the suffix says which).

    An ``.html`` animation is the plotly page of :func:`flexmech.viz.report.mechanism_page`
    (matplotlib's own HTML loads its button icons from the network)."""
    import matplotlib
    from matplotlib.animation import FFMpegWriter, PillowWriter

    from flexmech.io.results import atomic_path

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"`path` must end in .gif or .mp4 (got {str(path)!r})")
    with atomic_path(path) as tmp:
        # The writers pick the format from the file name: write under the real suffix,
        # then move it onto the temporary file that atomic_path renames into place.
        work = tmp.with_name(tmp.name + suffix)
        try:
            if suffix == ".gif":
                animation.save(work, writer=PillowWriter(fps=fps), dpi=dpi)
            else:
                with matplotlib.rc_context({"animation.ffmpeg_path": ffmpeg_executable()}):
                    animation.save(work, writer=FFMpegWriter(fps=fps, codec="libx264",
                                                             extra_args=["-pix_fmt", "yuv420p"]),
                                   dpi=dpi)
            os.replace(work, tmp)
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(work)
    return path
