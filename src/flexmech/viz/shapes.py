"""The deformed four-bar at each recorded instant, from the recorded elastic coordinates.

Nothing here re-derives the kinematics: the rigid chain (the ERLS, Sec. 3.2) comes from the
loop closure :func:`flexmech.mechanisms.fourbar.kinematics.configuration` (eqs. 3.13-3.34,
3.72) and each link's material points from its floating frame,
``rho(x) = p + R(theta) r(x)``, ``r(x) = [x - s(x, q), Phi(x) q]`` (eqs. 3.68-3.69, 4.10), by
:meth:`flexmech.mechanisms.links.LinkModel.local_positions` with the link's own spline shape
functions (:meth:`flexmech.beams.CubicSplineBeam.shape`, Sec. 2.4). The curvature along a link
is ``Phi''(x) q``.

Exaggeration (for display only). A link's deflection is millimetres on links of tens of
centimetres; :func:`exaggerated` multiplies each drawn point's distance from its link's chord
(the ERLS line between its two joints) by a factor ``K`` and leaves the distance along the
chord as it is. The joints stay where the loop closure puts them, so the chain is drawn to
scale and closes at ``B``; ``K = 1`` is the true shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from flexmech.mechanisms.fourbar.dynamics import link_models
from flexmech.mechanisms.fourbar.geometry import LINK_NAMES, FourBar
from flexmech.mechanisms.fourbar.kinematics import Layout, configuration
from flexmech.mechanisms.links import rotation


@dataclass(frozen=True)
class MechanismShapes:
    """Drawn geometry of ``F`` frames.

    Attributes
    ----------
    time : (F,) array [s]
    crank_angle : (F,) array
        ``theta2`` [rad].
    joints : (F, 4, 2) array
        ``O2, A, B, O4`` [m] from the loop closure.
    points : dict link -> (F, P, 2) array
        Material points of crank, coupler and rocker [m] (``P`` abscissae, both ends included).
    curvature : dict link -> (F, P) array
        ``u''(x)`` [1/m] at those points (zero on a rigid link).
    abscissae : dict link -> (P,) array
        Undeformed abscissae [m] of the points.
    exaggeration : float
        Factor on the distance from each link's chord (1: the true shape).
    """

    time: np.ndarray
    crank_angle: np.ndarray
    joints: np.ndarray
    points: dict[str, np.ndarray]
    curvature: dict[str, np.ndarray]
    abscissae: dict[str, np.ndarray]
    exaggeration: float = 1.0

    @property
    def closure_gap(self) -> np.ndarray:
        """(F,) distance [m] between the coupler's and the rocker's drawn distal ends (both
        at ``B`` when the loop closes)."""
        return np.linalg.norm(self.points["coupler"][:, -1] - self.points["rocker"][:, -1],
                              axis=-1)

    def chord_offsets(self) -> dict[str, np.ndarray]:
        """(F, P) signed distance [m] of each drawn point from its link's chord (positive to
        the left of the chord directed from the proximal to the distal joint)."""
        return {name: _chord_frame(pts)[2] for name, pts in self.points.items()}


def deformed_shapes(fourbar: FourBar, time: np.ndarray, phi: np.ndarray, *,
                    points_per_link: int = 41) -> MechanismShapes:
    """The true (unexaggerated) shapes for independent coordinates ``phi``.

    Parameters
    ----------
    fourbar : FourBar
    time : (F,) array [s]
    phi : (F, r) array
        ``[theta2, q2, q3, q4]`` at each frame (eq. 3.76).
    points_per_link : int
        Abscissae per link (equally spaced, ends included), >= 2.

    Raises
    ------
    ModelError
        When the loop cannot close at a frame's crank angle.
    """
    phi = np.atleast_2d(np.asarray(phi, dtype=float))
    time = np.asarray(time, dtype=float)
    layout = Layout.of(fourbar)
    configs = [configuration(fourbar, row) for row in phi]
    Z = np.stack([c.Z for c in configs])
    joints = np.stack([c.joints for c in configs])
    points, curvature, abscissae = {}, {}, {}
    for i, (name, model) in enumerate(zip(LINK_NAMES, link_models(fourbar), strict=True)):
        xs = np.linspace(0.0, model.length, points_per_link)
        q = Z[:, layout.elastic(i)]
        local = model.local_positions(xs, q)                          # (F, P, 2)
        R = np.stack([rotation(theta) for theta in Z[:, layout.angle(i)]])
        points[name] = Z[:, None, layout.position(i)] + np.einsum("fij,fpj->fpi", R, local)
        curvature[name] = (q @ model.beam.shape(xs, 2).T if model.beam is not None
                           else np.zeros((len(configs), xs.size)))
        abscissae[name] = xs
    return MechanismShapes(time=time, crank_angle=phi[:, 0], joints=joints, points=points,
                           curvature=curvature, abscissae=abscissae)


def _chord_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Chord unit vector (F, 2), distance along it (F, P) and from it (F, P) of each point."""
    start = points[:, :1]
    chord = points[:, -1] - points[:, 0]
    e = chord / np.linalg.norm(chord, axis=-1, keepdims=True)
    n = np.stack([-e[:, 1], e[:, 0]], axis=-1)
    rel = points - start
    return e, np.einsum("fpi,fi->fp", rel, e), np.einsum("fpi,fi->fp", rel, n)


def exaggerated(shapes: MechanismShapes, factor: float) -> MechanismShapes:
    """``shapes`` with every point's distance from its link's chord multiplied by ``factor``
    (the joints and the distances along the chords unchanged)."""
    if not (math.isfinite(factor) and factor > 0):
        raise ValueError(f"`factor` must be a positive finite number (got {factor!r})")
    points = {}
    for name, pts in shapes.points.items():
        e, along, across = _chord_frame(pts)
        n = np.stack([-e[:, 1], e[:, 0]], axis=-1)
        points[name] = (pts[:, :1] + along[..., None] * e[:, None]
                        + factor * across[..., None] * n[:, None])
    return replace(shapes, points=points, exaggeration=shapes.exaggeration * factor)


def auto_exaggeration(shapes: MechanismShapes, fraction: float = 0.05) -> float:
    """A round factor (1, 2, 5 x 10^k, >= 1) that draws the largest deflection from a chord at
    about ``fraction`` of the longest link; 1 when nothing deflects."""
    offsets = shapes.chord_offsets()
    largest = max(float(np.max(np.abs(v))) for v in offsets.values())
    longest = max(float(np.max(np.linalg.norm(p[:, -1] - p[:, 0], axis=-1)))
                  for p in shapes.points.values())
    if largest <= 1e-9 * longest:
        return 1.0
    raw = fraction * longest / largest
    if raw <= 1:
        return 1.0
    exponent = math.floor(math.log10(raw))
    mantissa = max(m for m in (1, 2, 5) if m * 10**exponent <= raw)
    return float(mantissa * 10**exponent)


def frame_indices(time: np.ndarray, *, fps: float, speed: float = 1.0,
                  max_frames: int | None = None) -> np.ndarray:
    """Indices of the recorded samples nearest to the frame times ``t0 + k speed / fps``
    (``speed`` simulated seconds per second of playback), at most ``max_frames`` of them
    (spread evenly over the run), always the first and the last sample."""
    time = np.asarray(time, dtype=float)
    if time.size == 1:
        return np.array([0])
    step = speed / fps
    count = int(math.floor((time[-1] - time[0]) / step * (1 + 1e-12))) + 1   # 0.3 / 0.05 = 5.99..
    if max_frames is not None:
        count = min(count, max_frames)
    wanted = np.linspace(time[0], time[-1], max(count, 2))
    indices = np.clip(np.searchsorted(time, wanted), 0, time.size - 1)
    left = np.clip(indices - 1, 0, time.size - 1)
    nearer_left = np.abs(time[left] - wanted) < np.abs(time[indices] - wanted)
    return np.unique(np.where(nearer_left, left, indices))


def coordinates_of_run(run) -> np.ndarray:
    """(K, r) ``phi = [theta2, q2, q3, q4]`` of a :class:`~flexmech.viz.recorded.RecordedRun`:
    the recorded nodal curvatures at each flexible link's coordinate nodes (Sec. 2.4: the
    spline's coordinates are those curvatures)."""
    columns = [run.crank_angle[:, None]]
    for name, beam in zip(LINK_NAMES, run.fourbar.beams, strict=True):
        if beam is not None:
            columns.append(run.curvatures[name][:, beam.coordinate_nodes])
    return np.hstack(columns)


def shapes_of_run(run, indices: np.ndarray | None = None, *,
                  points_per_link: int = 41) -> MechanismShapes:
    """:func:`deformed_shapes` of a recorded run at the sample ``indices`` (default all)."""
    phi = coordinates_of_run(run)
    indices = np.arange(run.time.size) if indices is None else np.asarray(indices)
    return deformed_shapes(run.fourbar, run.time[indices], phi[indices],
                           points_per_link=points_per_link)
