"""OpenSim 4.6 model (``.osim``): a translation of :class:`~meii_model.robot.model.RobotModel`.

Built with lxml, so that files can be written without OpenSim installed; OpenSim only judges
them (``meii_model.engines.opensim_engine``, ``tests/writers/test_osim.py``). Decisions and
the tests that hold them: ``docs/opensim.md``.

- Ground is frame 0 (the model's ``world``); one Body per Table 7 frame 1..14, its frame
  exactly that frame, with the mass properties of Section 4 as the model holds them.
- Massless helper links are not bodies: a run of joints through them becomes one
  CustomJoint (the cart ``0_1T = Trans(q2, -a0, q3) R_Y(q1)``: q1-q3; the spherical bearing
  ``9_12T = R_X(q15) R_Y(q16) R_Z(q17)``: q15-q17).
- Every other moving joint is a one-coordinate CustomJoint with the model's axis written as
  it is (no axis-aligning frames, so no gimbal-locked Euler angles and the mirrored left arm
  needs nothing special); the fixed ring mount ``12_13T`` is a WeldJoint.
- Loop closures are PointConstraints; Table 2's friction (``model.friction``) and the hard
  stops (``meii_model.robot.physics``) are forces OpenSim applies; the five actuated coordinates
  have CoordinateActuators.
- With ``WriteOptions.wrist_friction`` "exact" (the default), the auxiliary wrist body
  (``physics.wrist_body``): a Body on a CustomJoint from frame 5 whose six coordinates are the
  RPS variables (``wrist_xc`` ... ``wrist_gamma``), welded to the ring (WeldConstraint), with
  Table 2's wrist rows on ``wrist_alpha`` and ``wrist_beta``; it carries a share of the ring's
  mass, which the ring's Body gives up. With "rails": the 18 coordinates of Table 6 only, the
  wrist rows as one friction force per rail (``physics.rail_friction``), the law the MJCF
  and the URDF carry there too.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.kinematics.rotations import rot_x, rot_y, rot_z, xyz_body_fixed_from_matrix
from meii_model.kinematics.serial import FIXED, PRISMATIC, REVOLUTE, JointSpec
from meii_model.params import GRAVITY
from meii_model.robot import physics
from meii_model.robot.model import ACTUATED, DEPENDENT, Body, CoordinateSpec, Inertial, RobotModel
from meii_model.writers._format import WriteOptions, fmt, fmt_vec, write_file, xml_bytes

#: The file's name in a build folder (the same for both arms; the arm is in the model's name).
FILENAME = "meii_exo.osim"
USES_MESHES = True
#: ``OpenSimDocument Version`` of OpenSim 4.6 (older versions load with an update message).
DOCUMENT_VERSION = "40600"
GROUND_PATH = "/ground"
CREDITS = (
    "Serial representation of the MAHI Exo-II written by meii-model {version} from "
    "N. Dunkelberger and C. G. McDonald, 'Kinematic and Dynamic Modeling of the MAHI Exo-II' "
    "(2020): Tables 5-7 (kinematics) and Section 4 (mass properties)."
)
PUBLICATIONS = (
    "N. Dunkelberger, C. G. McDonald, 'Kinematic and Dynamic Modeling of the MAHI Exo-II', "
    "2020. J. A. French, C. G. Rose, M. K. O'Malley, 'System characterization of MAHI Exo-II: "
    "a robotic exoskeleton for upper extremity rehabilitation', ASME DSCC 2014 (Tables 1-3)."
)
#: Largest |R - R(euler)| accepted when writing a frame orientation as X-Y-Z Euler angles.
EULER_TOLERANCE = 1e-12


@dataclass(frozen=True, eq=False)
class OsimJoint:
    """One OpenSim joint: one model joint, or a run of them through massless helper links.

    ``origin`` is the fixed transform from the parent body to the joint's parent offset frame
    (the first model joint's origin); ``motions`` are the moving model joints in chain order
    (empty for a WeldJoint). The child frame is the child body's own frame.
    """

    name: str
    parent: str
    child: str
    origin: np.ndarray
    motions: tuple[JointSpec, ...]


@dataclass(frozen=True)
class TransformAxis:
    """One of the six axes of a CustomJoint's SpatialTransform; ``coordinate`` None: 0."""

    slot: str  # rotation1..3, translation1..3
    axis: np.ndarray
    coordinate: str | None


# --------------------------------------------------------------------------------------
# From the model's joints to OpenSim joints.


def helper_links(model: RobotModel) -> set[str]:
    """Bodies that carry no Table 7 frame (massless links between one paper transform's
    coordinates): not bodies in OpenSim."""
    return {b.name for b in model.bodies if b.frame is None}


def osim_joints(model: RobotModel) -> list[OsimJoint]:
    """The model's joints, runs through helper links merged, parents first."""
    helpers = helper_links(model)
    children: dict[str, list[JointSpec]] = {}
    for joint in model.joints:
        children.setdefault(joint.parent, []).append(joint)
    out = []
    for joint in model.joints:
        if joint.parent in helpers:
            continue  # part of the run that starts at a real body
        run = [joint]
        while run[-1].child in helpers:
            following = children.get(run[-1].child, [])
            if len(following) != 1:
                raise ValueError(f"helper link {run[-1].child} must have exactly one child joint")
            run.append(following[0])
        out.append(_merge(run))
    return out


def _merge(run: list[JointSpec]) -> OsimJoint:
    # Composing the fixed origins is only possible where all but the first are identities:
    # a CustomJoint has one parent offset frame and no frame between its axes.
    for joint in run[1:]:
        if not np.array_equal(joint.origin, np.eye(4)):
            raise ValueError(f"joint {joint.name}: a merged joint needs an identity origin")
    motions = tuple(j for j in run if j.kind != FIXED)
    if len(run) == 1:
        name = run[0].name
    else:
        name = os.path.commonprefix([j.name for j in run]).rstrip("_")
        name = name or f"{run[0].parent}_to_{run[-1].child}"
    return OsimJoint(name, run[0].parent, run[-1].child, run[0].origin, motions)


def spatial_transform(motions: tuple[JointSpec, ...]) -> list[TransformAxis]:
    """The six TransformAxis of a CustomJoint for ``motions`` (chain order).

    OpenSim composes ``X = Trans(t1 + t2 + t3) R1 R2 R3`` (translations along axes of the
    parent offset frame, body-fixed rotations), so every translation must precede every
    rotation in the chain. Rotations keep the chain order; translations commute and go to the
    slot of their dominant axis (x: translation1, ...). Unused axes complete a basis.
    """
    rotations = [m for m in motions if m.kind == REVOLUTE]
    translations = [m for m in motions if m.kind == PRISMATIC]
    kinds = [m.kind for m in motions]
    if REVOLUTE in kinds and PRISMATIC in kinds[kinds.index(REVOLUTE) :]:
        names = ", ".join(m.name for m in motions)
        raise ValueError(f"joints {names}: a translation after a rotation is not a CustomJoint")
    if len(rotations) > 3 or len(translations) > 3:
        raise ValueError("a CustomJoint has at most three rotations and three translations")
    rot_axes = _complete_basis([m.axis for m in rotations])
    trans_axes = _slots_by_dominant_axis(translations)
    rot_names = [m.coordinate for m in rotations] + [None] * (3 - len(rotations))
    axes = [
        TransformAxis(f"rotation{i + 1}", axis, name)
        for i, (axis, name) in enumerate(zip(rot_axes, rot_names, strict=True))
    ]
    axes += [
        TransformAxis(f"translation{i + 1}", axis, coordinate)
        for i, (axis, coordinate) in enumerate(trans_axes)
    ]
    return axes


def _complete_basis(axes: list[np.ndarray]) -> list[np.ndarray]:
    """``axes`` followed by unit axes x, y, z that keep the set independent, three in all."""
    basis = [np.asarray(a, float) for a in axes]
    for unit in np.eye(3):
        if len(basis) == 3:
            break
        if np.linalg.matrix_rank(np.array(basis + [unit]), tol=1e-9) == len(basis) + 1:
            basis.append(unit)
    if len(basis) != 3:
        raise ValueError("CustomJoint axes must be linearly independent")
    return basis


def _slots_by_dominant_axis(translations: list[JointSpec]):
    dominant = [int(np.argmax(np.abs(m.axis))) for m in translations]
    if len(set(dominant)) != len(dominant):  # no natural slot: chain order
        axes = _complete_basis([m.axis for m in translations])
        names = [m.coordinate for m in translations] + [None] * (3 - len(translations))
        return list(zip(axes, names, strict=True))
    slots: list[tuple[np.ndarray, str | None]] = [(unit, None) for unit in np.eye(3)]
    for k, motion in zip(dominant, translations, strict=True):
        slots[k] = (np.asarray(motion.axis, float), motion.coordinate)
    if np.linalg.matrix_rank(np.array([a for a, _ in slots]), tol=1e-9) != 3:
        raise ValueError("CustomJoint axes must be linearly independent")
    return slots


def orientation(rotation: np.ndarray) -> np.ndarray:
    """An offset frame's ``<orientation>``: body-fixed X-Y-Z Euler angles (rad) of ``rotation``.

    Raises ValueError where the angles do not reproduce the rotation (gimbal lock, or a
    reflection, which no Euler angles can represent).
    """
    angles = xyz_body_fixed_from_matrix(rotation)
    back = rot_x(angles[0]) @ rot_y(angles[1]) @ rot_z(angles[2])
    if not np.max(np.abs(back - rotation)) <= EULER_TOLERANCE:
        raise ValueError(f"rotation {np.round(rotation, 6).tolist()} has no X-Y-Z Euler angles")
    return angles


# --------------------------------------------------------------------------------------
# XML.


def _sub(parent: etree._Element, tag: str, text: str | None = None, **attrib) -> etree._Element:
    element = etree.SubElement(parent, tag, **attrib)
    if text is not None:
        element.text = text
    return element


def _set(parent: etree._Element, tag: str, name: str) -> etree._Element:
    """``<tag name=name><objects/></tag>``: returns ``objects``."""
    return _sub(_sub(parent, tag, name=name), "objects")


def _frame_path(body: str) -> str:
    return GROUND_PATH if body == "world" else f"/bodyset/{body}"


def _body(parent: etree._Element, body: Body, options: WriteOptions,
          inertial: Inertial | None = None) -> None:  # fmt: skip
    """A Body; ``inertial`` (default: the body's own) is what the file gives it."""
    element = _sub(parent, "Body", name=body.name)
    inertial = body.inertial if inertial is None else inertial
    if inertial is None:  # frame 12 (errata 16): a massless frame
        mass, com, inertia = 0.0, np.zeros(3), np.zeros((3, 3))
    else:
        mass, com, inertia = inertial.mass, inertial.com, inertial.inertia
    _sub(element, "mass", fmt(mass))
    _sub(element, "mass_center", fmt_vec(com))
    i = inertia
    _sub(element, "inertia", fmt_vec([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]))
    if body.mesh:
        geometry = _sub(element, "attached_geometry")
        mesh = _sub(geometry, "Mesh", name=f"{body.name}_mesh")
        _sub(mesh, "socket_frame", "..")
        _sub(mesh, "scale_factors", "1 1 1")
        # OpenSim resolves a relative path against the model file's folder; it knows no
        # package:// URIs, so the mesh_uri option (URDF's) does not apply here.
        _sub(mesh, "mesh_file", f"{options.mesh_dir}/{body.mesh}")


def _coordinate(parent: etree._Element, spec: CoordinateSpec) -> None:
    element = _sub(parent, "Coordinate", name=spec.name)
    _sub(element, "default_value", fmt(spec.default))
    _sub(element, "default_speed_value", "0")
    _sub(element, "range", fmt_vec([spec.lower, spec.upper]))
    _sub(element, "clamped", "true")
    _sub(element, "locked", "true" if spec.locked else "false")
    # The RPS loop sets the dependent coordinates: OpenSim's assembler may move them freely
    # to close the loops, while it keeps the rails (and everything else) where they are set.
    free = "true" if spec.role == DEPENDENT else "false"
    _sub(element, "is_free_to_satisfy_constraints", free)


def _aux_coordinate(parent: etree._Element, spec: physics.AuxiliaryCoordinate) -> None:
    """An auxiliary coordinate: never locked, never clamped, free to close the weld."""
    element = _sub(parent, "Coordinate", name=spec.name)
    _sub(element, "default_value", fmt(spec.default))
    _sub(element, "default_speed_value", "0")
    _sub(element, "range", fmt_vec([spec.lower, spec.upper]))
    _sub(element, "clamped", "false")
    _sub(element, "locked", "false")
    _sub(element, "is_free_to_satisfy_constraints", "true")


def _mass_element(parent: etree._Element, inertial: Inertial) -> None:
    _sub(parent, "mass", fmt(inertial.mass))
    _sub(parent, "mass_center", fmt_vec(inertial.com))
    i = inertial.inertia
    _sub(parent, "inertia", fmt_vec([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]))


def _wrist_body(bodies: etree._Element, joints: etree._Element,
                wrist: physics.WristBody) -> None:  # fmt: skip
    """The auxiliary wrist body and its six-coordinate CustomJoint from frame 5."""
    _mass_element(_sub(bodies, "Body", name=wrist.name), wrist.inertial)
    merged = _merge(list(wrist.joints))
    element = _sub(joints, "CustomJoint", name=wrist.name)
    offset = f"{merged.parent}_offset"
    _sub(element, "socket_parent_frame", offset)
    _sub(element, "socket_child_frame", _frame_path(wrist.name))
    axes = spatial_transform(merged.motions)
    coordinates = _sub(element, "coordinates")
    specs = {c.name: c for c in wrist.coordinates}
    for axis in axes:
        if axis.coordinate:
            _aux_coordinate(coordinates, specs[axis.coordinate])
    _offset_frame(_sub(element, "frames"), offset, merged.parent, merged.origin)
    transform = _sub(element, "SpatialTransform")
    for axis in axes:
        _transform_axis(transform, axis)


#: The weld's frame on the ring: at the RPS ring centre, the ring's axes.
RING_CENTRE_FRAME = "wrist_ring_centre"


def _wrist_weld(objects: etree._Element, wrist: physics.WristBody) -> None:
    element = _sub(objects, "WeldConstraint", name=wrist.weld)
    _sub(element, "socket_frame1", _frame_path(wrist.name))
    _sub(element, "socket_frame2", RING_CENTRE_FRAME)
    frame = _sub(_sub(element, "frames"), "PhysicalOffsetFrame", name=RING_CENTRE_FRAME)
    _sub(frame, "socket_parent", _frame_path(wrist.ring))
    _sub(frame, "translation", fmt_vec(wrist.centre))
    _sub(frame, "orientation", "0 0 0")


def _offset_frame(parent: etree._Element, name: str, body: str, origin: np.ndarray) -> None:
    frame = _sub(parent, "PhysicalOffsetFrame", name=name)
    _sub(frame, "socket_parent", _frame_path(body))
    _sub(frame, "translation", fmt_vec(origin[:3, 3]))
    _sub(frame, "orientation", fmt_vec(orientation(origin[:3, :3])))


def _joint(parent: etree._Element, joint: OsimJoint, model: RobotModel) -> None:
    tag = "CustomJoint" if joint.motions else "WeldJoint"
    element = _sub(parent, tag, name=joint.name)
    offset = f"{'ground' if joint.parent == 'world' else joint.parent}_offset"
    _sub(element, "socket_parent_frame", offset)
    _sub(element, "socket_child_frame", _frame_path(joint.child))  # the body frame itself
    if joint.motions:
        axes = spatial_transform(joint.motions)
        coordinates = _sub(element, "coordinates")
        # In SpatialTransform order (rotations first): the order OpenSim keeps them in.
        for axis in axes:
            if axis.coordinate:
                _coordinate(coordinates, model.coordinate(axis.coordinate))
    _offset_frame(_sub(element, "frames"), offset, joint.parent, joint.origin)
    if joint.motions:
        transform = _sub(element, "SpatialTransform")
        for axis in axes:
            _transform_axis(transform, axis)


def _transform_axis(parent: etree._Element, axis: TransformAxis) -> None:
    element = _sub(parent, "TransformAxis", name=axis.slot)
    _sub(element, "coordinates", axis.coordinate or "")
    _sub(element, "axis", fmt_vec(axis.axis))
    if axis.coordinate:
        function = _sub(element, "LinearFunction", name="function")
        _sub(function, "coefficients", "1 0")
    else:
        function = _sub(element, "Constant", name="function")
        _sub(function, "value", "0")


def _constraints(parent: etree._Element, model: RobotModel,
                 wrist: physics.WristBody | None) -> None:  # fmt: skip
    objects = _set(parent, "ConstraintSet", "constraintset")
    for closure in model.closures:
        element = _sub(objects, "PointConstraint", name=closure.name)
        _sub(element, "socket_body_1", _frame_path(closure.body_1))
        _sub(element, "socket_body_2", _frame_path(closure.body_2))
        _sub(element, "location_body_1", fmt_vec(closure.point_1))
        _sub(element, "location_body_2", fmt_vec(closure.point_2))
    if wrist is not None:
        _wrist_weld(objects, wrist)


def _forces(parent: etree._Element, model: RobotModel,
            wrist: physics.WristBody | None) -> None:  # fmt: skip
    objects = _set(parent, "ForceSet", "forceset")
    _friction_forces(objects, model, wrist)
    _stop_forces(objects, model)
    for spec in model.coordinates:
        if spec.role == ACTUATED:
            # Controls in [-1, 1] times optimal_force: the hardware effort limit holds.
            element = _sub(objects, "CoordinateActuator", name=f"{spec.name}_actuator")
            _sub(element, "min_control", "-1")
            _sub(element, "max_control", "1")
            _sub(element, "coordinate", spec.name)
            _sub(element, "optimal_force", fmt(spec.effort))


# --------------------------------------------------------------------------------------
# The simulated robot: friction and hard stops (``meii_model.robot.physics``, docs/opensim.md).

def _friction_forces(objects: etree._Element, model: RobotModel,
                     wrist: physics.WristBody | None) -> None:  # fmt: skip
    """Table 2 (``model.friction``) as ExpressionBasedCoordinateForces ``<coordinate>_friction``
    ``-b*qdot-s*min(1,max(-1,qdot/v0))``: the elbow and forearm rows; the wrist rows on the
    auxiliary body's ``wrist_alpha`` and ``wrist_beta`` (``wrist`` given), or else as their
    per-rail rows (``physics.rail_friction``) on q12-q14, the law the MJCF and URDF carry."""
    rows = list(physics.coordinate_friction(model))
    rows += list(wrist.friction) if wrist else list(physics.rail_friction(model))
    for row in rows:
        element = _sub(objects, "ExpressionBasedCoordinateForce", name=f"{row.variable}_friction")
        _sub(element, "coordinate", row.variable)
        _sub(element, "expression", physics.friction_expression(row, fmt))


def _stop_forces(objects: etree._Element, model: RobotModel) -> None:
    """An ExpressionBasedCoordinateForce ``<coordinate>_stop`` per hard stop: the
    one-sided spring-damper of ``physics.HardStop.force`` (a CoordinateLimitForce's damping
    pulls a joint back into its stop on the way out, which no MuJoCo limit can)."""
    for stop in physics.hard_stops(model):
        element = _sub(objects, "ExpressionBasedCoordinateForce", name=stop_name(stop.coordinate))
        _sub(element, "coordinate", stop.coordinate)
        _sub(element, "expression", physics.stop_expression(stop, fmt))


def stop_name(coordinate: str) -> str:
    """The stop force of a coordinate: ``<coordinate>_stop``."""
    return f"{coordinate}_stop"


def to_element(model: RobotModel, options: WriteOptions | None = None) -> etree._Element:
    """The ``<OpenSimDocument>`` of the model."""
    options = options or WriteOptions()
    root = etree.Element("OpenSimDocument", Version=DOCUMENT_VERSION)
    element = _sub(root, "Model", name=model.robot_name)
    _sub(element, "credits", CREDITS.format(version=model.version))
    _sub(element, "publications", PUBLICATIONS)
    _sub(element, "length_units", "meters")
    _sub(element, "force_units", "N")
    _sub(element, "gravity", fmt_vec(GRAVITY))
    _sub(element, "Ground", name="ground")
    wrist = physics.wrist_body(model) if options.exact_wrist_friction else None
    bodies = _set(element, "BodySet", "bodyset")
    helpers = helper_links(model)
    for body in model.bodies:
        if body.name != "world" and body.name not in helpers:
            ring = wrist is not None and body.name == wrist.ring
            _body(bodies, body, options, wrist.ring_inertial if ring else None)
    joints = _set(element, "JointSet", "jointset")
    for joint in osim_joints(model):
        _joint(joints, joint, model)
    if wrist is not None:
        _wrist_body(bodies, joints, wrist)
    _constraints(element, model, wrist)
    _forces(element, model, wrist)
    return root


def write(model: RobotModel, out_dir: Path, options: WriteOptions | None = None) -> list[Path]:
    """Write ``out_dir/meii_exo.osim`` (:data:`FILENAME`); returns the written paths."""
    return write_file(out_dir, FILENAME, xml_bytes(to_element(model, options)))


__all__ = [
    "DOCUMENT_VERSION", "FILENAME", "RING_CENTRE_FRAME", "OsimJoint", "TransformAxis",
    "osim_joints", "orientation", "spatial_transform", "stop_name", "to_element", "write",
]  # fmt: skip
