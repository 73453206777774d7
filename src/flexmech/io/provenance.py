"""What a result was run with: flexmech's version, the command, the date and the effective config.

Every result folder holds ``config.toml``, the effective config (the preset with every
``--config`` and ``--set`` applied), which ``--config config.toml`` runs again; every JSON
summary holds :func:`provenance` under ``"provenance"`` and every NetCDF file the attributes of
:func:`netcdf_attributes` (CF conventions: ``Conventions``, ``history``, ``source``).
"""

from __future__ import annotations

import datetime
import platform
import shlex
from collections.abc import Mapping, Sequence
from typing import Any

#: The CF conventions version the NetCDF files follow.
CONVENTIONS = "CF-1.10"


def provenance(config: Mapping[str, Any], argv: Sequence[str] | None) -> dict[str, Any]:
    """The run's provenance: version, command line, UTC date, preset, seed and the effective
    config (as a nested dict)."""
    import numba
    import numpy
    import scipy

    from flexmech import __version__

    return {"flexmech_version": __version__,
            "command": shlex.join(["flexmech", *(argv or [])]),
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "preset": config.get("preset"),
            "seed": config.get("simulation", {}).get("seed"),
            "python": platform.python_version(),
            "libraries": {"numpy": numpy.__version__, "scipy": scipy.__version__,
                          "numba": numba.__version__},
            "config": dict(config)}


def netcdf_attributes(record: Mapping[str, Any]) -> dict[str, str]:
    """Global NetCDF attributes of a :func:`provenance` record: CF's ``Conventions``,
    ``history`` (date and command line) and ``source``, the ACDD ``date_created``, and the
    record's own fields (``flexmech_version``, ``flexmech_command``, ``flexmech_seed`` where the
    run has one, ``flexmech_config``: the effective config as TOML text)."""
    from flexmech.io.config import dumps

    attrs = {"Conventions": CONVENTIONS,
             "history": f"{record['date']}: {record['command']}",
             "source": f"flexmech {record['flexmech_version']}",
             "date_created": record["date"],
             "flexmech_version": record["flexmech_version"],
             "flexmech_command": record["command"]}
    if record.get("seed") is not None:
        attrs["flexmech_seed"] = str(record["seed"])
    attrs["flexmech_config"] = dumps(record["config"])
    return attrs
