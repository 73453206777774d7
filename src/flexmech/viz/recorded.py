"""A result folder of ``flexmech simulate --out``, read back and checked.

A result folder holds ``config.toml`` (the effective config), ``summary.json`` (headline
numbers and provenance) and ``fourbar.nc`` (the time series; ``fourbar.csv`` holds the same
columns without the node abscissae). Both the open loop (``--drive``) and the closed loop
(``--controller``, on any ``--plant``) write this set (:mod:`flexmech.cli.simulate`).

The mechanism that is drawn is the one that ran: the design model for the open loop and for
``--plant design``, the ``[plant]`` truth model (:func:`flexmech.io.config.plant_config`)
otherwise. Its flexible links take the node abscissae recorded in ``fourbar.nc``: for a
flexmech plant they are its spline nodes, so the recorded nodal curvatures are its elastic
coordinates exactly; for ``--plant exudyn-ancf`` they are the boundaries of Exudyn's elements,
and the drawn shape is the cubic spline (Sec. 2.4, same boundary conditions) through Exudyn's
curvatures there -- Exudyn's nodal positions are not recorded.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flexmech.errors import ConfigError, field_error
from flexmech.mechanisms.fourbar.geometry import LINK_NAMES, FourBar

#: The files every result folder of ``flexmech simulate --out`` holds and the viewer reads.
RESULT_FILES = ("config.toml", "summary.json", "fourbar.nc")
FIX = "give a folder written by `flexmech simulate --out DIR`"


@dataclass(frozen=True)
class RecordedRun:
    """One recorded run.

    Attributes
    ----------
    folder : Path
    kind : {"open-loop", "closed-loop"}
    config : dict
        The effective config (``config.toml``).
    config_text : str
        ``config.toml`` as written.
    summary : dict
        ``summary.json``.
    time : (K,) array [s]
    crank_angle : (K,) array
        ``theta2`` [rad].
    series : dict name -> (values (K,), unit)
        Every one-dimensional time series of ``fourbar.nc``.
    curvatures : dict link -> (K, n_link) array
        Nodal curvatures [1/m] of each flexible link, ends included.
    abscissae : dict link -> (n_link,) array
        Where along the link [m] ``curvatures`` are.
    fourbar : FourBar
        The mechanism that ran, its flexible links' nodes at ``abscissae``.
    plant : str
        What ran: ``"design model"``, ``"flexmech truth plant"`` or ``"exudyn-ancf"``.
    """

    folder: Path
    kind: str
    config: dict[str, Any]
    config_text: str
    summary: dict[str, Any]
    time: np.ndarray
    crank_angle: np.ndarray
    series: dict[str, tuple[np.ndarray, str]]
    curvatures: dict[str, np.ndarray]
    abscissae: dict[str, np.ndarray]
    fourbar: FourBar
    plant: str


def _bad(path: Path | str, rule: str, fix: str = FIX) -> ConfigError:
    return ConfigError(field_error("RESULT_DIR", rule, str(path), fix))


def read_result(folder: str | Path) -> RecordedRun:
    """Read and check a result folder.

    Raises
    ------
    ConfigError
        Naming the path and the rule: not a folder, a missing or unreadable file, a file that
        is not what ``flexmech simulate`` writes.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise _bad(folder, "must be an existing result folder" if not folder.exists()
                   else "must be a folder, not a file")
    missing = [name for name in RESULT_FILES if not (folder / name).is_file()]
    if missing:
        raise _bad(folder, f"must hold {', '.join(RESULT_FILES)} (missing {', '.join(missing)})")
    try:
        config_text = (folder / "config.toml").read_text()
        config = tomllib.loads(config_text)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise _bad(folder / "config.toml", f"must be readable TOML ({error})") from None
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise _bad(folder / "summary.json", f"must be readable JSON ({error})") from None
    if config.get("model") != "fourbar" or not isinstance(summary, dict):
        raise _bad(folder / "config.toml", "must be the config of a four-bar run (model = "
                   f"\"fourbar\"; got model = {config.get('model')!r})")
    kind = "closed-loop" if "controller" in summary else "open-loop"
    variables, coords = _read_netcdf(folder / "fourbar.nc")
    time = coords.get("time", (None,))[0]
    if time is None or "theta2" not in variables:
        raise _bad(folder / "fourbar.nc", "must hold the variables time and theta2")
    fourbar, plant = _mechanism(config, kind)
    curvatures, abscissae, links = {}, {}, {}
    for name, spec in zip(LINK_NAMES, fourbar.links, strict=True):
        if not spec.flexible:
            links[name] = spec
            continue
        if f"{name}_curvature" not in variables or f"{name}_node" not in coords:
            raise _bad(folder / "fourbar.nc", f"must hold {name}_curvature and {name}_node "
                       f"(the {name} is flexible in config.toml)")
        curvatures[name] = np.asarray(variables[f"{name}_curvature"][0], dtype=float)
        abscissae[name] = np.asarray(coords[f"{name}_node"][0], dtype=float)
        links[name] = dataclasses.replace(spec, nodes=tuple(abscissae[name]))
    try:
        fourbar = dataclasses.replace(fourbar, **links)
    except ConfigError as error:
        raise _bad(folder / "fourbar.nc", f"node abscissae do not fit the links ({error})") \
            from None
    series = {name: (np.asarray(values, dtype=float), unit)
              for name, (values, unit, dims) in variables.items() if dims == ("time",)}
    return RecordedRun(folder=folder, kind=kind, config=config, config_text=config_text,
                       summary=summary, time=np.asarray(time, dtype=float),
                       crank_angle=series["theta2"][0], series=series, curvatures=curvatures,
                       abscissae=abscissae, fourbar=fourbar, plant=plant)


def _read_netcdf(path: Path) -> tuple[dict[str, tuple], dict[str, tuple]]:
    """``{name: (values, unit, dims)}`` of the data variables and of the coordinates."""
    import h5netcdf

    try:
        with h5netcdf.File(path, "r") as f:
            out: dict[str, tuple] = {}
            for name, var in f.variables.items():
                unit = var.attrs.get("units", "")
                out[name] = (np.asarray(var[...]), str(unit), tuple(var.dimensions))
            dims = set(f.dimensions)
    except OSError as error:
        raise _bad(path, f"must be a NetCDF file written by flexmech ({error})") from None
    coords = {name: value for name, value in out.items() if name in dims}
    return {n: v for n, v in out.items() if n not in dims}, coords


def _mechanism(config: dict[str, Any], kind: str) -> tuple[FourBar, str]:
    from flexmech.io.config import plant_config
    from flexmech.mechanisms.fourbar.geometry import from_config

    plant = config.get("simulation", {}).get("plant", "design")
    try:
        if kind == "open-loop" or plant == "design":
            return from_config(config), "design model"
        label = "exudyn-ancf" if plant == "exudyn-ancf" else "flexmech truth plant"
        return from_config(plant_config(config)), label
    except (ConfigError, KeyError, TypeError) as error:
        raise ConfigError(field_error("RESULT_DIR", "config.toml must describe a valid four-bar "
                                      f"({error})", str(config.get("preset")), FIX)) from None
