"""The Moco-ready writer (meii_model.writers.moco): the .osim with its locked joints welded.

Without OpenSim: the element tree against the .osim writer's and against the model's own
kinematics. OpenSim's and Moco's verdicts: tests/validate/checks/test_moco.py.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lxml import etree

from meii_model.kinematics.rotations import rot_x, rot_y, rot_z
from meii_model.robot.model import PASSIVE, build_model
from meii_model.robot.physics import WRIST_COORDINATES
from meii_model.robot.subject import SCHEMA, SubjectSettings
from meii_model.writers import DEFAULT_FORMATS, FORMATS, moco, osim

PASSIVE_JOINTS = {"cart", "slide_height", "shoulder_abduction", "counterweight",
                  "handle_position"}  # fmt: skip


def _children(root, path):
    return {e.get("name"): e for e in root.find(f"Model/{path}/objects")}


def _offset(frame) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = [float(v) for v in frame.findtext("translation").split()]
    a = [float(v) for v in frame.findtext("orientation").split()]
    pose[:3, :3] = rot_x(a[0]) @ rot_y(a[1]) @ rot_z(a[2])
    return pose


def test_registered_as_the_moco_format_outside_the_default_build():
    assert FORMATS["moco"] is moco and moco.FILENAME == "meii_exo_moco.osim"
    assert "moco" not in DEFAULT_FORMATS


@pytest.mark.parametrize("arm", ["right", "left"])
def test_the_passive_joints_are_welds_and_everything_else_is_the_osim(arm):
    model = build_model(arm)
    ours, theirs = moco.to_element(model), osim.to_element(model)
    joints, osim_joints = _children(ours, "JointSet"), _children(theirs, "JointSet")
    assert list(joints) == list(osim_joints)  # the same joints, in the same order
    welded = {name for name, j in joints.items() if j.tag == "WeldJoint"}
    assert welded == PASSIVE_JOINTS | {"wrist_ring_mount"}
    for name in PASSIVE_JOINTS:
        assert joints[name].find("coordinates") is None
        for tag in ("socket_parent_frame", "socket_child_frame"):
            assert joints[name].findtext(tag) == osim_joints[name].findtext(tag)
    coordinates = list(ours.iter("Coordinate"))
    assert sorted(c.get("name") for c in coordinates) == sorted(
        [c.name for c in model.coordinates if c.role != PASSIVE] + list(WRIST_COORDINATES))
    assert len(coordinates) == 11 + 6
    assert all(c.findtext("locked") == "false" for c in coordinates)
    for path in ("BodySet", "ConstraintSet", "ForceSet"):  # bodies, loops, friction, stops,
        a = [etree.tostring(e) for e in _children(ours, path).values()]  # actuators
        b = [etree.tostring(e) for e in _children(theirs, path).values()]
        assert a == b, path
    for name, joint in joints.items():  # the moving joints are untouched
        if name not in welded:
            assert etree.tostring(joint) == etree.tostring(osim_joints[name])


passive_values = st.fixed_dictionaries({
    field: st.floats(rng.lower, rng.upper, allow_nan=False)
    for field, rng in SCHEMA["passive"].values()
})  # fmt: skip


@settings(max_examples=15, deadline=None)
@given(values=passive_values, arm=st.sampled_from(["right", "left"]))
def test_every_weld_holds_its_child_where_the_models_kinematics_put_it(values, arm):
    """Any subject settings: the welded parent offset frame is the child body's pose in its
    parent body at the passive defaults, by the model's own forward kinematics."""
    si = {f: (math.radians(v) if SCHEMA["passive"][k][1].unit == "deg" else v)
          for k, (f, _) in SCHEMA["passive"].items() for v in [values[f]]}  # fmt: skip
    model = build_model(arm, SubjectSettings(**si))
    poses = {k: v[0] for k, v in model.link_poses(model.default_q).items()}
    joints = _children(moco.to_element(model), "JointSet")
    for name in PASSIVE_JOINTS:
        joint = joints[name]
        frame = joint.find("frames/PhysicalOffsetFrame")
        parent = frame.findtext("socket_parent").rsplit("/", 1)[-1]
        child = joint.findtext("socket_child_frame").rsplit("/", 1)[-1]
        expected = np.linalg.inv(poses["world" if parent == "ground" else parent]) @ poses[child]
        assert np.allclose(_offset(frame), expected, atol=1e-12, rtol=0), name


def test_a_joint_with_locked_and_free_coordinates_is_refused():
    root = osim.to_element(build_model("right"))
    cart_x = next(c for c in root.iter("Coordinate") if c.get("name") == "cart_x")
    cart_x.find("locked").text = "false"
    with pytest.raises(ValueError, match="joint cart: coordinates cart_rotation, cart_z are "
                                         "locked and cart_x free"):
        moco.weld_locked_joints(root)


def test_a_force_on_a_welded_coordinate_is_refused_unless_it_may_be_dropped():
    root = osim.to_element(build_model("right"))
    forces = root.find("Model/ForceSet/objects")
    actuator = copy.deepcopy(forces.find("CoordinateActuator"))
    actuator.set("name", "q5_actuator")
    actuator.find("coordinate").text = "shoulder_abduction"
    forces.append(actuator)
    with pytest.raises(ValueError, match="CoordinateActuator q5_actuator acts on the welded "
                                         "coordinate shoulder_abduction"):
        moco.weld_locked_joints(root)
    kept = moco.weld_locked_joints(root, drop=lambda e: e.get("name") == "q5_actuator")
    assert "q5_actuator" not in _children(kept, "ForceSet")


def test_a_transform_it_cannot_evaluate_is_refused():
    root = osim.to_element(build_model("right"))
    joint = _children(root, "JointSet")["slide_height"]
    axis = next(a for a in joint.iter("TransformAxis") if a.findtext("coordinates"))
    axis.find("LinearFunction").tag = "SimmSpline"
    with pytest.raises(ValueError, match="joint slide_height: a SimmSpline"):
        moco.weld_locked_joints(root)


def test_joint_transform_composes_translations_then_body_fixed_rotations():
    """Against the closed form of a two-rotation CustomJoint (OpenSim's composition)."""
    joint = etree.fromstring(
        "<CustomJoint name='j'><SpatialTransform>"
        "<TransformAxis name='rotation1'><coordinates>a</coordinates><axis>0 1 0</axis>"
        "<LinearFunction name='function'><coefficients>2 0.1</coefficients></LinearFunction>"
        "</TransformAxis>"
        "<TransformAxis name='rotation2'><coordinates/><axis>1 0 0</axis>"
        "<Constant name='function'><value>0.3</value></Constant></TransformAxis>"
        "<TransformAxis name='translation1'><coordinates>b</coordinates><axis>1 0 0</axis>"
        "<LinearFunction name='function'><coefficients>1 0</coefficients></LinearFunction>"
        "</TransformAxis></SpatialTransform></CustomJoint>")  # fmt: skip
    pose = moco.joint_transform(joint, {"a": 0.2, "b": -0.4})
    assert np.allclose(pose[:3, :3], rot_y(0.5) @ rot_x(0.3), atol=1e-15)
    assert np.allclose(pose[:3, 3], [-0.4, 0, 0], atol=1e-15)
