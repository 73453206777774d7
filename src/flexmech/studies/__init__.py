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


def write_study(study: Study, data: StudyData, figure, out_dir: str | Path) -> list[Path]:
    """Write ``NAME.png``, ``NAME[-table].csv``, ``NAME.json`` (results) and, if the summary
    holds any, ``NAME-timing.json`` (:func:`split_timing`) into ``out_dir``, each atomically."""
    from flexmech.io.results import write_csv, write_figure, write_json

    out = Path(out_dir)
    paths = []
    for table, columns in data.tables.items():
        suffix = "" if len(data.tables) == 1 else f"-{table}"
        paths.append(write_csv(out / f"{study.name}{suffix}.csv", columns, data.units))
    if figure is not None:
        paths.append(write_figure(out / f"{study.name}.png", figure))
    results, timing = split_timing(data.summary)
    names = [p.name for p in paths] + [f"{study.name}.json"]
    if timing:
        names.append(f"{study.name}-timing.json")
    paths.append(write_json(out / f"{study.name}.json", {"study": study.name,
                                                          "title": study.title, **results,
                                                          "files": names}))
    if timing:
        paths.append(write_json(out / f"{study.name}-timing.json",
                                {"study": study.name, **timing}))
    return paths
