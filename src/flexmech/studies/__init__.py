"""The thesis' studies as reproducible computations: each gives data, a figure and a summary.

A :class:`Study` pairs a ``compute(config) -> StudyData`` function (numbers only) with a
``plot(data) -> Figure`` function; :func:`write_study` saves ``NAME.png``, the plotted data as
CSV and ``NAME.json`` with the headline numbers. Study modules register themselves on import;
the modules are listed in ``STUDY_MODULES``.

``NAME.json`` holds results only, so that the same study writes a byte-identical file on every
run: what depends on the machine and the run (wall-clock seconds, realtime factors; the keys of
:data:`TIMING_KEYS`, wherever they appear in the summary) goes to ``NAME-timing.json`` instead,
under the same nesting.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexmech.errors import ConfigError, field_error

#: Modules that define studies (imported on first use).
STUDY_MODULES = ("flexmech.studies.ch5", "flexmech.studies.ch6",
                 "flexmech.studies.ch7_rotating_beam", "flexmech.studies.ch7_open_loop",
                 "flexmech.studies.ch7_fourbar", "flexmech.studies.spinup",
                 "flexmech.studies.robustness")


@dataclass(frozen=True)
class StudyData:
    """What a study computed: CSV tables (name -> columns), units, and a JSON summary."""

    tables: dict[str, dict[str, np.ndarray]]
    summary: dict[str, Any]
    units: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Study:
    """A named study. ``model`` is the config kind ``compute`` takes (None: no config) and
    ``preset`` the preset it starts from (default: the model's schema preset)."""

    name: str
    title: str
    compute: Callable[[dict | None], StudyData]
    plot: Callable[[StudyData], Any]
    model: str | None = "rotating-beam"
    preset: str | None = None


#: Summary keys whose values depend on the machine and the run, not on the study's inputs.
TIMING_KEYS = frozenset({"realtime_factor", "wall_time_s", "seconds"})


def split_timing(summary: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(results, timing)``: ``summary`` without the :data:`TIMING_KEYS` entries (at any
    depth of nested dicts), and those entries under the same nesting."""
    results: dict[str, Any] = {}
    timing: dict[str, Any] = {}
    for key, value in summary.items():
        if key in TIMING_KEYS:
            timing[key] = value
        elif isinstance(value, dict):
            inner, inner_timing = split_timing(value)
            results[key] = inner
            if inner_timing:
                timing[key] = inner_timing
        else:
            results[key] = value
    return results, timing


_REGISTRY: dict[str, Study] = {}


def register(study: Study) -> Study:
    _REGISTRY[study.name] = study
    return study


def all_studies() -> dict[str, Study]:
    """Every registered study, by name, in registration order."""
    for module in STUDY_MODULES:
        importlib.import_module(module)
    return dict(_REGISTRY)


def get_study(name: str) -> Study:
    studies = all_studies()
    if name not in studies:
        raise ConfigError(field_error("study", f"must be one of {list(studies)}", name,
                                      "see `flexmech study --list`"))
    return studies[name]


def write_study(study: Study, data: StudyData, figure, out_dir) -> list[Path]:
    """Write ``NAME.png``, ``NAME[-table].csv``, ``NAME.json`` (results) and, if the summary
    holds any, ``NAME-timing.json`` (:func:`split_timing`) into ``out_dir`` (a folder path, or
    an :class:`~flexmech.io.results.OutputFolder` the caller holds), all or nothing
    (:mod:`flexmech.io.results`)."""
    from flexmech.io.results import OutputFolder, output_folder, write_csv, write_figure, write_json

    if not isinstance(out_dir, OutputFolder):
        with output_folder(out_dir) as folder:
            return write_study(study, data, figure, folder)
    results, timing = split_timing(data.summary)
    names = [f"{study.name}{'' if len(data.tables) == 1 else f'-{table}'}.csv"
             for table in data.tables]
    names += [f"{study.name}.png"] if figure is not None else []
    names.append(f"{study.name}.json")
    if timing:
        names.append(f"{study.name}-timing.json")
    with out_dir.result_set(names) as staged:
        for name, columns in zip(names[:len(data.tables)], data.tables.values(), strict=True):
            write_csv(staged / name, columns, data.units)
        if figure is not None:
            write_figure(staged / f"{study.name}.png", figure)
        write_json(staged / f"{study.name}.json", {"study": study.name, "title": study.title,
                                                    **results, "files": names})
        if timing:
            write_json(staged / f"{study.name}-timing.json", {"study": study.name, **timing})
    return [out_dir.path / name for name in names]
