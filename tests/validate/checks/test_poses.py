"""The pose comparison's arithmetic: the rotation angle and the joints that place a frame."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.kinematics.rotations import homogeneous, rot_axis
from meii_model.validate.checks.poses import placing_joints, pose_errors, rotation_angle

UNIT = st.lists(st.floats(-1, 1, allow_nan=False), min_size=3, max_size=3).filter(
    lambda v: np.linalg.norm(v) > 0.1
)


@settings(max_examples=200, deadline=None)
@given(axis=UNIT, base_axis=UNIT, angle=st.floats(1e-13, math.pi - 1e-6),
       base_angle=st.floats(-math.pi, math.pi))  # fmt: skip
def test_rotation_angle_is_exact_at_every_angle(axis, base_axis, angle, base_angle):
    """Including tiny angles, where arccos((tr R - 1) / 2) would give 0 below 1.5e-8 rad."""
    axis = np.array(axis) / np.linalg.norm(axis)
    base_axis = np.array(base_axis) / np.linalg.norm(base_axis)
    ra = rot_axis(base_axis, np.array([base_angle]))
    rb = ra @ rot_axis(axis, np.array([angle]))
    found = rotation_angle(ra, rb)[0]
    assert abs(found - angle) <= 2e-15


def test_rotation_angle_is_symmetric_and_zero_on_itself():
    r = rot_axis(np.array([0.0, 0.6, 0.8]), np.array([0.3, 2.0]))
    assert np.all(rotation_angle(r, r) == 0)
    np.testing.assert_allclose(rotation_angle(r[:1], r[1:]), rotation_angle(r[1:], r[:1]))
    np.testing.assert_allclose(rotation_angle(r[:1], r[1:]), 1.7, rtol=1e-14)


def test_pose_errors_separate_position_and_rotation():
    a = {"4": homogeneous(np.eye(3)[None], np.zeros((1, 3)))}
    shifted = homogeneous(rot_axis(np.array([1.0, 0, 0]), np.array([1e-6])), [[3e-4, 4e-4, 0]])
    position, rotation = pose_errors(a, {"4": shifted}, ["4"])
    assert position[0, 0] == 5e-4 and rotation[0, 0] == 1e-6


def test_placing_joints_cross_the_helper_links():
    assert placing_joints("0") == []
    assert placing_joints("1") == ["cart_x", "cart_z", "cart_rotation"]
    assert placing_joints("4") == ["elbow_flexion"]
    assert placing_joints("4'") == ["counterweight"]
    assert placing_joints("12") == ["bearing1_roll", "bearing1_yaw", "bearing1_pitch"]
    assert placing_joints("13") == ["wrist_ring_mount"]
    assert placing_joints("14") == ["handle_position"]
