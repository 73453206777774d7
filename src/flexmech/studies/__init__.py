"""The thesis' studies as reproducible computations: each gives data, a figure and a summary.

A :class:`Study` pairs a ``compute(config) -> StudyData`` function (numbers only) with a
``plot(data) -> Figure`` function; :func:`write_study` saves ``NAME.png``, the plotted data as
CSV and ``NAME.json`` with the headline numbers. Study modules register themselves on import;
the modules are listed in ``STUDY_MODULES``.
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
    """Write ``NAME.png``, ``NAME[-table].csv`` and ``NAME.json`` into ``out_dir`` (a folder
    path, or an :class:`~flexmech.io.results.OutputFolder` the caller holds), all or nothing
    (:mod:`flexmech.io.results`)."""
    from flexmech.io.results import OutputFolder, output_folder, write_csv, write_figure, write_json

    if not isinstance(out_dir, OutputFolder):
        with output_folder(out_dir) as folder:
            return write_study(study, data, figure, folder)
    names = [f"{study.name}{'' if len(data.tables) == 1 else f'-{table}'}.csv"
             for table in data.tables]
    names += [f"{study.name}.png"] if figure is not None else []
    names.append(f"{study.name}.json")
    with out_dir.result_set(names) as staged:
        for name, columns in zip(names[:len(data.tables)], data.tables.values(), strict=True):
            write_csv(staged / name, columns, data.units)
        if figure is not None:
            write_figure(staged / f"{study.name}.png", figure)
        summary = {"study": study.name, "title": study.title, **data.summary, "files": names}
        write_json(staged / f"{study.name}.json", summary)
    return [out_dir.path / name for name in names]
