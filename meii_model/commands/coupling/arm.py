"""The embedded arm: upper arm, forearm and hand sized from a published anthropometric table.

Segment lengths, masses, centres of mass and radii of gyration are de Leva's adjustments of
Zatsiorsky-Seluyanov's segment parameters (P. de Leva, 'Adjustments to Zatsiorsky-Seluyanov's
segment inertia parameters', J. Biomechanics 29(9):1223-1230, 1996, Table 4, males; the
reference subject is 1.741 m and 73.0 kg). Lengths scale with the subject's height, masses
with the body mass, inertias as ``m (r L)^2`` (docs/coupling.md).

The arm is written as an OpenSim model in the Rajagopal family's conventions, so the reader
that measures third-party models measures this one too: bodies ``humerus_<s>``, ``ulna_<s>``,
``radius_<s>``, ``hand_<s>``; coordinates ``elbow_flex_<s>``, ``pro_sup_<s>``,
``wrist_flex_<s>``, ``wrist_dev_<s>``. Every body frame has ground's axes in the anatomical
position (x forward, y up, z to the subject's right); the shoulder joint centre is ground's
origin and the upper arm is welded there (the exo holds the upper arm; the person sits still).
The left arm is the mirror image through z = 0, the way the exo's left arm is
(``meii_model.robot.model.mirror_model``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from lxml import etree

from meii_model.kinematics.serial import REVOLUTE, JointSpec
from meii_model.params import GRAVITY
from meii_model.robot.model import MIRROR, mirror_axis
from meii_model.robot.subject import BodySize
from meii_model.writers._format import fmt, fmt_vec, xml_bytes
from meii_model.writers.osim import DOCUMENT_VERSION, spatial_transform

#: de Leva (1996) reference subject (male).
REFERENCE_HEIGHT = 1.741  # m
REFERENCE_MASS = 73.0  # kg


@dataclass(frozen=True)
class SegmentRow:
    """One row of de Leva's Table 4 (males): length (m, of the 1.741 m subject), mass (fraction
    of body mass), centre of mass (fraction of the length from the proximal end), radii of
    gyration (fractions of the length) about the sagittal, transverse and longitudinal axes."""

    length: float
    mass: float
    com: float
    r_sagittal: float
    r_transverse: float
    r_longitudinal: float


DE_LEVA_MALE = {
    # shoulder joint centre -> elbow joint centre
    "upper_arm": SegmentRow(0.2817, 0.0271, 0.5772, 0.285, 0.269, 0.158),
    # elbow joint centre -> wrist joint centre (stylion)
    "forearm": SegmentRow(0.2689, 0.0162, 0.4574, 0.276, 0.265, 0.121),
    # wrist joint centre -> third metacarpale
    "hand": SegmentRow(0.0862, 0.0061, 0.7900, 0.628, 0.513, 0.401),
}
#: Range of each coordinate (deg): elbow and wrist from the Rajagopal family's files,
#: pro/sup 0 (supinated, palm forward in the anatomical position) .. 160 deg (pronated).
RANGES_DEG = {
    "elbow_flex": (0.0, 150.0),
    "pro_sup": (0.0, 160.0),
    "wrist_flex": (-70.0, 70.0),
    "wrist_dev": (-25.0, 35.0),
}
#: Defaults (deg): elbow flexed 90 deg, forearm neutral (thumb forward when hanging).
DEFAULTS_DEG = {"elbow_flex": 90.0, "pro_sup": 90.0, "wrist_flex": 0.0, "wrist_dev": 0.0}
#: Joint axes of the right arm in the anatomical position (ground axes), positive as named:
#: flexion moves the forearm forward; pronation turns the thumb forward from the lateral side
#: (about the forearm's proximal direction, +y); wrist flexion moves the hand toward the palm
#: (forward); radial deviation toward the thumb (lateral, +z).
AXES = {
    "elbow_flex": (0.0, 0.0, 1.0),
    "pro_sup": (0.0, 1.0, 0.0),
    "wrist_flex": (0.0, 0.0, 1.0),
    "wrist_dev": (-1.0, 0.0, 0.0),
}


@dataclass(frozen=True)
class Segment:
    name: str
    length: float
    mass: float
    com: np.ndarray  # in the segment's frame (origin at its proximal joint)
    inertia: np.ndarray  # principal moments about the com (Ixx, Iyy, Izz)


def segments(size: BodySize) -> dict[str, Segment]:
    """The three segments scaled to ``size`` (right arm; frames with ground's axes)."""
    out = {}
    for name, row in DE_LEVA_MALE.items():
        length = row.length * size.height / REFERENCE_HEIGHT
        mass = row.mass * size.mass
        # Long axis y; sagittal = about the medio-lateral z, transverse = about x.
        inertia = mass * (length * np.array([row.r_transverse, row.r_longitudinal,
                                             row.r_sagittal])) ** 2  # fmt: skip
        com = np.array([0.0, -row.com * length, 0.0])
        out[name] = Segment(name, length, mass, com, inertia)
    return out


def _sub(parent, tag, text=None, **attrib):
    element = etree.SubElement(parent, tag, **attrib)
    if text is not None:
        element.text = text
    return element


def _body(objects, name: str, mass: float, com, inertia) -> None:
    body = _sub(objects, "Body", name=name)
    _sub(body, "mass", fmt(mass))
    _sub(body, "mass_center", fmt_vec(com))
    _sub(body, "inertia", fmt_vec([*inertia, 0.0, 0.0, 0.0]))


def _custom_joint(objects, name, parent, child, location, coords, side) -> None:
    """A CustomJoint from ``parent`` (offset frame at ``location``, ground's axes) to
    ``child``'s own frame, turning about the listed coordinates' axes in order."""
    joint = _sub(objects, "CustomJoint", name=name)
    _sub(joint, "socket_parent_frame", f"{parent}_offset")
    _sub(joint, "socket_child_frame", f"/bodyset/{child}")
    motions = []
    coordinates = _sub(joint, "coordinates")
    for coord in coords:
        lower, upper = (math.radians(v) for v in RANGES_DEG[coord])
        element = _sub(coordinates, "Coordinate", name=f"{coord}_{side[0]}")
        _sub(element, "default_value", fmt(math.radians(DEFAULTS_DEG[coord])))
        _sub(element, "default_speed_value", "0")
        _sub(element, "range", fmt_vec([lower, upper]))
        _sub(element, "clamped", "true")
        _sub(element, "locked", "false")
        axis = np.array(AXES[coord])
        axis = axis if side == "right" else mirror_axis(REVOLUTE, axis)  # a pseudovector
        motions.append(JointSpec(f"{coord}_{side[0]}", parent, child, REVOLUTE, np.eye(4),
                                 axis, f"{coord}_{side[0]}"))  # fmt: skip
    frames = _sub(joint, "frames")
    frame = _sub(frames, "PhysicalOffsetFrame", name=f"{parent}_offset")
    _sub(frame, "socket_parent", "/ground" if parent == "ground" else f"/bodyset/{parent}")
    _sub(frame, "translation", fmt_vec(location))
    _sub(frame, "orientation", "0 0 0")
    transform = _sub(joint, "SpatialTransform")
    for axis in spatial_transform(tuple(motions)):
        element = _sub(transform, "TransformAxis", name=axis.slot)
        _sub(element, "coordinates", axis.coordinate or "")
        _sub(element, "axis", fmt_vec(axis.axis))
        if axis.coordinate:
            _sub(_sub(element, "LinearFunction", name="function"), "coefficients", "1 0")
        else:
            _sub(_sub(element, "Constant", name="function"), "value", "0")


def arm_element(side: str, size: BodySize) -> etree._Element:
    """The embedded arm as an ``<OpenSimDocument>``."""
    s = side[0]
    mirror = np.eye(3) if side == "right" else MIRROR
    seg = segments(size)
    root = etree.Element("OpenSimDocument", Version=DOCUMENT_VERSION)
    model = _sub(root, "Model", name=f"meii_embedded_arm_{side}")
    _sub(model, "credits", (
        "Embedded arm of meii-model: segment parameters of P. de Leva, J. Biomech. 29(9) "
        f"1223-1230 (1996), Table 4 (males), scaled to {fmt(size.height)} m and "
        f"{fmt(size.mass)} kg."))  # fmt: skip
    _sub(model, "length_units", "meters")
    _sub(model, "force_units", "N")
    _sub(model, "gravity", fmt_vec(GRAVITY))
    _sub(model, "Ground", name="ground")
    bodies = _sub(_sub(model, "BodySet", name="bodyset"), "objects")
    upper, fore, hand = seg["upper_arm"], seg["forearm"], seg["hand"]
    _body(bodies, f"humerus_{s}", upper.mass, mirror @ upper.com, upper.inertia)
    # The forearm's mass rides on the ulna; the radius is a massless link that carries the
    # hand about the pro/sup axis (a single-bone forearm, as the table has one segment).
    _body(bodies, f"ulna_{s}", fore.mass, mirror @ fore.com, fore.inertia)
    _body(bodies, f"radius_{s}", 0.0, np.zeros(3), np.zeros(3))
    _body(bodies, f"hand_{s}", hand.mass, mirror @ hand.com, hand.inertia)
    joints = _sub(_sub(model, "JointSet", name="jointset"), "objects")
    weld = _sub(joints, "WeldJoint", name=f"shoulder_{s}")
    _sub(weld, "socket_parent_frame", "/ground")
    _sub(weld, "socket_child_frame", f"/bodyset/humerus_{s}")
    down = np.array([0.0, -1.0, 0.0])
    _custom_joint(joints, f"elbow_{s}", f"humerus_{s}", f"ulna_{s}", upper.length * down,
                  ["elbow_flex"], side)  # fmt: skip
    _custom_joint(joints, f"radioulnar_{s}", f"ulna_{s}", f"radius_{s}", np.zeros(3),
                  ["pro_sup"], side)  # fmt: skip
    _custom_joint(joints, f"radius_hand_{s}", f"radius_{s}", f"hand_{s}", fore.length * down,
                  ["wrist_flex", "wrist_dev"], side)  # fmt: skip
    return root


def write_arm(path, side: str, size: BodySize) -> None:
    """Write the embedded arm's ``.osim`` to ``path``."""
    with open(path, "wb") as handle:
        handle.write(xml_bytes(arm_element(side, size)))
