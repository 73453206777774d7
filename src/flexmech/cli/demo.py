"""``flexmech demo``: the README's main command — run the studies and print headline numbers."""

from __future__ import annotations

import argparse
import time

from flexmech.cli.common import add_json, progress, table, with_progress
from flexmech.io.config import SCHEMA_PRESETS, load_config
from flexmech.studies import get_study, write_study

HELP = "run the thesis studies into ./flexmech-out and print a table of headline numbers"

#: Studies the demo runs, in order (each takes seconds at most; fig7.15's closed loops compile
#: their Numba kernels on the very first run, ~40 s once, then load them from the cache).
DEMO_STUDIES = ("fig5.3", "fig5.4", "fig5.5", "fig5.6", "fig5.7", "fig5.8", "fig6.4", "fig7.9",
                "fig7.15")


#: Headline of each study's summary in the demo table: study -> (label, text from summary).
HEADLINES = {
    "fig5.6": ("zeta spline / modes (Fig. 5.6)",
               lambda s: f"{s['zeta_ratio_spline_over_modes_min']:.3g} .. "
                         f"{s['zeta_ratio_spline_over_modes_max']:.3g} over v in [0.01, 1]"),
    "fig5.4": ("fraction of 1-1e4 rad/s with |S| < 0.5 (Fig. 5.4)",
               lambda s: f"splines {s['spline']['fraction_of_band_abs_S_below_0.5']:.2f}, "
                         f"modes {s['modes']['fraction_of_band_abs_S_below_0.5']:.2f}"),
    "fig6.4": ("Euler bound zeta_e / zeta at T = 1e-6 s (Fig. 6.4)",
               lambda s: f"{s['zeta_e_over_zeta_at_smallest_T']:.5f}; sampling must be faster "
                         f"than T = {s['unacceptable_above_T_s'] * 1e3:.2f} ms"),
    "fig7.9": ("rotating beam on a 17-node plant, hub angle + gauge (Fig. 7.9)",
               lambda s: f"tracking rms {s['hub_tracking_rms_error_rad']:.2e} rad, tip decay "
                         f"{s['tip_decay_time_to_5_percent_s']:.2f} s"),
    "fig7.15": ("four-bar on the truth plant, midspan rms PID / NOC-LQG (Fig. 7.15)",
                lambda s: f"coupler {s['rms_ratio_pid_over_noc_lqg_coupler']:.2f}x, rocker "
                          f"{s['rms_ratio_pid_over_noc_lqg_rocker']:.2f}x (thesis ~10); vibration "
                          f"{s['rms_vibration_ratio_pid_over_noc_lqg_coupler']:.2f}x / "
                          f"{s['rms_vibration_ratio_pid_over_noc_lqg_rocker']:.2f}x; speed error "
                          f"NOC-LQG {s['noc_lqg']['rms_speed_error_rad_s']:.3f}, PID "
                          f"{s['pid']['rms_speed_error_rad_s']:.3f} rad/s rms"),
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help=HELP, description=HELP)
    p.add_argument("--out", default="flexmech-out", metavar="DIR",
                   help="output folder (default ./flexmech-out)")
    p.add_argument("--only", nargs="*", metavar="STUDY", help="run only these studies")
    add_json(p)
    p.set_defaults(handler=with_progress(run))


def run(args: argparse.Namespace):
    """Each study's lines are printed as it finishes (not under ``--json``); the returned text
    is the closing table of headline numbers."""
    from flexmech.io.results import output_folder

    # Checked and locked before the studies are computed, held to the end (io.results notes).
    with output_folder(args.out) as out:
        return _run_demo(args, out)


def _run_demo(args: argparse.Namespace, out):
    from flexmech.studies import split_timing
    from flexmech.studies.ch5 import published_gain_check

    line = getattr(args, "progress_line", None)
    results = {}
    names = args.only or DEMO_STUDIES
    for i, name in enumerate(names, 1):
        study = get_study(name)
        progress(args, f"[{i}/{len(names)}] {name}: {study.title}")
        config = (load_config(preset=study.preset, model=study.model) if study.model else None)
        start = time.perf_counter()
        data = study.compute(config)
        paths = write_study(study, data, study.plot(data), out)
        summary, timing = split_timing(data.summary)
        results[name] = {"summary": summary, "timing": timing,
                         "files": [str(p) for p in paths], "seconds": time.perf_counter() - start}
        if not getattr(args, "json", False):
            text = study_lines(i, len(names), name, study.title, results[name])
            if line is not None:
                line.print(text)
            else:
                print(text, flush=True)
    check = published_gain_check(load_config(preset=SCHEMA_PRESETS["rotating-beam"]))
    rows = [("spline LQ gain vs eq. (5.35)",
             f"max relative error {check['max_relative_error']:.2e}")]
    for name, (label, describe) in HEADLINES.items():
        if name in results:
            rows.append((label, describe(results[name]["summary"])))
    rows.append(("output folder", str(out.path.resolve())))
    return {"gain_check": check, "studies": results, "out": str(out.path.resolve())}, table(rows)


def study_lines(index: int, count: int, name: str, title: str, result: dict) -> str:
    """The lines the demo prints when a study finishes: its headline (if it has one), files
    and time."""
    rows = []
    if name in HEADLINES:
        label, describe = HEADLINES[name]
        rows.append((f"  {label}", describe(result["summary"])))
    rows.append(("  wrote", f"{len(result['files'])} files in {result['seconds']:.2f} s"))
    return f"[{index}/{count}] {name}: {title}\n" + table(rows)
