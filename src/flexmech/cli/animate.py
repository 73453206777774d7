"""``flexmech animate``: the deformed mechanism of a result folder, as GIF, MP4 or HTML.

Reads a folder written by ``flexmech simulate --out DIR`` (open loop or closed loop, on any
``--plant``) and draws the four-bar at the recorded instants: the rigid chain from the loop
closure, each flexible link from its recorded nodal curvatures through its spline shape
functions, to scale (metres, equal axes), each link coloured by its curvature, with the time,
the crank angle and the exaggeration factor on every frame. The deflection (millimetres) is
drawn magnified by K about each link's chord, the joints where they are (K = 1: the true
shape). ``.gif`` needs only Pillow; ``.mp4`` needs ffmpeg (on the PATH, or
``pip install 'flexmech[video]'``); ``.html`` is one self-contained interactive page (plotly,
inlined: play/pause, a time slider, hover values; no network needed). Frames are the recorded
samples nearest to ``--speed / --fps`` apart.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from flexmech.cli.common import add_json, progress, table
from flexmech.errors import ConfigError, field_error, is_finite_number

HELP = "animate the deformed mechanism of a result folder (GIF, MP4 or self-contained HTML)"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("animate", help=HELP, description=__doc__.split("\n\n", 1)[1])
    p.add_argument("result", metavar="RESULT_DIR", help="folder written by flexmech simulate --out")
    p.add_argument("-o", "--output", metavar="FILE", help="FILE.gif, FILE.mp4 or FILE.html "
                   "(default RESULT_DIR/animation.gif)")
    p.add_argument("--exaggeration", type=float, metavar="K",
                   help="deflection magnification about each link's chord (default: a round "
                        "factor drawing the largest deflection at 5 %% of the longest link)")
    p.add_argument("--fps", type=float, default=25.0, metavar="N",
                   help="frames per second of playback (default 25)")
    p.add_argument("--speed", type=float, default=1.0, metavar="S",
                   help="simulated seconds per second of playback (default 1: real time)")
    p.add_argument("--max-frames", type=int, default=400, metavar="N",
                   help="at most N frames, spread over the run (default 400)")
    p.add_argument("--dpi", type=int, default=100, help="resolution of GIF and MP4 frames "
                   "(default 100: 800 x 560 pixels)")
    add_json(p)
    p.set_defaults(handler=run)


def check_playback(args: argparse.Namespace) -> None:
    problems = []
    for flag, value in (("--fps", args.fps), ("--speed", args.speed)):
        if not is_finite_number(value) or value <= 0:
            problems.append(field_error(flag, "must be a positive number", value))
    if args.exaggeration is not None and (not is_finite_number(args.exaggeration)
                                          or args.exaggeration <= 0):
        problems.append(field_error("--exaggeration", "must be a positive number (1: the true "
                                    "shape)", args.exaggeration))
    if args.max_frames < 2:
        problems.append(field_error("--max-frames", "must be at least 2", args.max_frames))
    if not 20 <= args.dpi <= 600:
        problems.append(field_error("--dpi", "must be between 20 and 600", args.dpi))
    if problems:
        raise ConfigError(problems)


def run(args: argparse.Namespace):
    from flexmech.viz.animation import check_output_file, mechanism_animation, write_animation
    from flexmech.viz.recorded import read_result
    from flexmech.viz.shapes import auto_exaggeration, exaggerated, frame_indices, shapes_of_run

    check_playback(args)
    recorded = read_result(args.result)
    output = check_output_file(args.output or Path(args.result) / "animation.gif")
    indices = frame_indices(recorded.time, fps=args.fps, speed=args.speed,
                            max_frames=args.max_frames)
    progress(args, f"rebuilding {indices.size} frames")
    shapes = shapes_of_run(recorded, indices)
    factor = args.exaggeration or auto_exaggeration(shapes)
    drawn = exaggerated(shapes, factor)
    title = _title(recorded)
    progress(args, f"writing {output}")
    if output.suffix.lower() == ".html":
        from flexmech.io.results import write_text
        from flexmech.viz.report import mechanism_page

        write_text(output, mechanism_page(drawn, title=title, fps=args.fps))
    else:
        animation = mechanism_animation(drawn, fps=args.fps, title=title)
        write_animation(animation, output, fps=args.fps, dpi=args.dpi)
    progress(args, "")
    data = {"output": str(output), "frames": int(indices.size), "exaggeration": factor,
            "fps": args.fps, "speed": args.speed, "kind": recorded.kind,
            "plant": recorded.plant,
            "time_span_s": [float(shapes.time[0]), float(shapes.time[-1])],
            "max_closure_gap_m": float(shapes.closure_gap.max())}
    text = table([("written", str(output)),
                  ("frames", f"{indices.size} at {args.fps:g} fps "
                             f"(t = {shapes.time[0]:g} .. {shapes.time[-1]:g} s)"),
                  ("deflection drawn", f"x{factor:g}"),
                  ("mechanism", f"{recorded.kind}, {recorded.plant}")])
    return data, text


def _title(recorded) -> str:
    summary = recorded.summary
    if recorded.kind == "closed-loop":
        what = f"closed loop, {summary.get('controller')} on the {recorded.plant}"
    else:
        what = f"open loop, drive {summary.get('drive')}"
    return f"{summary.get('preset', 'four-bar')}: {what}"
