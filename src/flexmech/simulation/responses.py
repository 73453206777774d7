"""What an open-loop run of the four-bar returns (:class:`FourBarResponse`), and its columns
for the result files (:func:`response_columns`). Apart from the runs, so that both the plain and
the compiled run (:mod:`flexmech.simulation.open_loop`, :mod:`flexmech.simulation.compiled_open_loop`)
return it without importing each other."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexmech.mechanisms.fourbar.dynamics import FourBarModel


@dataclass(frozen=True)
class FourBarResponse:
    """Result of :func:`flexmech.simulation.open_loop.simulate`.

    Attributes
    ----------
    time : (K,) array [s]
    phi, v : (K, r) arrays
        Independent coordinates ``[theta2, q2, q3, q4]`` and speeds.
    theta : (K, 3) array
        ``[theta2, theta3, theta4]`` [rad] (frame angles; theta3, theta4 are the ERLS angles).
    torque : (K,) array
        Crank torque [N m] (applied or, for a prescribed drive, required).
    loop_residual : (K,) array
        Max |constraint residual| [m] at each output time (rounding level when closed).
    drive : str
    nfev : int
    status : int
    message : str
    """

    time: np.ndarray
    phi: np.ndarray
    v: np.ndarray
    theta: np.ndarray
    torque: np.ndarray
    loop_residual: np.ndarray
    drive: str
    nfev: int
    status: int
    message: str

    @property
    def success(self) -> bool:
        return self.status == 0


def response_columns(model: FourBarModel, response: FourBarResponse
                     ) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Flat time-series columns of a response and their units (for CSV / NetCDF writers).

    Columns: ``time``, ``theta2``, ``theta3``, ``theta4``, ``crank_rate``, ``crank_torque``,
    ``loop_residual`` and, for every flexible link, ``<link>_curvature_<k>`` at node ``k``
    (ends included).
    """
    columns = {"time": response.time, "theta2": response.theta[:, 0],
               "theta3": response.theta[:, 1], "theta4": response.theta[:, 2],
               "crank_rate": response.v[:, 0], "crank_torque": response.torque,
               "loop_residual": response.loop_residual}
    units = {"time": "s", "theta2": "rad", "theta3": "rad", "theta4": "rad",
             "crank_rate": "rad/s", "crank_torque": "N m", "loop_residual": "m"}
    names = [n for n, b in zip(("crank", "coupler", "rocker"), model.fourbar.beams, strict=True)
             if b is not None]
    for name, curvature in zip(names, model.nodal_curvatures(response.phi), strict=True):
        for k in range(curvature.shape[1]):
            key = f"{name}_curvature_{k}"
            columns[key] = curvature[:, k]
            units[key] = "1/m"
    return columns, units
