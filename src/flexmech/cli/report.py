"""``flexmech report``: one self-contained HTML page about a result folder.

Reads a folder written by ``flexmech simulate --out DIR`` and writes one HTML file holding the
run's provenance (command, date, versions, seed), its headline metrics (``summary.json``), the
effective config (``config.toml``), interactive time series (crank speed, torque, midspan
curvatures, loop residual) and the animated deformed mechanism with play/pause and a time
slider (as ``flexmech animate`` draws it). Every script and style is inline (plotly's
JavaScript included, about 4.7 MB): the page opens offline. The file is written atomically.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from flexmech.cli.common import add_json, progress, table
from flexmech.errors import ConfigError, field_error, is_finite_number

HELP = "self-contained HTML report of a result folder (metrics, config, plots, animation)"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help=HELP, description=__doc__.split("\n\n", 1)[1])
    p.add_argument("result", metavar="RESULT_DIR", help="folder written by flexmech simulate --out")
    p.add_argument("-o", "--output", metavar="FILE.html",
                   help="the report (default RESULT_DIR/report.html)")
    p.add_argument("--exaggeration", type=float, metavar="K",
                   help="deflection magnification of the animation (default: automatic, as "
                        "flexmech animate)")
    p.add_argument("--max-frames", type=int, default=150, metavar="N",
                   help="animation frames, spread over the run (default 150)")
    add_json(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace):
    from flexmech.io.results import write_text
    from flexmech.viz.animation import check_output_file
    from flexmech.viz.recorded import read_result
    from flexmech.viz.report import report_html

    if args.exaggeration is not None and (not is_finite_number(args.exaggeration)
                                          or args.exaggeration <= 0):
        raise ConfigError(field_error("--exaggeration", "must be a positive number",
                                      args.exaggeration))
    if args.max_frames < 2:
        raise ConfigError(field_error("--max-frames", "must be at least 2", args.max_frames))
    output = check_output_file(args.output or Path(args.result) / "report.html",
                               suffixes=(".html",))
    recorded = read_result(args.result)
    progress(args, "building the report")
    page = report_html(recorded, max_frames=args.max_frames, exaggeration=args.exaggeration)
    write_text(output, page)
    progress(args, "")
    data = {"output": str(output), "bytes": len(page.encode()), "kind": recorded.kind,
            "plant": recorded.plant}
    return data, table([("written", f"{output} ({len(page.encode()) / 1e6:.1f} MB)"),
                        ("run", f"{recorded.kind}, {recorded.plant}")])
