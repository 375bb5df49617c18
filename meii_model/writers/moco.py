"""OpenSim Moco model (``meii_exo_moco.osim``): the ``.osim`` with its locked joints welded.

Moco refuses a model with a locked coordinate ("Moco does not support locked coordinates"),
and OpenSim 4.6's own ``ModOpReplaceJointsWithWelds`` crashes on this robot's passive joints.
This writer therefore transforms the ``.osim`` writer's element tree
(:func:`meii_model.writers.osim.to_element`), whatever it holds, by :func:`weld_locked_joints`:

- every joint whose coordinates are all locked (the passive q1-q5, q7, q18: the subject's
  settings) becomes a ``WeldJoint`` between the same parent and child bodies, its parent
  offset frame moved by the joint's transform at the coordinates' default values
  (:func:`joint_transform`), so that every body keeps its mass properties and its frame;
- everything else is kept as written: the bodies, the moving joints and their coordinates,
  the loop-closure ``PointConstraint``\\ s (Moco's CasADi solver enforces them), the friction
  and hard-stop forces, and the ``CoordinateActuator``\\ s with their controls bounded to
  [-1, 1] times ``optimal_force`` = the motors' effort limits (hardware facts): Moco
  optimises the controls within those bounds, so the forces it finds are within the limits.

A joint with some coordinates locked and others free, a force or constraint on a welded
coordinate, or a transform this module cannot evaluate raises ValueError: the writer never
writes a model that would move differently from the ``.osim``. Decisions and tests:
``docs/moco.md``.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.kinematics.rotations import rot_x, rot_y, rot_z
from meii_model.robot.model import RobotModel
from meii_model.writers import osim
from meii_model.writers._format import WriteOptions, fmt_vec, write_file, xml_bytes

#: The file's name in a build folder.
FILENAME = "meii_exo_moco.osim"
USES_MESHES = True
#: A build writes it only when asked (``--formats ...,moco``): it is for Moco studies.
IN_DEFAULT_BUILD = False
#: What the credits add to the ``.osim``'s.
CREDITS_NOTE = (
    " Moco-ready: the passive joints are WeldJoints at the subject's settings "
    "(OpenSim Moco refuses locked coordinates)."
)
#: Tags of the parts of a joint that a WeldJoint keeps.
WELD_KEEPS = ("socket_parent_frame", "socket_child_frame", "frames")

#: ``(joint element, coordinate values) -> 4x4``: the pose of a joint's child frame in its
#: parent frame at those coordinate values.
JointTransform = Callable[[etree._Element, dict[str, float]], np.ndarray]


# --------------------------------------------------------------------------------------
# A joint's transform at given coordinate values, from its XML.


def axis_rotation(axis, angle: float) -> np.ndarray:
    """The rotation (3, 3) by ``angle`` (rad) about the unit vector along ``axis``."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def _axis_value(axis: etree._Element, values: dict[str, float], joint: str) -> float:
    names = (axis.findtext("coordinates") or "").split()
    function = next((f for f in axis if f.get("name") == "function"), None)
    if function is None:
        raise ValueError(f"joint {joint}: TransformAxis {axis.get('name')} has no function")
    if function.tag == "Constant":
        return float(function.findtext("value"))
    if function.tag == "LinearFunction" and len(names) == 1:
        slope, offset = (float(v) for v in function.findtext("coefficients").split())
        return slope * values[names[0]] + offset
    raise ValueError(f"joint {joint}: a {function.tag} of {names} is not a transform this "
                     "writer evaluates (Constant, LinearFunction of one coordinate)")  # fmt: skip


def joint_transform(joint: etree._Element, values: dict[str, float]) -> np.ndarray:
    """The pose (4, 4) of a WeldJoint's or CustomJoint's child frame in its parent frame at
    coordinate ``values``: OpenSim's ``Trans(sum_i t_i a_i) R(a_1, r_1) R(a_2, r_2)
    R(a_3, r_3)`` (translations along axes of the parent frame, body-fixed rotations; the
    composition :mod:`meii_model.writers.osim` writes). Raises ValueError for any other joint
    or function."""
    name = joint.get("name")
    out = np.eye(4)
    if joint.tag == "WeldJoint":
        return out
    if joint.tag != "CustomJoint":
        raise ValueError(f"joint {name}: a {joint.tag} is not a joint this writer evaluates")
    rotation, translation = np.eye(3), np.zeros(3)
    for axis in joint.findall("SpatialTransform/TransformAxis"):
        direction = np.array(axis.findtext("axis").split(), dtype=float)
        value = _axis_value(axis, values, name)
        if axis.get("name", "").startswith("rotation"):
            rotation = rotation @ axis_rotation(direction, value)
        else:
            translation = translation + direction * value
    out[:3, :3], out[:3, 3] = rotation, translation
    return out


# --------------------------------------------------------------------------------------
# The transform of a model's element tree.


def _offset_pose(frame: etree._Element) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = np.array(frame.findtext("translation").split(), dtype=float)
    angles = np.array(frame.findtext("orientation").split(), dtype=float)
    pose[:3, :3] = rot_x(angles[0]) @ rot_y(angles[1]) @ rot_z(angles[2])
    return pose


def _set_offset_pose(frame: etree._Element, pose: np.ndarray) -> None:
    frame.find("translation").text = fmt_vec(pose[:3, 3])
    frame.find("orientation").text = fmt_vec(osim.orientation(pose[:3, :3]))


def locked_coordinates(model: etree._Element) -> dict[str, float]:
    """Name -> default value of every coordinate of a ``<Model>`` locked in the file."""
    out = {}
    for coordinate in model.iter("Coordinate"):
        if (coordinate.findtext("locked") or "").strip() == "true":
            out[coordinate.get("name")] = float(coordinate.findtext("default_value") or 0.0)
    return out


def _parent_offset(joint: etree._Element) -> etree._Element:
    """The joint's parent offset frame (in its ``<frames>``), created at the identity when
    the joint names a body or ground directly."""
    parent = (joint.findtext("socket_parent_frame") or "").strip()
    frames = joint.find("frames")
    for frame in [] if frames is None else frames:
        if frame.get("name") == parent:
            return frame
    if frames is None:
        frames = etree.SubElement(joint, "frames")
    name = f"{joint.get('name')}_weld_offset"
    frame = etree.SubElement(frames, "PhysicalOffsetFrame", name=name)
    etree.SubElement(frame, "socket_parent").text = parent
    etree.SubElement(frame, "translation").text = "0 0 0"
    etree.SubElement(frame, "orientation").text = "0 0 0"
    joint.find("socket_parent_frame").text = name
    return frame


def _weld(joint: etree._Element, pose: np.ndarray) -> etree._Element:
    """A WeldJoint that holds ``joint``'s child where ``pose`` (child frame in the parent
    frame) puts it: the parent offset frame moved by ``pose``."""
    weld = etree.Element("WeldJoint", name=joint.get("name"))
    for tag in WELD_KEEPS:
        part = joint.find(tag)
        if part is not None:
            weld.append(copy.deepcopy(part))
    frame = _parent_offset(weld)
    _set_offset_pose(frame, _offset_pose(frame) @ pose)
    return weld


def _refers_to(element: etree._Element, names: set[str]) -> set[str]:
    """The names of ``names`` an element refers to as a coordinate."""
    tags = ("coordinate", "dependent_coordinate_name", "independent_coordinate_names",
            "coordinates")  # fmt: skip
    found = set()
    for tag in tags:
        for child in element.iter(tag):
            found.update(set((child.text or "").split()) & names)
    return found


def welded_joints(model: etree._Element) -> list[str]:
    """The joints :func:`weld_locked_joints` turns into WeldJoints: those with coordinates,
    all of them locked. Raises ValueError for a joint with locked and free coordinates."""
    locked = locked_coordinates(model)
    out = []
    for joint in model.find("JointSet/objects"):
        names = [c.get("name") for c in joint.findall("coordinates/Coordinate")]
        held = [n for n in names if n in locked]
        if held and len(held) != len(names):
            free = [n for n in names if n not in locked]
            raise ValueError(f"joint {joint.get('name')}: coordinates {', '.join(held)} are "
                             f"locked and {', '.join(free)} free; Moco needs a joint "
                             "either welded or free")  # fmt: skip
        if held:
            out.append(joint.get("name"))
    return out


def weld_locked_joints(root: etree._Element, transform: JointTransform = joint_transform,
                       drop: Callable[[etree._Element], bool] | None = None
                       ) -> etree._Element:  # fmt: skip
    """A copy of the ``<OpenSimDocument>`` ``root`` with every joint whose coordinates are
    all locked a WeldJoint at their default values (``transform`` gives a joint's child
    frame in its parent frame: :func:`joint_transform` from the XML, or an engine's
    measurement). A force or constraint on a welded coordinate raises ValueError, unless
    ``drop(element)`` says it may be left out (a person's actuators on joints that no longer
    move)."""
    out = copy.deepcopy(root)
    model = out.find("Model")
    locked = locked_coordinates(model)
    names = set(welded_joints(model))
    welded: set[str] = set()
    for joint in list(model.find("JointSet/objects")):
        if joint.get("name") in names:
            coordinates = [c.get("name") for c in joint.findall("coordinates/Coordinate")]
            values = {n: locked[n] for n in coordinates}
            joint.getparent().replace(joint, _weld(joint, transform(joint, values)))
            welded.update(coordinates)
    for set_tag in ("ForceSet", "ConstraintSet", "ControllerSet"):
        objects = model.find(f"{set_tag}/objects")
        for element in [] if objects is None else list(objects):
            found = _refers_to(element, welded)
            if not found:
                continue
            if drop is None or not drop(element):
                raise ValueError(f"{element.tag} {element.get('name')} acts on the welded "
                                 f"coordinate {', '.join(sorted(found))}")  # fmt: skip
            objects.remove(element)
    return out


def to_element(model: RobotModel, options: WriteOptions | None = None) -> etree._Element:
    """The ``<OpenSimDocument>`` of the Moco-ready model: the ``.osim``'s with its locked
    joints welded (:func:`weld_locked_joints`)."""
    root = weld_locked_joints(osim.to_element(model, options))
    credits = root.find("Model/credits")
    credits.text = (credits.text or "") + CREDITS_NOTE
    return root


def write(model: RobotModel, out_dir: Path, options: WriteOptions | None = None) -> list[Path]:
    """Write ``out_dir/meii_exo_moco.osim`` (:data:`FILENAME`); returns the written paths."""
    return write_file(out_dir, FILENAME, xml_bytes(to_element(model, options)))


__all__ = [
    "CREDITS_NOTE", "FILENAME", "IN_DEFAULT_BUILD", "JointTransform", "axis_rotation",
    "joint_transform", "locked_coordinates", "to_element", "weld_locked_joints",
    "welded_joints", "write",
]  # fmt: skip
