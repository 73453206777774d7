"""Beam discretizations of Chapter 2: cubic splines with curvature coordinates, normal modes."""

from flexmech.beams.modes import NormalModeBeam, eigenvalues
from flexmech.beams.properties import BOUNDARY_CONDITIONS, BeamProperties
from flexmech.beams.splines import CubicSplineBeam, natural_frequencies, node_positions

__all__ = ["BOUNDARY_CONDITIONS", "BeamProperties", "CubicSplineBeam", "NormalModeBeam",
           "eigenvalues", "natural_frequencies", "node_positions"]
