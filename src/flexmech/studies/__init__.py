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


def write_study(study: Study, data: StudyData, figure, out_dir: str | Path) -> list[Path]:
    """Write ``NAME.png``, ``NAME[-table].csv`` and ``NAME.json`` into ``out_dir`` atomically."""
    from flexmech.io.results import write_csv, write_figure, write_json

    out = Path(out_dir)
    paths = []
    for table, columns in data.tables.items():
        suffix = "" if len(data.tables) == 1 else f"-{table}"
        paths.append(write_csv(out / f"{study.name}{suffix}.csv", columns, data.units))
    if figure is not None:
        paths.append(write_figure(out / f"{study.name}.png", figure))
    summary = {"study": study.name, "title": study.title, **data.summary,
               "files": [p.name for p in paths] + [f"{study.name}.json"]}
    paths.append(write_json(out / f"{study.name}.json", summary))
    return paths
