"""Mass properties: Section 4 with its inertias about the COM (mirrored for the left), readers,
physical validity."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lxml import etree

from meii_model.kinematics.rotations import rot_axis
from meii_model.params import MASS_PROPERTIES
from meii_model.robot import physics
from meii_model.robot.model import MIRROR, build_model
from meii_model.validate.checks.inertia import (
    MassData,
    expected_mass,
    is_stand_in,
    physical_problems,
    read_mjcf,
    read_osim_xml,
    read_urdf,
)
from meii_model.writers import mjcf as mjcf_writer
from meii_model.writers import osim as osim_writer
from meii_model.writers import urdf as urdf_writer


def test_expected_values_are_section_4_with_the_inertia_about_the_com():
    """Frame 3 (upper arm): mass and COM as printed (3.42222721 kg, COM z -0.00583083 m); the
    inertia is not the printed matrix but the COM tensor (docs/errata.md item 18)."""
    right, left = expected_mass("3", "right"), expected_mass("3", "left")
    assert right.mass == left.mass == 3.42222721
    assert right.com[2] == -0.00583083 and left.com[2] == 0.00583083
    props = MASS_PROPERTIES["3"]
    assert np.array_equal(right.inertia, props.com_inertia)
    assert not np.allclose(right.inertia, props.printed_inertia, rtol=0.1, atol=0)
    assert left.inertia[0, 2] == -right.inertia[0, 2] and left.inertia[1, 2] == -right.inertia[1, 2]
    assert left.inertia[0, 1] == right.inertia[0, 1]


@pytest.mark.parametrize("frame", sorted(MASS_PROPERTIES))
def test_the_left_values_are_m_i_m(frame):
    right, left = expected_mass(frame, "right"), expected_mass(frame, "left")
    assert np.array_equal(left.com, MIRROR @ right.com)
    assert np.array_equal(left.inertia, MIRROR @ right.inertia @ MIRROR)


@pytest.mark.parametrize("frame", ["0", "1", "2", "12"])
def test_frames_without_section_4_values_are_massless(frame):
    assert expected_mass(frame, "right").massless


@pytest.mark.parametrize("frame", sorted(MASS_PROPERTIES))
def test_the_expected_inertias_are_physical(frame):
    assert physical_problems(expected_mass(frame, "right")) == []


PRINCIPAL = st.floats(1e-6, 1.0)


@settings(max_examples=200, deadline=None)
@given(moments=st.lists(PRINCIPAL, min_size=3, max_size=3),
       axis=st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(
           lambda v: np.linalg.norm(v) > 0.1),
       angle=st.floats(-3.0, 3.0))  # fmt: skip
def test_the_triangle_inequality_decides_in_any_orientation(moments, axis, angle):
    rot = rot_axis(np.array(axis) / np.linalg.norm(axis), np.array([angle]))[0]
    inertia = rot @ np.diag(moments) @ rot.T
    inertia = (inertia + inertia.T) / 2
    a, b, c = sorted(moments)
    problems = physical_problems(MassData(1.0, np.zeros(3), inertia))
    if a + b < c * (1 - 1e-9):
        assert any("triangle" in p for p in problems)
    elif a + b > c * (1 + 1e-9):
        assert problems == []


@settings(max_examples=50, deadline=None)
@given(moments=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).filter(
    lambda m: min(m) <= 0))  # fmt: skip
def test_a_non_positive_moment_is_not_positive_definite(moments):
    problems = physical_problems(MassData(1.0, np.zeros(3), np.diag(moments)))
    assert any("positive definite" in p for p in problems)


def test_non_positive_mass_and_non_finite_values_are_caught():
    inertia = np.diag([1.0, 1.0, 1.0])
    assert any("mass" in p for p in physical_problems(MassData(-1.0, np.zeros(3), inertia)))
    assert physical_problems(MassData(np.nan, np.zeros(3), inertia)) == ["not finite"]


@pytest.mark.parametrize("arm", ["right", "left"])
def test_readers_return_the_models_values(arm):
    model = build_model(arm)
    urdf = read_urdf(etree.fromstring(urdf_writer.to_bytes(model)))
    osim = read_osim_xml(osim_writer.to_element(model))
    mjcf = read_mjcf(etree.fromstring(mjcf_writer.to_bytes(model)))
    wrist = physics.wrist_body(model)
    for data in (osim, mjcf):  # the .osim's and the MJCF's ring share with the wrist body
        for name, inertial in ((wrist.ring, wrist.ring_inertial), (wrist.name, wrist.inertial)):
            assert data[name].mass == inertial.mass
            assert np.array_equal(data[name].com, inertial.com)
            assert np.array_equal(data[name].inertia, inertial.inertia)
    for body in model.bodies:
        if body.inertial is None:  # the stand-in in the URDF and the MJCF, none at the root
            stand_in = body.name != model.root
            assert is_stand_in(urdf.get(body.name)) == stand_in
            assert is_stand_in(mjcf.get(body.name)) == stand_in
            continue
        files = (urdf[body.name],) if body.name == wrist.ring else (
            urdf[body.name], osim[body.name], mjcf[body.name])  # fmt: skip
        for data in files:
            assert data.mass == body.inertial.mass
            assert np.array_equal(data.com, body.inertial.com)
            assert np.array_equal(data.inertia, body.inertial.inertia)


def test_a_rotated_urdf_inertial_is_turned_into_the_link_frame():
    xml = (b'<robot name="r"><link name="a"><inertial>'
           b'<origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/><mass value="1"/>'
           b'<inertia ixx="1" iyy="2" izz="3" ixy="0" ixz="0" iyz="0"/>'
           b"</inertial></link></robot>")  # fmt: skip
    data = read_urdf(etree.fromstring(xml))["a"]
    np.testing.assert_allclose(data.inertia, np.diag([2.0, 1.0, 3.0]), atol=1e-15)


def test_a_rotated_urdf_inertial_stays_symmetric():
    """R I R^T in floating point is asymmetric by round-off; the reader must not make a
    valid rotated inertial look "not symmetric" to the validity check."""
    xml = (b'<robot name="r"><link name="a"><inertial>'
           b'<origin xyz="0 0 0" rpy="0.3 -0.2 0.1"/><mass value="1"/>'
           b'<inertia ixx="0.02" iyy="0.03" izz="0.04" ixy="0.001" ixz="-0.002" iyz="0.003"/>'
           b"</inertial></link></robot>")  # fmt: skip
    data = read_urdf(etree.fromstring(xml))["a"]
    assert np.array_equal(data.inertia, data.inertia.T)
    assert physical_problems(data) == []
