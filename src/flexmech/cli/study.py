"""``flexmech study``: reproduce a figure of the thesis as PNG + CSV + JSON."""

from __future__ import annotations

import argparse

from flexmech.cli.common import (
    add_config_options,
    add_json,
    config_from_args,
    progress,
    with_progress,
)
from flexmech.io.config import SCHEMA_PRESETS
from flexmech.studies import all_studies, get_study, split_timing, write_study

HELP = "run a thesis study (figure) and write PNG, CSV and JSON"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("study", help=HELP, description=HELP + "; `--list` shows them.")
    p.add_argument("name", nargs="?", help="study name, e.g. fig5.6")
    p.add_argument("--list", action="store_true", help="list the studies")
    p.add_argument("--out", default="flexmech-out", metavar="DIR",
                   help="output folder (default ./flexmech-out)")
    add_config_options(p, "the study's model preset")
    add_json(p)
    p.set_defaults(handler=with_progress(run))


def run(args: argparse.Namespace):
    if args.list or not args.name:
        studies = all_studies()
        rows = [{"name": s.name, "title": s.title, "model": s.model} for s in studies.values()]
        return {"studies": rows}, "\n".join(f"{r['name']:<12} {r['title']}" for r in rows)
    study = get_study(args.name)
    from flexmech.io.results import output_folder

    # Checked and locked before the study is computed, held to the end (io.results notes).
    with output_folder(args.out) as out:
        return _run_study(args, study, out)


def _run_study(args: argparse.Namespace, study, out):
    config = None
    if study.model is not None:
        config = config_from_args(args, study.model,
                                  study.preset or SCHEMA_PRESETS[study.model])
    progress(args, f"{study.name}: computing {study.title}")
    data = study.compute(config)
    progress(args, "")
    paths = write_study(study, data, study.plot(data), out)
    results, timing = split_timing(data.summary)
    payload = {"study": study.name, "files": [str(p) for p in paths], "summary": results,
               "timing": timing}
    return payload, f"{study.name}: {study.title}\n" + "\n".join(f"  wrote {p}" for p in paths)
