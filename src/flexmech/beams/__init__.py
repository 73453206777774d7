"""Beam discretizations of Chapter 2: cubic splines with curvature coordinates, normal modes."""

from flexmech.beams.damping import DAMPING_MODELS, modal_damping_matrix
from flexmech.beams.modes import NormalModeBeam, eigenvalues
from flexmech.beams.properties import BOUNDARY_CONDITIONS, BeamProperties
from flexmech.beams.splines import CubicSplineBeam, natural_frequencies, node_positions

__all__ = ["BOUNDARY_CONDITIONS", "DAMPING_MODELS", "BeamProperties", "CubicSplineBeam",
           "NormalModeBeam", "eigenvalues", "modal_damping_matrix", "natural_frequencies",
           "node_positions"]
