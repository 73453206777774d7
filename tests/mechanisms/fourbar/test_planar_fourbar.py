"""The four-bar as a planar-mechanism description (`flexmech.mechanisms.planar`).

References: the four-bar's own index map (:class:`~flexmech.mechanisms.fourbar.kinematics.Layout`,
eqs. 3.74-3.78) for the coordinates, and Fig. 3.1 for the joints; every inconsistency of a
description is reported at once.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from fourbar_cases import VARIANTS, table_7_1

from flexmech.errors import ModelError
from flexmech.mechanisms.fourbar.dynamics import link_models
from flexmech.mechanisms.fourbar.kinematics import Layout
from flexmech.mechanisms.planar import RevoluteJoint, fourbar_mechanism


@pytest.mark.parametrize("name", list(VARIANTS))
def test_fourbar_description_has_the_layouts_coordinates(name):
    fourbar = table_7_1(**VARIANTS[name])
    mechanism = fourbar_mechanism(fourbar, link_models(fourbar))
    layout = Layout.of(fourbar)
    assert mechanism.num_dof == layout.num_dof == fourbar.num_dof
    assert mechanism.elastic_offsets == tuple(layout.elastic_in_phi(i).start for i in range(3))
    assert [link.name for link in mechanism.links] == ["crank", "coupler", "rocker"]
    assert [link.num_elastic for link in mechanism.links] == list(fourbar.num_elastic)
    assert mechanism.actuated_joint == "O2" and mechanism.branch == fourbar.branch
    np.testing.assert_array_equal(mechanism.ground_point("O4"), [fourbar.ground_length, 0.0])
    assert {joint.name: joint.ends for joint in mechanism.joints}["B"] == \
        ("coupler.distal", "rocker.distal")


def test_a_bad_description_reports_every_problem():
    fourbar = table_7_1()
    mechanism = fourbar_mechanism(fourbar, link_models(fourbar))
    bad_link = dataclasses.replace(mechanism.links[0], boundary="free")
    with pytest.raises(ModelError) as error:
        dataclasses.replace(mechanism, links=(bad_link, *mechanism.links[1:]),
                            joints=(*mechanism.joints, RevoluteJoint("C", "rocker.middle",
                                                                     "ground.O7")),
                            actuated_joint="Z", loop="sixbar", branch=0)
    message = str(error.value)
    for part in ("`links.crank.boundary` must be one of", "'rocker.middle'", "'O7'",
                 "`actuated_joint` 'Z'", "`loop` must be one of", "`branch` must be +1 or -1"):
        assert part in message
