"""Structural damping models of a beam: the Rayleigh dissipation ``D = 1/2 q_dot^T Lambda q_dot``.

Three models, chosen by :attr:`BeamProperties.damping_model`, each with one parameter:

* ``"slope-rate"`` (the thesis, eq. 4.3): ``D = 1/2 int c u_xt^2 dx``, so
  ``Lambda = int c Phi'^T Phi' dx``; parameter ``damping`` = ``c`` [N s]. On a pinned-pinned beam
  every mode gets the same ratio ``zeta = c / (2 sqrt(m EI))``; on a clamped-free beam the ratio
  varies from mode to mode and the modes couple slightly (docs/damping.md).
* ``"kelvin-voigt"`` (strain-rate, internal material damping): ``sigma = E (eps + eta eps_dot)``,
  so the bending moment is ``EI (u_xx + eta u_xxt)`` and ``D = 1/2 int eta EI u_xxt^2 dx``, i.e.
  ``Lambda = eta Omega``; parameter ``kelvin_voigt_time`` = ``eta`` [s]. Stiffness-proportional
  (Rayleigh ``beta``) damping: the undamped modes stay the modes and ``zeta_k = eta omega_k / 2``
  (Clough & Penzien, *Dynamics of Structures*, 2nd ed., Ch. 12, proportional damping matrices;
  Meirovitch, *Fundamentals of Vibrations*, proportional damping).
* ``"modal"``: the same ratio ``zeta`` on every mode of the discretized free-vibration problem
  ``(Omega, Gamma)`` of the link alone (its own boundary conditions, in its floating frame):
  ``Lambda = Gamma Phi diag(2 zeta omega_k) Phi^T Gamma`` with ``Phi`` the Gamma-normalized
  eigenvectors (Clough & Penzien, Ch. 12, the superposition of modal damping matrices);
  parameter ``modal_damping_ratio`` = ``zeta`` [-].

A mode with ``omega_k = 0`` (a rigid-body mode) gets no damping in any model.
"""

from __future__ import annotations

import numpy as np

from flexmech.errors import field_error, is_finite_number

#: The damping models and the :class:`~flexmech.beams.BeamProperties` field each one reads.
DAMPING_MODELS = ("slope-rate", "kelvin-voigt", "modal")
MODEL_PARAMETER = {"slope-rate": "damping", "kelvin-voigt": "kelvin_voigt_time",
                   "modal": "modal_damping_ratio"}
PARAMETER_UNIT = {"damping": "N s", "kelvin_voigt_time": "s", "modal_damping_ratio": "-"}


def damping_problems(damping_model: object, damping: object, kelvin_voigt_time: object,
                     modal_damping_ratio: object) -> list[str]:
    """Every problem of the damping fields, one line each (field names unqualified).

    Rules: ``damping_model`` is one of :data:`DAMPING_MODELS`; ``damping`` and
    ``kelvin_voigt_time`` are non-negative finite numbers; ``0 <= modal_damping_ratio < 1``
    (a fraction: a ratio >= 1 would overdamp every mode of the link, which no structure does,
    and is almost always a percentage typed as a fraction); the parameter of a model that is not
    selected is zero, so that no field is silently ignored.
    """
    values = {"damping": damping, "kelvin_voigt_time": kelvin_voigt_time,
              "modal_damping_ratio": modal_damping_ratio}
    found = []
    if damping_model not in DAMPING_MODELS:
        found.append(field_error("damping_model", f"must be one of {DAMPING_MODELS}",
                                 damping_model, "'slope-rate' is the thesis' eq. (4.3)"))
    for name in ("damping", "kelvin_voigt_time"):
        value = values[name]
        if not is_finite_number(value) or value < 0:
            found.append(field_error(name, f"must be a non-negative finite number "
                                     f"[{PARAMETER_UNIT[name]}]", value))
    ratio = modal_damping_ratio
    if not is_finite_number(ratio) or not 0 <= ratio < 1:
        found.append(field_error("modal_damping_ratio", "must be a fraction in [0, 1)", ratio,
                                 "0.5 % damping is 0.005; a ratio >= 1 overdamps every mode"))
    if damping_model in DAMPING_MODELS:
        selected = MODEL_PARAMETER[damping_model]
        for name, value in values.items():
            if name != selected and is_finite_number(value) and value != 0:
                model = next(k for k, v in MODEL_PARAMETER.items() if v == name)
                found.append(field_error(
                    name, f"is read only with damping_model = {model!r}, not {damping_model!r}",
                    value, f"set damping_model = {model!r}, or {name} = 0"))
    return found


def modal_damping_matrix(mass: np.ndarray, stiffness: np.ndarray, ratio: float) -> np.ndarray:
    """``Lambda = M Phi diag(2 zeta omega_k) Phi^T M``: ratio ``zeta`` on every mode of (K, M).

    Parameters
    ----------
    mass, stiffness : (n, n) arrays
        Symmetric ``M`` (positive definite) and ``K`` (positive semi-definite).
    ratio : float
        ``zeta`` [-], the same for every mode.

    Returns
    -------
    (n, n) array
        Symmetric positive semi-definite; ``Phi^T Lambda Phi = diag(2 zeta omega_k)`` with
        ``Phi^T M Phi = I``, ``Phi^T K Phi = diag(omega_k^2)`` (Clough & Penzien, Ch. 12).
        Rigid-body modes (``omega_k = 0``, rounding-level negatives included) are not damped.
    """
    import scipy.linalg

    mass = np.asarray(mass, dtype=float)
    if ratio == 0 or mass.size == 0:
        return np.zeros_like(mass)
    eig, Phi = scipy.linalg.eigh(stiffness, mass)
    scale = max(1.0, float(np.max(np.abs(eig))))
    omega = np.sqrt(np.where(eig < 1e-10 * scale, 0.0, eig))
    MPhi = mass @ Phi
    Lambda = (MPhi * (2.0 * ratio * omega)) @ MPhi.T
    return 0.5 * (Lambda + Lambda.T)
