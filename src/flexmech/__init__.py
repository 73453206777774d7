"""flexmech: planar mechanisms with structurally flexible links (after K.-S. Cho, McGill 1995).

The curated public API; see the README for the command line.
"""

import flexmech._blas  # noqa: F401  (first: sets the BLAS thread count before NumPy loads)
from flexmech.beams import BeamProperties, CubicSplineBeam, NormalModeBeam
from flexmech.control.design import StateFeedbackDesign, lq_design
from flexmech.control.lq import kalman, lqg, lqr
from flexmech.control.lti import StateSpaceModel
from flexmech.errors import ConfigError, DesignError, FlexmechError, ModelError, SimulationError
from flexmech.io.config import load_config
from flexmech.mechanisms.rotating_beam import RotatingBeam

__version__ = "0.1.0"

__all__ = ["BeamProperties", "ConfigError", "CubicSplineBeam", "DesignError", "FlexmechError",
           "ModelError", "NormalModeBeam", "RotatingBeam", "SimulationError",
           "StateFeedbackDesign", "StateSpaceModel", "kalman", "load_config", "lq_design", "lqg",
           "lqr"]
