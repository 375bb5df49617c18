"""The left arm is the mirror image of the right through the sagittal plane z = 0 of frame 0.

M = diag(1, 1, -1). For the same coordinates q, every body pose of the left model is
M T_right(q) M, still a proper rigid transform; revolute axes reflect as pseudovectors (-M a),
prismatic ones as vectors (M a); centres of mass as points (M c), inertias as M I M. The
anatomical meaning of every coordinate (Table 4) is the same on both arms: it is measured in
each arm's own anatomical basis (forward x, up y, lateral L: +z for the right arm, -z for the
left). docs/conventions.md states each rule and points here.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from meii_model.kinematics.rps import Status, solve_rps
from meii_model.kinematics.serial import COORDINATE_INDEX, PRISMATIC, REVOLUTE
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.params import MASS_PROPERTIES
from meii_model.robot.model import (
    MIRROR,
    MIRROR_PLANE_NORMAL,
    MIRROR_TRANSFORM,
    build_model,
    mirror_model,
)
from meii_model.robot.subject import FIELD_RANGES, SubjectSettings
from tests.conftest import ALPHA_BETA, XC
from tests.conftest import configurations as configuration

M4 = MIRROR_TRANSFORM  # the left arm's mirror M = I - 2 n n^T, homogeneous
RIGHT = build_model("right")
LEFT = build_model("left")
#: The arm's lateral direction in frame 0: the right arm sits on +z (OpenSim's ground).
LATERAL = {"right": np.array([0.0, 0.0, 1.0]), "left": np.array([0.0, 0.0, -1.0])}
TOL = 1e-9


def _unit(lo: float, hi: float):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def configurations(n_max: int = 6):
    """(N, 18) configurations over the range of motion with the wrist solved (status OK),
    drawn like every test's (tests/conftest.py)."""
    return st.lists(configuration(RIGHT), min_size=1, max_size=n_max).map(np.array)


FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _column(poses: dict, body: str, axis: int) -> np.ndarray:
    return poses[body][:, :3, axis]


def _point(pose: np.ndarray, local: np.ndarray) -> np.ndarray:
    """World position (N, 3) of a point given in the body frame."""
    return pose[:, :3, :3] @ local + pose[:, :3, 3]


# --------------------------------------------------------------------------------------
# Poses, rotations, closures.


def test_mirror_plane_is_the_sagittal_plane_of_frame_0():
    normal = np.array(MIRROR_PLANE_NORMAL)
    assert np.array_equal(normal, [0.0, 0.0, 1.0])
    assert np.array_equal(MIRROR, np.eye(3) - 2.0 * np.outer(normal, normal))
    assert np.array_equal(MIRROR_TRANSFORM[:3, :3], MIRROR) and MIRROR_TRANSFORM[3, 3] == 1.0
    assert RIGHT.mirror_plane_normal == LEFT.mirror_plane_normal == MIRROR_PLANE_NORMAL
    assert (RIGHT.arm, LEFT.arm) == ("right", "left")
    assert (RIGHT.robot_name, LEFT.robot_name) == ("meii_exo_right", "meii_exo_left")


@pytest.mark.slow
@FAST
@given(configurations())
def test_every_left_pose_is_the_mirrored_right_pose(q):
    right, left = RIGHT.link_poses(q), LEFT.link_poses(q)
    assert set(right) == set(left) == {b.name for b in RIGHT.bodies}
    for body, pose in right.items():
        np.testing.assert_allclose(left[body], M4 @ pose @ M4, atol=TOL, err_msg=body)


@pytest.mark.slow
@FAST
@given(configurations())
def test_left_frames_stay_proper_rotations(q):
    for body, pose in LEFT.link_poses(q).items():
        rot = pose[:, :3, :3]
        np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12, err_msg=body)
        eye = np.broadcast_to(np.eye(3), rot.shape)
        np.testing.assert_allclose(np.swapaxes(rot, 1, 2) @ rot, eye, atol=1e-12, err_msg=body)
        np.testing.assert_array_equal(pose[:, 3], np.broadcast_to([0, 0, 0, 1.0], (len(q), 4)))


@pytest.mark.slow
@FAST
@given(configurations())
def test_loop_closures_hold_on_both_arms(q):
    for model in (RIGHT, LEFT):
        poses = model.link_poses(q)
        for closure in model.closures:
            p1 = _point(poses[closure.body_1], closure.point_1)
            p2 = _point(poses[closure.body_2], closure.point_2)
            np.testing.assert_allclose(p1, p2, atol=TOL, err_msg=f"{model.arm} {closure.name}")
    for c_right, c_left in zip(RIGHT.closures, LEFT.closures, strict=True):
        assert (c_left.name, c_left.body_1, c_left.body_2) == (
            c_right.name, c_right.body_1, c_right.body_2)  # fmt: skip
        np.testing.assert_array_equal(c_left.point_2, MIRROR @ c_right.point_2)


@settings(max_examples=15, deadline=None)
@given(
    st.builds(
        SubjectSettings,
        cart_rotation=_unit(*FIELD_RANGES["cart_rotation"]),
        slide_height=_unit(*FIELD_RANGES["slide_height"]),
        shoulder_abduction=_unit(*FIELD_RANGES["shoulder_abduction"]),
        elbow_flexion=_unit(*FIELD_RANGES["elbow_flexion"]),
        forearm_pronation=_unit(*FIELD_RANGES["forearm_pronation"]),
    )
)
def test_left_model_of_any_subject_is_the_mirror_of_the_right(subject):
    """Same defaults (same q) on both arms, and the mirrored neutral pose."""
    right, left = build_model("right", subject), build_model("left", subject)
    np.testing.assert_array_equal(left.default_q, right.default_q)
    q = right.default_q[None]
    poses_r, poses_l = right.link_poses(q), left.link_poses(q)
    for body, pose in poses_r.items():
        np.testing.assert_allclose(poses_l[body], M4 @ pose @ M4, atol=TOL, err_msg=body)


def test_mirroring_twice_gives_the_arm_back():
    """M is an involution: the left arm mirrored is the right arm, number for number."""
    back = mirror_model(LEFT)
    assert back.arm == "right"
    for a, b in zip(back.joints, RIGHT.joints, strict=True):
        np.testing.assert_array_equal(a.origin, b.origin)
        np.testing.assert_array_equal(a.axis, b.axis)
    for a, b in zip(back.bodies, RIGHT.bodies, strict=True):
        if a.inertial is not None:
            np.testing.assert_array_equal(a.inertial.inertia, b.inertial.inertia)
            np.testing.assert_array_equal(a.inertial.com, b.inertial.com)


# --------------------------------------------------------------------------------------
# Joint axes: pseudovectors, and why.


@settings(max_examples=20, deadline=None)
@given(value=st.floats(-1.0, 1.0, allow_nan=False))
def test_every_joint_moves_as_the_mirror_image_of_the_right_one(value):
    """For the same coordinate value, each left joint's motion is M (right motion) M: the
    joint transform origin * motion(axis, value), for revolute and prismatic joints alike."""
    from scipy.spatial.transform import Rotation

    def motion(kind: str, axis: np.ndarray) -> np.ndarray:
        t = np.eye(4)
        if kind == REVOLUTE:
            t[:3, :3] = Rotation.from_rotvec(axis * value).as_matrix()
        elif kind == PRISMATIC:
            t[:3, 3] = axis * value
        return t

    for j_right, j_left in zip(RIGHT.joints, LEFT.joints, strict=True):
        assert (j_left.name, j_left.kind, j_left.parent, j_left.child) == (
            j_right.name, j_right.kind, j_right.parent, j_right.child)  # fmt: skip
        right = j_right.origin @ motion(j_right.kind, j_right.axis)
        left = j_left.origin @ motion(j_left.kind, j_left.axis)
        np.testing.assert_allclose(left, M4 @ right @ M4, atol=1e-15, err_msg=j_left.name)


def test_reflecting_revolute_axes_as_vectors_would_break_the_mirror():
    """The tamper check: with M a instead of -M a on revolute joints, the same elbow angle no
    longer gives the mirrored pose (the forearm would swing the other way)."""
    wrong = replace(
        LEFT,
        joints=tuple(
            replace(j, axis=MIRROR @ (-j.axis)) if j.kind == REVOLUTE else j for j in LEFT.joints
        ),
    )
    q = RIGHT.default_q.copy()
    q[COORDINATE_INDEX["elbow_flexion"]] = math.radians(-45.0)
    poses_r, poses_w = RIGHT.link_poses(q[None]), wrong.link_poses(q[None])
    mirrored = M4 @ poses_r["handle"][0] @ M4
    assert np.max(np.abs(poses_w["handle"][0] - mirrored)) > 1e-2


# --------------------------------------------------------------------------------------
# Mass properties.


def test_inertials_reflect_as_points_and_tensors():
    for b_right, b_left in zip(RIGHT.bodies, LEFT.bodies, strict=True):
        assert (b_left.name, b_left.frame) == (b_right.name, b_right.frame)
        if b_right.inertial is None:
            assert b_left.inertial is None
            continue
        r, left = b_right.inertial, b_left.inertial
        assert left.mass == r.mass == MASS_PROPERTIES[b_right.frame].mass
        np.testing.assert_array_equal(left.com, MIRROR @ r.com)
        np.testing.assert_array_equal(left.inertia, MIRROR @ r.inertia @ MIRROR)
        np.testing.assert_array_equal(left.inertia, left.inertia.T)
        assert np.all(np.linalg.eigvalsh(left.inertia) > 0.0), b_left.name


def _world_mass_properties(model, q):
    """Total mass, COM (N, 3) and world inertia about the origin (N, 3, 3) of the robot."""
    poses = model.link_poses(q)
    total, first, second = 0.0, 0.0, 0.0
    for body in model.bodies:
        if body.inertial is None:
            continue
        rot, pos = poses[body.name][:, :3, :3], poses[body.name][:, :3, 3]
        com = rot @ body.inertial.com + pos
        inertia = rot @ body.inertial.inertia @ np.swapaxes(rot, 1, 2)
        shift = np.einsum("ni,ni->n", com, com)[:, None, None] * np.eye(3) - np.einsum(
            "ni,nj->nij", com, com
        )
        total += body.inertial.mass
        first = first + body.inertial.mass * com
        second = second + inertia + body.inertial.mass * shift
    return total, first / total, second


@pytest.mark.slow
@FAST
@given(configurations())
def test_whole_robot_com_and_inertia_are_mirrored_in_the_world(q):
    mass_r, com_r, inertia_r = _world_mass_properties(RIGHT, q)
    mass_l, com_l, inertia_l = _world_mass_properties(LEFT, q)
    assert mass_l == mass_r
    np.testing.assert_allclose(com_l, com_r @ MIRROR, atol=TOL)
    np.testing.assert_allclose(inertia_l, MIRROR @ inertia_r @ MIRROR, atol=TOL)


# --------------------------------------------------------------------------------------
# Table 4's sign conventions, on both arms.


def _anatomical(model, vectors: np.ndarray) -> np.ndarray:
    """World vectors (N, 3) in the arm's own basis (forward, up, lateral)."""
    basis = np.stack([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], LATERAL[model.arm]])
    return vectors @ basis.T


@FAST
@given(configurations())
def test_elbow_flexion_follows_table_4_on_both_arms(q):
    """Table 4: q6 = -90 deg is full extension, 0 is flexed 90 deg. The anatomical flexion is
    the angle of the forearm (x4) from the direction it has at full extension (-y3, the upper
    arm's long axis away from the shoulder), toward x3; it must equal q6 + 90 deg."""
    q6 = q[:, COORDINATE_INDEX["elbow_flexion"]]
    for model in (RIGHT, LEFT):
        poses = model.link_poses(q)
        forearm, down, front = (_column(poses, "forearm", 0), -_column(poses, "upper_arm", 1),
                                _column(poses, "upper_arm", 0))  # fmt: skip
        flexion = np.arctan2(np.einsum("ni,ni->n", forearm, front),
                             np.einsum("ni,ni->n", forearm, down))  # fmt: skip
        np.testing.assert_allclose(flexion, q6 + math.pi / 2, atol=1e-12, err_msg=model.arm)


@pytest.mark.parametrize("model", [RIGHT, LEFT], ids=["right", "left"])
def test_elbow_extremes_in_the_world(model):
    """With the passive joints at 0: fully extended the forearm hangs down, flexed 90 deg it
    points forward (x of frame 0) -- on both arms, since x and y lie in the mirror plane."""
    poses = {}
    for q6 in (-90.0, 0.0):
        q = model.default_q.copy()
        q[:8] = 0.0
        q[COORDINATE_INDEX["elbow_flexion"]] = math.radians(q6)
        poses[q6] = model.link_poses(q[None])
    np.testing.assert_allclose(_column(poses[-90.0], "forearm", 0)[0], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(_column(poses[0.0], "forearm", 0)[0], [1, 0, 0], atol=1e-12)


@pytest.mark.slow
@FAST
@given(configurations(), _unit(0.01, 0.5))
def test_forearm_rotation_has_the_same_anatomical_sense_on_both_arms(q, step):
    """Increasing q8 turns the wrist base's y axis (the handle's long axis, thumb side of the
    grip) about the forearm the same anatomical way on both arms: toward lateral (see
    docs/conventions.md on Table 4's forearm row). The turn is measured in each arm's own
    (forward, up, lateral) basis, about the forearm's own long axis."""
    q2 = q.copy()
    q2[:, COORDINATE_INDEX["forearm_pronation"]] += step
    senses = {}
    for model in (RIGHT, LEFT):
        before, after = model.link_poses(q), model.link_poses(q2)
        axis = _anatomical(model, _column(before, "forearm", 0))
        y_before = _anatomical(model, _column(before, "wrist_base", 1))
        y_after = _anatomical(model, _column(after, "wrist_base", 1))
        # Signed turn about the forearm axis in a right-handed (forward, up, lateral) basis.
        senses[model.arm] = np.einsum("ni,ni->n", np.cross(y_before, y_after), axis)
        expected = math.sin(step)
        np.testing.assert_allclose(senses[model.arm], expected, atol=1e-9, err_msg=model.arm)
    np.testing.assert_allclose(senses["left"], senses["right"], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(ALPHA_BETA, ALPHA_BETA, XC)
def test_wrist_angles_have_the_same_anatomical_sense_on_both_arms(alpha, beta, xc):
    """The wrist ring's long axis x13 seen from the wrist base (frame 5), in each arm's own
    (forward, up, lateral) basis, is (cos a cos b, sin b, -sin a cos b) on both arms
    (5R13 = R_Y(alpha) R_Z(beta) R_X(gamma), Eq. 3): positive alpha (Table 4: flexion) tilts
    the hand medially, toward the palm of a thumb-up grip; positive beta (radial deviation)
    tilts it up, toward the thumb."""
    sol = solve_rps([[alpha, beta, xc]])
    assume(sol.status[0] == Status.OK)
    q = RIGHT.default_q.copy()
    q[8:17] = serial_from_rps(sol.q)[0]
    expected = [math.cos(alpha) * math.cos(beta), math.sin(beta),
                -math.sin(alpha) * math.cos(beta)]  # fmt: skip
    for model in (RIGHT, LEFT):
        poses = model.link_poses(q[None])
        rel = np.swapaxes(poses["wrist_base"][:, :3, :3], 1, 2) @ poses["wrist_ring"][:, :3, :3]
        # Frame 5's z axis is lateral on the right arm and medial on the left (det M = -1).
        lateral_sign = 1.0 if model.arm == "right" else -1.0
        x13 = rel[0, :, 0] * np.array([1.0, 1.0, lateral_sign])
        np.testing.assert_allclose(x13, expected, atol=1e-9, err_msg=model.arm)


# --------------------------------------------------------------------------------------
# The built folders of both arms.


def test_both_arms_build_with_their_manifest(default_builds):
    """The file-level mirror checks are the writers' (tests/writers, tests/engines); here: each
    arm's folder holds the same files, and each manifest names its arm and the mirror plane."""
    results = default_builds
    names = {
        arm: sorted(p.relative_to(r.out_dir).as_posix() for p in r.files)
        for arm, r in results.items()
    }
    assert names["left"] == names["right"]
    assert {"meii_exo.urdf", "meii_exo.urdf.xacro", "meii_exo.srdf", "meii_exo.osim",
            "manifest.json"} <= set(names["left"])  # fmt: skip
    for arm, result in results.items():
        assert result.manifest["arm"] == arm
        assert result.manifest["mirror_plane_normal"] == [0.0, 0.0, 1.0]
        assert result.manifest["robot_name"] == f"meii_exo_{arm}"
    assert f'name="{LEFT.robot_name}"' in (results["left"].out_dir / "meii_exo.urdf").read_text()
