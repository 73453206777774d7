"""The compiled four-bar kernels agree with the plain NumPy path (issue 6).

Reference values: :class:`FourBarModel` (``coupled``, ``torque_dynamics``, ``prescribed_*``) and
:func:`flexmech.mechanisms.fourbar.noc.noc`, themselves checked against independent
formulations in test_fourbar_dynamics.py / test_fourbar_noc.py. Tolerances: ``N``, ``M''`` and
the right-hand side of eq. (4.61) are sums of the same products in another order, so they agree
to a few ulp of their largest entry (1e-12 relative); the accelerations are a linear solve with
``M''``, whose condition number (up to ~1e7 with a flexible clamped-free crank) multiplies that
rounding, so they are compared at ``1e-15 * cond(M'')`` relative.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest
from fourbar_cases import VARIANTS, random_phi, table_7_1

from flexmech.errors import ModelError
from flexmech.mechanisms.fourbar.compiled import compile_model
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.kinematics import configuration
from flexmech.mechanisms.fourbar.noc import noc


def _close(a, b, rel):
    scale = max(np.max(np.abs(a)), 1e-300) if np.size(a) else 1.0
    return np.max(np.abs(np.asarray(a) - np.asarray(b)), initial=0.0) <= rel * scale


@pytest.mark.parametrize("name", list(VARIANTS))
@pytest.mark.parametrize("damping", [0.0, 0.02])
def test_compiled_matches_plain(name, damping):
    fourbar = table_7_1(damping=damping, **VARIANTS[name])
    model = FourBarModel(fourbar)
    fast = compile_model(model)
    rng = np.random.default_rng(7)
    r = model.num_dof
    for _ in range(3):
        phi = random_phi(fourbar, rng)
        v = np.concatenate([[rng.uniform(-5, 5)], rng.standard_normal(r - 1)])
        terms = model.coupled(phi, v)
        mass, rhs = fast.coupled(phi, v)
        assert _close(terms.mass, mass, 1e-12)
        assert _close(terms.rhs, rhs, 1e-12)
        assert _close(noc(fourbar, configuration(fourbar, phi)), fast.noc(phi), 1e-12)
        cond = max(np.linalg.cond(terms.mass), 100.0)   # >= 100 ulp for well-conditioned M
        x = np.concatenate([phi, v])
        assert _close(model.torque_dynamics(0.0, x, 0.4), fast.torque_dynamics(0.0, x, 0.4),
                      1e-15 * cond)
        elastic = np.concatenate([phi[1:], v[1:]])
        crank = (phi[0], v[0], rng.uniform(-3, 3))
        plain = model.prescribed_dynamics(0.0, elastic, crank)
        assert _close(plain, fast.prescribed_dynamics(0.0, elastic, crank), 1e-15 * cond)
        torque = model.prescribed_torque(0.0, elastic, crank)
        assert abs(torque - fast.prescribed_torque(0.0, elastic, crank)) <= \
            1e-15 * cond * max(abs(torque), 1.0)


@pytest.mark.parametrize("nodes", [3, 9, 17])
def test_structured_solve_matches_dense(nodes):
    """The Woodbury solve (constant ``Gamma`` plus a rank-11 update) equals the dense Cholesky.

    Each model's kernels hold only their own solve (``torque_rhs``'s constant ``structured``):
    the dense model compiles at all only because its Woodbury code is dropped before typing,
    which would fail on its ``G_inv = None``.

    Tolerance: both are backward stable solves of the same ``M''``; their difference is bounded
    by ``cond(M'') eps`` (cond ~ 1e3-1e5 here), far below 1e-9 relative.
    """
    fourbar = table_7_1(nodes=(5, nodes, nodes))
    model = FourBarModel(fourbar)
    dense = compile_model(model, structured=False)
    woodbury = compile_model(model, structured=True)
    assert woodbury.structured and not dense.structured
    rng = np.random.default_rng(3)
    for _ in range(3):
        x = np.concatenate([random_phi(fourbar, rng), rng.standard_normal(model.num_dof)])
        a = dense.torque_dynamics(0.0, x, -0.2)
        b = woodbury.torque_dynamics(0.0, x, -0.2)
        assert _close(a, b, 1e-9)


def test_structured_refused_with_shortening_links():
    model = FourBarModel(table_7_1(crank_flexible=True))
    with pytest.raises(ModelError, match="structured=True needs constant M_qq"):
        compile_model(model, structured=True)


def test_cannot_close_raises_model_error():
    """A crank curvature so large that the crank tip leaves the reachable annulus."""
    fourbar = table_7_1(crank_flexible=True)
    model = FourBarModel(fourbar)
    fast = compile_model(model)
    phi = np.zeros(model.num_dof)
    phi[0] = np.pi
    phi[1:1 + fourbar.num_elastic[0]] = 60.0
    x = np.concatenate([phi, np.zeros(model.num_dof)])
    with pytest.raises(ModelError):
        model.torque_dynamics(0.0, x, 0.0)
    with pytest.raises(ModelError, match="cannot close|singular"):
        fast.torque_dynamics(0.0, x, 0.0)


@pytest.mark.parametrize("profile", ["exact", "nodal"])
def test_shortening_polynomials_reproduce_the_plain_matrices(profile):
    """The compiled chord shortening applies ``S(x_k)`` through the slope polynomials of each
    spline interval. Reference: the plain path's ``S(x_k)`` (``beam.shortening_matrix``, Gauss
    quadrature of ``Phi'^T Phi'``), which ``_shortening_polynomials`` matches point by point or
    refuses; here each point's offset into its interval is checked too: ``x_k - x_e`` for the
    exact profile, 0 for the thesis' nodal one (eq. 4.11) but at the distal joint mass (``S(L) =
    Upsilon`` in both)."""
    import dataclasses

    from flexmech.mechanisms.links import _shortening_polynomials

    fourbar = table_7_1(chord_shortening=True, nodes=(4, 6, 3))      # unequal intervals
    link = dataclasses.replace(FourBarModel(fourbar).links[1], shortening_profile=profile)
    beam, quad = link.beam, link._quad
    slopes, t_powers, h_powers, interval = _shortening_polynomials(beam, quad)
    assert slopes.shape == (beam.num_nodes - 1, 3, link.num_elastic)
    np.testing.assert_allclose(h_powers[:, 0], np.diff(beam.x), rtol=1e-15)
    np.testing.assert_allclose(t_powers[:, 1:], t_powers[:, :1] ** np.arange(2, 6), rtol=1e-12)
    offset = quad.x - beam.x[interval]
    distal = quad.x == link.length
    if profile == "exact":
        np.testing.assert_allclose(t_powers[:, 0], offset, atol=1e-15)
    else:
        assert np.all(t_powers[~distal, 0] == 0.0)
        np.testing.assert_allclose(t_powers[distal, 0], offset[distal], atol=1e-15)
    wrong = dataclasses.replace(quad, S=quad.S * (1.0 + 1e-6))
    with pytest.raises(ModelError, match="is not the spline's integral"):
        _shortening_polynomials(beam, wrong)


def test_models_with_and_without_shortening_share_one_type_of_data():
    """The plant (chord shortening) and the controller's model (none) of a closed loop compile
    one set of kernels: their data have the same Numba type."""
    kinds = {numba.typeof(compile_model(FourBarModel(table_7_1(chord_shortening=chord))).data)
             for chord in (False, True)}
    assert len(kinds) == 1


def test_memory_holds_each_link_table_once():
    """`MechanismData.memory`: each named table view holds the link model's own arrays (the
    reference) zero-padded to the largest link, the views tile the memory without overlap, and
    the scratch starts zeroed."""
    from flexmech.mechanisms import links
    from flexmech.mechanisms.fourbar import compiled

    model = FourBarModel(table_7_1(nodes=(5, 9, 7)))
    data = compile_model(model).data
    for i, member in enumerate(model.mechanism.links):
        link, quad = member.model, member.model._quad
        n, k = link.num_elastic, quad.x.size
        np.testing.assert_array_equal(data.view(links.T_X)[i, :k], quad.x)
        np.testing.assert_array_equal(data.view(links.T_PHI)[i, :k, :n], quad.Phi)
        np.testing.assert_array_equal(data.view(links.T_GAMMA)[i, :n, :n], quad.Gamma)
        np.testing.assert_array_equal(data.view(links.T_OMEGA)[i, :n, :n], link.stiffness)
        assert not data.view(links.T_PHI)[i, k:].any()
        assert not data.view(links.T_PHI)[i, :, n:].any()
    spans = sorted((int(row[0]), int(row[0] + np.prod(row[1:1 + row[5]])))
                   for row in data.layout)
    assert spans[0][0] == 0 and spans[-1][1] == data.memory.size
    assert all(end <= start for (_, end), (start, _) in zip(spans, spans[1:], strict=False))
    assert not data.view(compiled.W_MASS).any() and data.view(compiled.W_MASS).shape == (
        model.num_dof, model.num_dof)
