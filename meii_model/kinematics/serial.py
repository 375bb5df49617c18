"""The 18-coordinate serial representation (Sections 2.1 and 2.3, Tables 6 and 7).

Two descriptions of the same chain live here, and a test holds them equal:

- :func:`paper_transforms` writes every relative transform as the paper prints it (errata
  applied, ``docs/kinematics.md``); :func:`frame_poses` composes them into the pose of every
  Table 7 frame in the world. This is the *reference* the validation compares engines with.
- :func:`joint_chain` splits the same transforms into joints (a fixed origin, then a motion
  about or along one axis), the form every file format needs. The model is built from it.

Coordinates are arrays ``q`` of shape (N, 18); column ``k - 1`` holds the paper's ``q_k``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meii_model.kinematics.rotations import homogeneous, rot_axis, rot_x, rot_y, rot_z, translation
from meii_model.params import KinematicParams

PASSIVE, ACTUATED, DEPENDENT = "passive", "actuated", "dependent"
REVOLUTE, PRISMATIC, FIXED = "revolute", "prismatic", "fixed"
#: The SI unit of a coordinate's value by its kind: the one place the units are written.
UNITS: dict[str, str] = {REVOLUTE: "rad", PRISMATIC: "m"}


def unit_of(kind: str) -> str:
    """SI unit of a coordinate of ``kind``: "rad" (revolute) or "m" (prismatic)."""
    return UNITS[kind]


@dataclass(frozen=True)
class Coordinate:
    """One generalized coordinate of Table 6."""

    q: int  # the paper's index k of q_k
    name: str
    kind: str  # REVOLUTE or PRISMATIC
    role: str  # PASSIVE (subject setting), ACTUATED (motor), DEPENDENT (set by the RPS loop)
    description: str  # Table 6, with errata 13 applied to q3/q4

    @property
    def unit(self) -> str:
        """SI unit of the coordinate's value: "rad" (revolute) or "m" (prismatic)."""
        return unit_of(self.kind)


COORDINATES: tuple[Coordinate, ...] = (
    Coordinate(1, "cart_rotation", REVOLUTE, PASSIVE, "cart rotation about world y"),
    Coordinate(2, "cart_x", PRISMATIC, PASSIVE, "cart translation in world x"),
    Coordinate(3, "cart_z", PRISMATIC, PASSIVE, "cart translation in world z"),
    Coordinate(4, "slide_height", PRISMATIC, PASSIVE, "vertical slide along y of frame 1"),
    Coordinate(5, "shoulder_abduction", REVOLUTE, PASSIVE, "exo shoulder abduction"),
    Coordinate(6, "elbow_flexion", REVOLUTE, ACTUATED, "exo elbow flexion"),
    Coordinate(7, "counterweight", PRISMATIC, PASSIVE, "counterweight translation"),
    Coordinate(8, "forearm_pronation", REVOLUTE, ACTUATED, "exo forearm pronation"),
    Coordinate(9, "slider1_rotation", REVOLUTE, DEPENDENT, "slider 1 rotation, theta1 - pi/2"),
    Coordinate(10, "slider2_rotation", REVOLUTE, DEPENDENT, "slider 2 rotation, theta2 - pi/2"),
    Coordinate(11, "slider3_rotation", REVOLUTE, DEPENDENT, "slider 3 rotation, theta3 - pi/2"),
    Coordinate(12, "rail1_translation", PRISMATIC, ACTUATED, "exo rail 1 translation (l1)"),
    Coordinate(13, "rail2_translation", PRISMATIC, ACTUATED, "exo rail 2 translation (l2)"),
    Coordinate(14, "rail3_translation", PRISMATIC, ACTUATED, "exo rail 3 translation (l3)"),
    Coordinate(15, "bearing1_roll", REVOLUTE, DEPENDENT, "exo spherical bearing 1 roll"),
    Coordinate(16, "bearing1_yaw", REVOLUTE, DEPENDENT, "exo spherical bearing 1 yaw"),
    Coordinate(17, "bearing1_pitch", REVOLUTE, DEPENDENT, "exo spherical bearing 1 pitch"),
    Coordinate(18, "handle_position", PRISMATIC, PASSIVE, "exo handle position"),
)
COORDINATE_NAMES: tuple[str, ...] = tuple(c.name for c in COORDINATES)
COORDINATE_INDEX: dict[str, int] = {c.name: c.q - 1 for c in COORDINATES}


@dataclass(frozen=True)
class Frame:
    """One coordinate frame of Table 7 and the link/body that carries it in every file."""

    id: str  # Table 7 label: "0" ... "14", "4'"
    link: str
    description: str


FRAMES: tuple[Frame, ...] = (
    Frame("0", "world", "world frame aligned with the human torso"),
    Frame("1", "base", "base of the robot support linear bearing"),
    Frame("2", "base_block", "exo base block"),
    Frame("3", "upper_arm", "exo upper arm"),
    Frame("4", "forearm", "exo forearm"),
    Frame("4'", "counterweight", "counterweight"),
    Frame("5", "wrist_base", "exo wrist base"),
    Frame("6", "slider1", "exo wrist slider 1"),
    Frame("7", "slider2", "exo wrist slider 2"),
    Frame("8", "slider3", "exo wrist slider 3"),
    Frame("9", "rail1", "exo wrist rail 1"),
    Frame("10", "rail2", "exo wrist rail 2"),
    Frame("11", "rail3", "exo wrist rail 3"),
    Frame("12", "bearing_housing1", "exo spherical bearing housing 1"),
    Frame("13", "wrist_ring", "exo wrist ring"),
    Frame("14", "handle", "exo handle"),
)
FRAME_LINK: dict[str, str] = {f.id: f.link for f in FRAMES}
LINK_FRAME: dict[str, str] = {f.link: f.id for f in FRAMES}

#: (child frame, parent frame) of every relative transform the paper prints.
FRAME_PARENT: dict[str, str] = {
    "1": "0", "2": "1", "3": "2", "4": "3", "4'": "4", "5": "4",
    "6": "5", "7": "5", "8": "5", "9": "6", "10": "7", "11": "8",
    "12": "9", "13": "12", "14": "13",
}  # fmt: skip


def as_q(q) -> np.ndarray:
    """Coordinates as a float array of shape (N, 18)."""
    arr = np.asarray(q, dtype=float)
    arr = arr.reshape(1, 18) if arr.ndim == 1 else arr
    if arr.ndim != 2 or arr.shape[1] != 18:
        raise ValueError(f"q must have shape (18,) or (N, 18), got {np.shape(q)}")
    return arr


def _slider_transform(kin: KinematicParams, alpha5_i: float, qi: np.ndarray) -> np.ndarray:
    """5_6T, 5_7T, 5_8T exactly as printed (Section 2.3), vectorized."""
    c, s = np.cos(qi), np.sin(qi)
    ca, sa = np.cos(alpha5_i), np.sin(alpha5_i)
    t = np.zeros(qi.shape + (4, 4))
    t[:, 0, 0], t[:, 0, 1] = c, -s
    t[:, 1, 0], t[:, 1, 1], t[:, 1, 2] = ca * s, ca * c, -sa
    t[:, 2, 0], t[:, 2, 1], t[:, 2, 2] = sa * s, sa * c, ca
    t[:, 1, 3] = kin.R * ca - kin.a5 * sa
    t[:, 2, 3] = kin.R * sa + kin.a5 * ca
    t[:, 3, 3] = 1.0
    return t


def ring_mount_rotation(kin: KinematicParams) -> np.ndarray:
    """``12_13R`` (3, 3), the fixed rotation of the ring's mount (Section 2.3), as printed:
    ``R_Z(alpha12) R_X(-alpha13)`` multiplied out."""
    c12, s12 = np.cos(kin.alpha12), np.sin(kin.alpha12)
    c13, s13 = np.cos(kin.alpha13), np.sin(kin.alpha13)
    return np.array([[c12, -s12 * c13, -s12 * s13],
                     [s12, c12 * c13, c12 * s13],
                     [0.0, -s13, c13]])  # fmt: skip


def paper_transforms(q, kin: KinematicParams) -> dict[str, np.ndarray]:
    """Every relative transform ``parent_child T`` of Sections 2.1/2.3, keyed by child frame.

    ``0_1T`` is the consistent form chosen in docs/kinematics.md (errata 12):
    ``Trans(q2, -a0, q3) R_Y(q1)``; ``6_9T``-``8_11T`` are pure translations (errata 9);
    ``2_3T`` uses ``a1`` for ``d1`` (errata 14).
    """
    q = as_q(q)
    n = q.shape[0]
    col = {k: q[:, k - 1] for k in range(1, 19)}
    zero = np.zeros(n)
    a5p, a5pp = kin.alpha5_i[1], kin.alpha5_i[2]
    t12_13 = homogeneous(ring_mount_rotation(kin), np.array([kin.a7, -kin.a8, 0.0]))
    return {
        "1": homogeneous(rot_y(col[1]), np.stack([col[2], zero - kin.a0, col[3]], axis=-1)),
        "2": translation(zero, col[4], zero),
        "3": homogeneous(rot_x(col[5]), np.array([kin.a1, 0.0, 0.0])),
        "4": homogeneous(rot_z(col[6]), np.array([kin.a2, -kin.a3, 0.0])),
        "4'": translation(-kin.a41 - col[7], zero, zero + kin.a42),
        "5": homogeneous(rot_x(col[8]), np.array([kin.a4, 0.0, 0.0])),
        "6": _slider_transform(kin, kin.alpha5, col[9]),
        "7": _slider_transform(kin, a5p, col[10]),
        "8": _slider_transform(kin, a5pp, col[11]),
        "9": translation(col[12], zero, zero - kin.a6),
        "10": translation(col[13], zero, zero - kin.a6),
        "11": translation(col[14], zero, zero - kin.a6),
        "12": homogeneous(rot_x(col[15]) @ rot_y(col[16]) @ rot_z(col[17])),
        "13": np.broadcast_to(t12_13, (n, 4, 4)).copy(),
        "14": translation(kin.a10 + col[18], zero - kin.a9, zero),
    }


def frame_poses(q, kin: KinematicParams) -> dict[str, np.ndarray]:
    """World pose ``0_iT`` (N, 4, 4) of every Table 7 frame, from :func:`paper_transforms`."""
    rel = paper_transforms(q, kin)
    n = next(iter(rel.values())).shape[0]
    poses = {"0": np.broadcast_to(np.eye(4), (n, 4, 4)).copy()}
    for child, parent in FRAME_PARENT.items():  # parents precede children in this dict
        poses[child] = poses[parent] @ rel[child]
    return poses


# --------------------------------------------------------------------------------------
# The same chain as joints: what URDF, xacro and OpenSim are written from.


@dataclass(frozen=True, eq=False)
class JointSpec:
    """One joint: ``parent_child T(q) = origin @ motion(axis, q)``.

    ``origin`` is the fixed 4x4 transform from the parent link frame to the joint frame; the
    motion is a rotation about (revolute) or a translation along (prismatic) ``axis``,
    expressed in the joint frame, by the coordinate ``coordinate``.
    """

    name: str
    parent: str
    child: str
    kind: str
    origin: np.ndarray
    axis: np.ndarray
    coordinate: str | None  # None for fixed joints


#: Links that carry no Table 7 frame: the cart's and the spherical bearing's intermediate
#: links (URDF joints have one coordinate each), massless.
HELPER_LINKS = ("cart_x_link", "cart_z_link", "bearing1_roll_link", "bearing1_yaw_link")


def joint_chain(kin: KinematicParams) -> list[JointSpec]:
    """The joint decomposition of the paper's transforms (right arm), parents first."""
    ex, ey, ez = np.eye(3)
    eye = np.eye(4)

    def j(name, parent, child, kind, origin, axis=(0.0, 0.0, 0.0)):
        coordinate = name if kind != FIXED else None
        return JointSpec(name, parent, child, kind, origin, np.asarray(axis, float), coordinate)

    joints = [
        # 0_1T = Trans(q2, -a0, q3) R_Y(q1): x slide, z slide, then rotation about y.
        j("cart_x", "world", "cart_x_link", PRISMATIC, translation(0.0, -kin.a0, 0.0), ex),
        j("cart_z", "cart_x_link", "cart_z_link", PRISMATIC, eye, ez),
        j("cart_rotation", "cart_z_link", "base", REVOLUTE, eye, ey),
        j("slide_height", "base", "base_block", PRISMATIC, eye, ey),
        j("shoulder_abduction", "base_block", "upper_arm", REVOLUTE,
          translation(kin.a1, 0.0, 0.0), ex),
        j("elbow_flexion", "upper_arm", "forearm", REVOLUTE,
          translation(kin.a2, -kin.a3, 0.0), ez),
        # 4_4'T: the counterweight moves along -x4 as q7 grows.
        j("counterweight", "forearm", "counterweight", PRISMATIC,
          translation(-kin.a41, 0.0, kin.a42), -ex),
        j("forearm_pronation", "forearm", "wrist_base", REVOLUTE,
          translation(kin.a4, 0.0, 0.0), ex),
    ]  # fmt: skip
    for i, alpha in enumerate(kin.alpha5_i, start=1):
        # 5_6T = R_X(alpha5_i) Trans(0, R, a5) R_Z(q): the slider rotates about its own z.
        origin = homogeneous(rot_x(alpha)) @ translation(0.0, kin.R, kin.a5)
        joints.append(j(f"slider{i}_rotation", "wrist_base", f"slider{i}", REVOLUTE, origin, ez))
    for i in (1, 2, 3):
        joints.append(
            j(f"rail{i}_translation", f"slider{i}", f"rail{i}", PRISMATIC,
              translation(0.0, 0.0, -kin.a6), ex)
        )  # fmt: skip
    t12_13 = paper_transforms(np.zeros(18), kin)["13"][0]
    joints += [
        # 9_12T = R_X(q15) R_Y(q16) R_Z(q17), successive (body-fixed) rotations.
        j("bearing1_roll", "rail1", "bearing1_roll_link", REVOLUTE, eye, ex),
        j("bearing1_yaw", "bearing1_roll_link", "bearing1_yaw_link", REVOLUTE, eye, ey),
        j("bearing1_pitch", "bearing1_yaw_link", "bearing_housing1", REVOLUTE, eye, ez),
        j("wrist_ring_mount", "bearing_housing1", "wrist_ring", FIXED, t12_13),
        j("handle_position", "wrist_ring", "handle", PRISMATIC,
          translation(kin.a10, -kin.a9, 0.0), ex),
    ]  # fmt: skip
    return joints


def joint_motion(kind: str, axis: np.ndarray, value: np.ndarray) -> np.ndarray:
    """The moving part of a joint, (N, 4, 4), for coordinate values (N,)."""
    value = np.asarray(value, dtype=float)
    if kind == REVOLUTE:
        return homogeneous(rot_axis(axis, value))
    if kind == PRISMATIC:
        return homogeneous(None, value[:, None] * axis)
    return np.broadcast_to(np.eye(4), value.shape + (4, 4)).copy()


def chain_poses(q, joints: list[JointSpec], root: str = "world") -> dict[str, np.ndarray]:
    """World pose (N, 4, 4) of every link of a joint tree at coordinates ``q`` (N, 18)."""
    q = as_q(q)
    n = q.shape[0]
    poses = {root: np.broadcast_to(np.eye(4), (n, 4, 4)).copy()}
    for jt in joints:  # parents first
        value = q[:, COORDINATE_INDEX[jt.coordinate]] if jt.coordinate else np.zeros(n)
        poses[jt.child] = poses[jt.parent] @ jt.origin @ joint_motion(jt.kind, jt.axis, value)
    return poses


def ring_attachment_points(kin: KinematicParams) -> np.ndarray:
    """``13b_i`` (3, 3): bearing centres B_i on the wrist ring, in frame 13 (errata 3)."""
    a = np.asarray(kin.alpha13_i)
    return np.stack([np.zeros(3), kin.r * np.cos(a), kin.r * np.sin(a)], axis=-1)
