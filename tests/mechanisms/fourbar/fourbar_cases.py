"""Shared builders for the four-bar tests: the Table 7.1 linkage in several variants."""

from __future__ import annotations

import dataclasses

import numpy as np

from flexmech.mechanisms.fourbar.geometry import FourBar, LinkSpec

# Table 7.1 (Cho 1995): lengths [m], masses per length [kg/m] (link mass / length), EI [N m^2].
A1, A2, A3, A4 = 0.4, 0.2321, 0.7169, 0.6867
EI = 4.7925
JOINT = 0.0613


def table_7_1(*, crank_flexible: bool = False, nodes: tuple[int, int, int] = (5, 5, 5),
              branch: int = -1, chord_shortening: bool = False, damping: float = 0.0,
              ei_scale: float = 1.0, flexible: bool = True) -> FourBar:
    """The Table 7.1 linkage; ``flexible=False`` makes every link rigid."""
    def link(length, mpl, flex, n, prox, dist):
        return LinkSpec(length, mpl, flex and flexible, n, EI * ei_scale, damping, prox, dist)

    return FourBar(A1, link(A2, 0.24429, crank_flexible, nodes[0], 0.0, JOINT),
                   link(A3, 0.24411, True, nodes[1], 0.0, JOINT),
                   link(A4, 0.24407, True, nodes[2], JOINT, 0.0),
                   branch=branch, chord_shortening=chord_shortening)


def random_phi(fourbar: FourBar, rng: np.random.Generator, curvature: float = 0.2) -> np.ndarray:
    """Random crank angle and curvatures of size ``curvature`` [1/m] (tip deflections of a few
    millimetres, well inside the small-deflection range of the spline model)."""
    r = fourbar.num_dof
    return np.concatenate([[rng.uniform(0, 2 * np.pi)], curvature * rng.standard_normal(r - 1)])


VARIANTS = {
    "thesis": dict(crank_flexible=True),
    "chord": dict(crank_flexible=True, chord_shortening=True),
    "preset-like": dict(),
    "branch+1": dict(crank_flexible=True, branch=1, nodes=(4, 6, 3)),
    "rigid": dict(flexible=False),
}


def replace(fourbar: FourBar, **changes) -> FourBar:
    return dataclasses.replace(fourbar, **changes)
