"""Mechanism description and validation (issue 4 item 1, Table 7.1)."""

from __future__ import annotations

import dataclasses

import pytest
from fourbar_cases import A1, A2, A3, A4, table_7_1

from flexmech.errors import ConfigError
from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.geometry import FourBar, LinkSpec, from_config, grashof_class


def test_preset_is_table_7_1(preset_fourbar):
    f = preset_fourbar
    # Table 7.1: lengths; link masses 0.0567, 0.1750, 0.1676 kg; joint masses 0.0613 kg.
    assert tuple(f.lengths) == (A1, A2, A3, A4)
    for spec, mass in zip(f.links, (0.0567, 0.1750, 0.1676), strict=True):
        assert spec.mass_per_length * spec.length == pytest.approx(mass, rel=1e-4)  # 5 digits
        assert spec.flexural_rigidity == 4.7925
    assert (f.crank.distal_mass, f.coupler.distal_mass, f.rocker.proximal_mass) == (0.0613,) * 3
    # Sec. 7.3: crank rigid, coupler and rocker flexible with five equally spaced nodes.
    assert not f.crank.flexible and f.coupler.flexible and f.rocker.flexible
    assert f.num_elastic == (0, 3, 3) and f.num_dof == 7
    assert f.grashof_class == "crank-rocker"


def test_every_field_is_settable_from_the_config():
    config = load_config(preset="cho1995-fourbar", overrides=[
        "coupler.nodes=9", "rocker.nodes=[0.0, 0.2, 0.5, 0.6867]", "crank.flexible=true",
        "crank.distal_mass=0.1", "coupler.damping=0.01", "mechanism.branch=1",
        "mechanism.chord_shortening=true"])
    f = from_config(config)
    assert f.num_elastic == (4, 7, 2)
    assert f.crank.distal_mass == 0.1 and f.coupler.damping == 0.01
    assert f.branch == 1 and f.shortening == (True, True, True)


def test_validate_reports_every_problem_at_once():
    with pytest.raises(ConfigError) as info:
        FourBar(-0.4, LinkSpec(0.0, 0.2, True, 2, -1.0, -0.1, -1.0),
                LinkSpec(0.7, -0.2), LinkSpec(0.7, 0.2, True, 5, 0.0), branch=0)
    problems = info.value.problems
    expected = ["`mechanism.ground_length` must be a positive", "`crank.length` must be",
                "`crank.proximal_mass` must be a non-negative", "`crank.damping`",
                "`crank.flexural_rigidity`", "`coupler.mass_per_length`",
                "`rocker.flexural_rigidity`", "`mechanism.branch` must be +1 or -1"]
    for text in expected:
        assert any(p.startswith(text) for p in problems), (text, problems)
    assert len(problems) == len(expected)


def test_nodes_problems_are_named():
    with pytest.raises(ConfigError, match=r"`coupler.nodes` must be an integer >= 3 \(got 2\)"):
        table_7_1(nodes=(5, 2, 5))
    with pytest.raises(ConfigError, match=r"`rocker.nodes` must increase strictly"):
        dataclasses.replace(table_7_1(), rocker=LinkSpec(A4, 0.244, True, (0.0, 0.5, 0.3, A4)))


def test_a_loop_that_cannot_close():
    with pytest.raises(ConfigError, match=r"`crank.length` must be shorter than the sum of the "
                                          r"other three links .* cannot close \(got 2.0\)"):
        dataclasses.replace(table_7_1(), crank=LinkSpec(2.0, 0.244))


def test_grashof_class_must_allow_full_crank_turns():
    # Non-Grashof (s + l > p + q): 0.4 + 0.9 > 0.6 + 0.6, a triple rocker.
    base = table_7_1(flexible=False)
    bad = dict(crank=LinkSpec(0.6, 0.244), coupler=LinkSpec(0.9, 0.244),
               rocker=LinkSpec(0.6, 0.244))
    with pytest.raises(ConfigError, match=r"`mechanism` must let the crank make full turns .*"
                                          r"non-Grashof"):
        dataclasses.replace(base, **bad)
    # Allowed when the crank is not to make full turns.
    f = dataclasses.replace(base, full_rotation=False, **bad)
    assert f.grashof_class == "non-Grashof"
    # Grashof with the coupler shortest: double rocker, the crank cannot turn fully either.
    with pytest.raises(ConfigError, match="double-rocker"):
        dataclasses.replace(base, crank=LinkSpec(0.7, 0.244), coupler=LinkSpec(0.2, 0.244),
                            rocker=LinkSpec(0.6, 0.244))


@pytest.mark.parametrize("lengths, kind", [
    # Textbook cases (Norton, Design of Machinery, Sec. 2.12): s + l vs p + q, position of s.
    ((4.0, 1.0, 3.5, 3.0), "crank-rocker"),
    ((1.0, 4.0, 3.5, 3.0), "double-crank"),
    ((3.5, 3.0, 1.0, 4.0), "double-rocker"),
    ((4.0, 2.0, 3.0, 1.5), "non-Grashof"),
    ((2.0, 1.0, 2.0, 1.0), "change-point"),
])
def test_grashof_classes(lengths, kind):
    assert grashof_class(lengths) == kind


def test_change_point_linkage_is_rejected_for_full_turns():
    # A parallelogram passes through flat configurations where the branch is undefined.
    with pytest.raises(ConfigError, match="change-point"):
        FourBar(0.5, LinkSpec(0.2, 0.2), LinkSpec(0.5, 0.2), LinkSpec(0.2, 0.2))
