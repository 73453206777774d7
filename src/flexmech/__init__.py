"""flexmech: planar mechanisms with structurally flexible links (after K.-S. Cho, McGill 1995).

The curated public API; see the README for the command line. The names are imported on first
use (PEP 562), so that ``import flexmech`` -- and every ``flexmech`` command, which imports this
package first -- does not pay for SciPy submodules a command does not need. Importing flexmech
changes nothing in the importing process: no environment variable, BLAS thread count, Numba
setting or Matplotlib backend (the ``flexmech`` command limits BLAS to one thread around its own
work: :func:`flexmech._environment.command_settings`).
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: Public name -> module that defines it.
_EXPORTS = {
    "FourBarSystem": "flexmech.api",
    "RotatingBeamSystem": "flexmech.api",
    "simulate": "flexmech.api",
    "BeamProperties": "flexmech.beams",
    "CubicSplineBeam": "flexmech.beams",
    "NormalModeBeam": "flexmech.beams",
    "StateFeedbackDesign": "flexmech.control.design",
    "lq_design": "flexmech.control.design",
    "kalman": "flexmech.control.lq",
    "lqg": "flexmech.control.lq",
    "lqr": "flexmech.control.lq",
    "StateSpaceModel": "flexmech.linear.state_space",
    "ConfigError": "flexmech.errors",
    "DesignError": "flexmech.errors",
    "FlexmechError": "flexmech.errors",
    "ModelError": "flexmech.errors",
    "SimulationError": "flexmech.errors",
    "load_config": "flexmech.io.config",
    "RotatingBeam": "flexmech.mechanisms.rotating_beam",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> object:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'flexmech' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
