"""The serial chain (Sections 2.1, 2.3): joints equal the printed transforms, errata hold."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from meii_model.kinematics.rotations import rot_x, rot_y, rot_z
from meii_model.kinematics.serial import (
    COORDINATE_NAMES,
    FRAME_LINK,
    FRAMES,
    chain_poses,
    frame_poses,
    joint_chain,
    paper_transforms,
)
from meii_model.params import DEFAULT

KIN = DEFAULT.kin
ANY_Q = arrays(np.float64, (4, 18), elements=st.floats(-2.0, 2.0, allow_nan=False))


@settings(max_examples=60, deadline=None)
@given(ANY_Q)
def test_joint_decomposition_equals_the_printed_transforms(q):
    printed = frame_poses(q, KIN)
    joints = chain_poses(q, joint_chain(KIN))
    for frame, pose in printed.items():
        np.testing.assert_allclose(joints[FRAME_LINK[frame]], pose, atol=1e-13, err_msg=frame)


@settings(max_examples=40, deadline=None)
@given(ANY_Q)
def test_every_frame_is_a_proper_rigid_transform(q):
    for frame, pose in frame_poses(q, KIN).items():
        rot = pose[:, :3, :3]
        identity = np.broadcast_to(np.eye(3), rot.shape)
        np.testing.assert_allclose(rot @ np.swapaxes(rot, 1, 2), identity, atol=1e-12)
        np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12, err_msg=frame)


def test_base_transform_is_the_chosen_consistent_form():
    """errata 12: 0_1T = Trans(q2, -a0, q3) R_Y(q1); equal to the printed matrix at q1 = 0."""
    q = np.zeros(18)
    q[0], q[1], q[2] = 0.3, 0.2, -0.1
    t = paper_transforms(q, KIN)["1"][0]
    np.testing.assert_allclose(t[:3, :3], rot_y(0.3), atol=1e-15)
    np.testing.assert_allclose(t[:3, 3], [0.2, -KIN.a0, -0.1], atol=1e-15)
    q[0] = 0.0
    c, s, q2, q3 = 1.0, 0.0, 0.2, -0.1
    printed = np.array([[c, 0, -s, c * q2 + s * q3], [0, 1, 0, -KIN.a0],
                        [s, 0, c, c * q3 - s * q2], [0, 0, 0, 1]])  # fmt: skip
    np.testing.assert_allclose(paper_transforms(q, KIN)["1"][0], printed, atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(st.floats(-3, 3), st.floats(-3, 3))
def test_slider_transform_is_rx_alpha5_then_rz(q9, q10):
    q = np.zeros(18)
    q[8], q[9] = q9, q10
    rel = paper_transforms(q, KIN)
    for child, angle, alpha in (("6", q9, KIN.alpha5), ("7", q10, KIN.alpha5_i[1])):
        np.testing.assert_allclose(rel[child][0, :3, :3], rot_x(alpha) @ rot_z(angle), atol=1e-15)
        offset = rot_x(alpha) @ [0, KIN.R, KIN.a5]
        np.testing.assert_allclose(rel[child][0, :3, 3], offset, atol=1e-16)


def test_rail_transforms_are_pure_translations():
    """errata 9: the first row of 6_9T is [1 0 0 q12], not [0 0 0 q12]."""
    q = np.zeros(18)
    q[11:14] = [0.1, 0.11, 0.12]
    rel = paper_transforms(q, KIN)
    for child, length in (("9", 0.1), ("10", 0.11), ("11", 0.12)):
        np.testing.assert_array_equal(rel[child][0, :3, :3], np.eye(3))
        np.testing.assert_allclose(rel[child][0, :3, 3], [length, 0, -KIN.a6])


def test_bearing_rotation_is_successive_xyz():
    q = np.zeros(18)
    q[14:17] = [0.3, -0.2, 0.5]
    expected = rot_x(0.3) @ rot_y(-0.2) @ rot_z(0.5)
    np.testing.assert_allclose(paper_transforms(q, KIN)["12"][0, :3, :3], expected, atol=1e-15)


def test_ring_mount_translation_matches_wrist_ring_radius():
    """errata 11: [a7, -a8, 0] = r [sin a12, -cos a12, 0] to the 9 printed digits."""
    t = paper_transforms(np.zeros(18), KIN)["13"][0]
    expected = KIN.r * np.array([np.sin(KIN.alpha12), -np.cos(KIN.alpha12), 0.0])
    np.testing.assert_allclose(t[:3, 3], expected, atol=1e-9)
    np.testing.assert_allclose(t[:3, :3], rot_z(KIN.alpha12) @ rot_x(-KIN.alpha13), atol=1e-15)


def test_coordinate_and_frame_tables():
    assert len(COORDINATE_NAMES) == 18 and len(set(COORDINATE_NAMES)) == 18
    assert COORDINATE_NAMES[8] == "slider1_rotation" and COORDINATE_NAMES[17] == "handle_position"
    assert [f.id for f in FRAMES] == ["0", "1", "2", "3", "4", "4'", "5", "6", "7", "8", "9", "10",
                                      "11", "12", "13", "14"]  # fmt: skip
    movable = [j for j in joint_chain(KIN) if j.coordinate]
    assert [j.coordinate for j in movable] != []
    assert sorted(j.coordinate for j in movable) == sorted(COORDINATE_NAMES)
