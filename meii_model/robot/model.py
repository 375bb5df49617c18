"""The format-neutral robot model: what every writer translates, and nothing more.

:func:`build_model` assembles it from the parameters (``params``), the kinematics
(``kinematics.serial.joint_chain``, the RPS solver for the neutral pose), the subject's
settings and the arm. Writers only translate it; no writer computes geometry of its own.

- Bodies: one per Table 7 frame (its pose *is* that frame, so the paper's mass properties apply
  in its axes; the inertia converted to the COM, docs/errata.md item 18), plus massless
  helper links where one paper transform carries several coordinates (the cart; the
  spherical bearing q15-q17). Frame 12 is massless (errata 16).
- Joints: one per coordinate of Table 6 (plus the fixed ring mount ``12_13T``).
- Coordinates: type, range, default, role, effort/velocity limits, damping and friction.
- Loop closures: the bearing centres of rails 2 and 3 that must coincide with the ring's.
- The left arm is :func:`mirror_model` of the right one (docs/conventions.md).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from meii_model import __version__
from meii_model.kinematics.rps import solve_rps
from meii_model.kinematics.serial import (
    ACTUATED,
    COORDINATES,
    DEPENDENT,
    FIXED,
    FRAMES,
    HELPER_LINKS,
    PASSIVE,
    PRISMATIC,
    REVOLUTE,
    JointSpec,
    chain_poses,
    joint_chain,
    ring_attachment_points,
    unit_of,
)
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.params import ACTUATED as ACTUATED_LIMITS
from meii_model.params import (
    DEFAULT,
    FRICTION_SMOOTHING_VELOCITY,
    TABLE2,
    MassProperties,
    Params,
)
from meii_model.robot.subject import FIELD_RANGES, SubjectSettings, neutral_xc

ARMS = ("right", "left")


def check_arm(arm: object, where: str = "--arm") -> str:
    """``arm`` if it is one of :data:`ARMS`; otherwise InputError naming ``where`` (the option
    or key it came from), the value and the allowed ones."""
    if arm not in ARMS:
        from meii_model.errors import InputError

        raise InputError(f"{where} {arm!r}: allowed values are {', '.join(ARMS)}")
    return arm

#: World-frame normal of the sagittal plane through which the left arm mirrors the right:
#: frame 0 has x forward, y up, z lateral (OpenSim's convention), docs/conventions.md.
MIRROR_PLANE_NORMAL = (0.0, 0.0, 1.0)
MIRROR = np.diag([1.0, 1.0, -1.0])  # the reflection M = I - 2 n n^T
#: M as a homogeneous 4x4 transform (for points and frames of the left arm).
MIRROR_TRANSFORM = np.diag([1.0, 1.0, -1.0, 1.0])

#: Ranges of the dependent coordinates (rad), this project's choice: they hold every
#: working-mode assembly of the wrist with |alpha|, |beta| <= 45 deg and xc in (0, 0.13) m
#: with a margin (measured: q9-q11 -114..-23 deg, q15 -44..41, q16 -38..38, q17 -31..118;
#: tests/robot/test_model.py checks it). They are not hard stops of the robot.
DEPENDENT_RANGES = {
    "slider1_rotation": (math.radians(-125.0), math.radians(-10.0)),
    "slider2_rotation": (math.radians(-125.0), math.radians(-10.0)),
    "slider3_rotation": (math.radians(-125.0), math.radians(-10.0)),
    "bearing1_roll": (math.radians(-60.0), math.radians(60.0)),
    "bearing1_yaw": (math.radians(-60.0), math.radians(60.0)),
    "bearing1_pitch": (math.radians(-50.0), math.radians(135.0)),
}


#: Bodies whose collision geometry overlaps by design, because a convex collision hull fills
#: what the part leaves open: each rail runs through its slider's slot in the forearm ring
#: (frame 5), whose hull is a solid disc, and near xc = 0 the wrist ring and bearing housing
#: 1 sit inside that ring's opening; the forearm's hull (its two bars from the elbow to the
#: ring) encloses the space the rails' rear ends and, near xc = 0, the wrist ring move
#: through. The SRDF disables these pairs (reason "Default", as MoveIt's setup assistant
#: names pairs in contact at every pose) and the MJCF excludes them; tests/writers/test_srdf.py
#: and tests/writers/test_mjcf.py find no other pair in contact at neutral and sampled poses.
DESIGNED_CONTACTS: tuple[tuple[str, str], ...] = (
    ("wrist_base", "rail1"), ("wrist_base", "rail2"), ("wrist_base", "rail3"),
    ("forearm", "rail1"), ("forearm", "rail2"), ("forearm", "rail3"),
    ("wrist_base", "wrist_ring"), ("wrist_base", "bearing_housing1"),
    ("forearm", "wrist_ring"),
)


#: The stand-in inertial of a massless link in the files whose simulators need one (URDF,
#: MJCF), this project's choice: sdformat (Gazebo) drops a link without mass on a movable
#: joint, with everything below it; pybullet gives it 1 kg; MuJoCo refuses a moving body
#: without mass. A point-like 1e-9 kg with 1e-12 kg m^2 about each axis (a sphere of radius
#: 5 cm) is positive definite, meets the triangle inequality, and adds at most 11e-9 kg to
#: the robot's 13 kg (docs/urdf.md). The model itself stays massless there (errata 16).
STAND_IN_MASS = 1e-9
STAND_IN_INERTIA = 1e-12


@dataclass(frozen=True, eq=False)
class Inertial:
    """Mass (kg), centre of mass (m) and inertia about the COM (kg m^2), in the body frame."""

    mass: float
    com: np.ndarray  # (3,)
    inertia: np.ndarray  # (3, 3), symmetric

    @classmethod
    def from_params(cls, props: MassProperties) -> Inertial:
        """Section 4's mass and COM, and the printed inertia converted to the COM
        (``MassProperties.com_inertia``, docs/errata.md item 18)."""
        return cls(props.mass, np.array(props.com, float), props.com_inertia)

    @classmethod
    def stand_in(cls) -> Inertial:
        """:data:`STAND_IN_MASS` at the body's origin, :data:`STAND_IN_INERTIA` on each axis."""
        return cls(STAND_IN_MASS, np.zeros(3), STAND_IN_INERTIA * np.eye(3))


@dataclass(frozen=True, eq=False)
class Body:
    """A rigid body / URDF link. ``frame`` is its Table 7 label, None for a helper link."""

    name: str
    frame: str | None
    description: str
    inertial: Inertial | None  # None: massless
    mesh: str | None  # visual mesh file name (in the build's meshes/ folder)
    collision_mesh: str | None


@dataclass(frozen=True)
class CoordinateSpec:
    """One coordinate of Table 6 with everything the formats need (SI units)."""

    name: str
    q: int
    kind: str  # REVOLUTE or PRISMATIC
    role: str  # PASSIVE, ACTUATED or DEPENDENT
    lower: float
    upper: float
    default: float
    effort: float  # N m or N; 0 where not actuated
    velocity: float  # rad/s or m/s; 0 where not actuated
    damping: float  # viscous, N m s/rad (Table 2); 0 where the paper gives none
    friction: float  # static, N m (Table 2)
    description: str

    @property
    def unit(self) -> str:
        """SI unit of the value: "rad" (revolute) or "m" (prismatic)."""
        return unit_of(self.kind)

    @property
    def locked(self) -> bool:
        """Passive coordinates are locked at the subject's setting in simulation."""
        return self.role == PASSIVE


def saturate(x):
    """``min(1, max(-1, x))``: the smoothing of Table 2's static friction (any array shape)."""
    return np.clip(np.asarray(x, dtype=float), -1.0, 1.0)


@dataclass(frozen=True)
class FrictionSpec:
    """Friction about one anatomical direction of Table 2 (the paper's identified values).

    ``torque(v) = -(viscous v + static sat(v / smoothing_velocity))`` with ``sat(x) =
    min(1, max(-1, x))``, a generalized force on ``variable``: a coordinate of the serial chain
    (the elbow q6, the forearm q8) or one of the RPS wrist variables of Eq. 4 (``alpha`` for
    wrist flexion, ``beta`` for deviation), whose force reaches the rails through the velocity
    map rho*. The static term is Table 2's Coulomb friction smoothed over ``|v| <= v0``
    (``params.FRICTION_SMOOTHING_VELOCITY``).
    """

    direction: str  # Table 2's row: elbow, forearm, wrist_flexion, wrist_deviation
    variable: str  # coordinate name, or "alpha" / "beta"
    viscous: float  # N m s/rad
    static: float  # N m
    smoothing_velocity: float = FRICTION_SMOOTHING_VELOCITY  # v0, rad/s

    def torque(self, velocity):
        """The friction force (N m) at ``velocity`` (rad/s), any array shape."""
        v = np.asarray(velocity, dtype=float)
        return -(self.viscous * v + self.static * saturate(v / self.smoothing_velocity))


#: Table 2's rows and the variable each acts on.
FRICTION_VARIABLES = {
    "elbow": "elbow_flexion",
    "forearm": "forearm_pronation",
    "wrist_flexion": "alpha",
    "wrist_deviation": "beta",
}


def friction_specs() -> tuple[FrictionSpec, ...]:
    """Table 2's friction, one :class:`FrictionSpec` per row."""
    return tuple(
        FrictionSpec(row, variable, TABLE2[row].viscous, TABLE2[row].static_friction)
        for row, variable in FRICTION_VARIABLES.items()
    )


@dataclass(frozen=True, eq=False)
class LoopClosure:
    """Point ``point_1`` of ``body_1`` must coincide with ``point_2`` of ``body_2``.

    URDF carries it as two massless frame links, ``frame_1`` on the rail tip and ``frame_2``
    on the ring; OpenSim as a PointConstraint.
    """

    name: str
    body_1: str
    point_1: np.ndarray
    frame_1: str
    body_2: str
    point_2: np.ndarray
    frame_2: str


@dataclass(frozen=True, eq=False)
class RobotModel:
    """The whole robot for one arm and one subject."""

    name: str
    arm: str
    bodies: tuple[Body, ...]
    joints: tuple[JointSpec, ...]
    coordinates: tuple[CoordinateSpec, ...]
    closures: tuple[LoopClosure, ...]
    subject: SubjectSettings
    #: xc (m) of the subject's neutral pose: the subject's own, or where the default rails put
    #: the ring (``subject.neutral_xc``), solved once here for every writer and command.
    neutral_xc: float
    params: Params = field(default=DEFAULT)
    version: str = __version__
    mirror_plane_normal: tuple[float, float, float] = MIRROR_PLANE_NORMAL
    designed_contacts: tuple[tuple[str, str], ...] = DESIGNED_CONTACTS
    friction: tuple[FrictionSpec, ...] = field(default_factory=friction_specs)

    @property
    def robot_name(self) -> str:
        """The robot's name inside the files: ``meii_exo_right`` or ``meii_exo_left``."""
        return f"{self.name}_{self.arm}"

    @property
    def frame_bodies(self) -> dict[str, str]:
        """Table 7 frame label -> body name (helper links excluded)."""
        return {b.frame: b.name for b in self.bodies if b.frame is not None}

    @property
    def total_mass(self) -> float:
        """The robot's mass (kg): the sum of Section 4's masses (stand-ins excluded)."""
        return float(sum(b.inertial.mass for b in self.bodies if b.inertial is not None))

    @property
    def root(self) -> str:
        """The root body (frame 0, ``world``)."""
        return self.joints[0].parent

    def massless_links(self) -> tuple[str, ...]:
        """The bodies without mass below the root: those that get :meth:`Inertial.stand_in`
        where a simulator needs every moving link to have mass."""
        return tuple(b.name for b in self.bodies if b.inertial is None and b.name != self.root)

    def body(self, name: str) -> Body:
        return next(b for b in self.bodies if b.name == name)

    def joint(self, name: str) -> JointSpec:
        return next(j for j in self.joints if j.name == name)

    def coordinate(self, name: str) -> CoordinateSpec:
        return next(c for c in self.coordinates if c.name == name)

    @property
    def default_q(self) -> np.ndarray:
        """(18,) default values of q1..q18: subject settings and the neutral pose."""
        return np.array([c.default for c in self.coordinates])

    @functools.cached_property
    def depth_first_coordinates(self) -> tuple[str, ...]:
        """The joints with a coordinate, depth first from the root as a nested tree (MJCF)
        writes them: coordinate k of this tuple is MuJoCo's qpos and dof address k."""
        children: dict[str, list[JointSpec]] = {}
        for joint in self.joints:
            children.setdefault(joint.parent, []).append(joint)
        order: list[str] = []

        def visit(link: str) -> None:
            for joint in children.get(link, ()):
                if joint.coordinate is not None:
                    order.append(joint.coordinate)
                visit(joint.child)

        visit(self.root)
        return tuple(order)

    def link_poses(self, q) -> dict[str, np.ndarray]:
        """World pose (N, 4, 4) of every body at coordinates q (N, 18), from the joints."""
        return chain_poses(q, list(self.joints))


def _coordinate_specs(subject: SubjectSettings, dependent_defaults: dict[str, float]):
    specs = []
    damping = {"elbow_flexion": TABLE2["elbow"], "forearm_pronation": TABLE2["forearm"]}
    for coord in COORDINATES:
        effort = velocity = 0.0
        if coord.role == PASSIVE:
            lower, upper = FIELD_RANGES[coord.name]
            default = getattr(subject, coord.name)
        elif coord.role == ACTUATED:
            lim = ACTUATED_LIMITS[coord.name]
            lower, upper, effort, velocity = lim.lower, lim.upper, lim.effort, lim.velocity
            default = dependent_defaults[coord.name]
        else:
            lower, upper = DEPENDENT_RANGES[coord.name]
            default = dependent_defaults[coord.name]
        dyn = damping.get(coord.name)
        if not lower <= default <= upper:  # no format can hold it (OpenSim refuses to load it)
            from meii_model.errors import InputError

            raise InputError(
                f"{coord.name} = {default!r}: default outside its range {lower!r} .. {upper!r}"
            )
        specs.append(
            CoordinateSpec(
                name=coord.name, q=coord.q, kind=coord.kind, role=coord.role,
                lower=lower, upper=upper, default=float(default),
                effort=effort, velocity=velocity,
                damping=dyn.viscous if dyn else 0.0,
                friction=dyn.static_friction if dyn else 0.0,
                description=coord.description,
            )
        )  # fmt: skip
    return tuple(specs)


def neutral_coordinates(
    subject: SubjectSettings, params: Params = DEFAULT, xc: float | None = None
) -> dict[str, float]:
    """q6, q8 and q9-q17 of the subject's neutral pose (wrist solved by the RPS solver);
    ``xc`` is the pose's, when the caller has solved it already."""
    xc = neutral_xc(subject, params) if xc is None else xc
    pose = [subject.wrist_flexion, subject.wrist_deviation, xc]
    qp = solve_rps(pose, params=params).q
    q9_17 = serial_from_rps(qp, params)[0]
    names = [c.name for c in COORDINATES[8:17]]
    out = dict(zip(names, map(float, q9_17), strict=True))
    out["elbow_flexion"] = subject.elbow_flexion
    out["forearm_pronation"] = subject.forearm_pronation
    return out


def _bodies(params: Params) -> tuple[Body, ...]:
    bodies = [Body("world", "0", FRAMES[0].description, None, None, None)]
    for frame in FRAMES[1:]:
        props = params.mass.get(frame.id)
        inertial = Inertial.from_params(props) if props else None
        mesh = f"{frame.link}.stl"
        collision = f"{frame.link}_collision.stl"
        bodies.append(Body(frame.link, frame.id, frame.description, inertial, mesh, collision))
    for link in HELPER_LINKS:
        bodies.append(Body(link, None, "massless helper link", None, None, None))
    return tuple(bodies)


def _closures(params: Params) -> tuple[LoopClosure, ...]:
    """Bearings B_2, B_3: the rail tip (frame 10/11 origin) and its point on the ring.

    The ring point is placed from bearing 1 along the triangle of Eq. 1,
    ``B_1 + 13b_i - 13b_1`` in frame 13, with ``B_1`` where the serial chain puts frame 12
    (through ``12_13T``). The printed a7, a8 (9 digits) put frame 13 4.5e-10 m from where
    ``13b_1`` would; placing the points from B_1 keeps that residue in the ring's centre only,
    so the closed loops are exactly the RPS mechanism's (docs/kinematics.md, Precision).
    """
    ring_points = ring_attachment_points(params.kin)
    mount = next(j for j in joint_chain(params.kin) if j.name == "wrist_ring_mount").origin
    # Origin of frame 12 in frame 13, -R^T p, summed elementwise: a LAPACK inverse rounds this
    # 1e-10 residue differently across BLAS builds, and the files must not depend on that.
    bearing1 = -(mount[:3, :3] * mount[:3, 3][:, None]).sum(axis=0)
    return tuple(
        LoopClosure(
            name=f"rail{i}_ring_closure",
            body_1=f"rail{i}", point_1=np.zeros(3), frame_1=f"rail{i}_tip",
            body_2="wrist_ring", point_2=bearing1 + ring_points[i - 1] - ring_points[0],
            frame_2=f"wrist_ring_b{i}",
        )
        for i in (2, 3)
    )  # fmt: skip


def build_model(
    arm: str = "right", subject: SubjectSettings | None = None, params: Params = DEFAULT
) -> RobotModel:
    """The robot model for ``arm`` ("right" or "left") and a subject's settings."""
    check_arm(arm)
    subject = subject or SubjectSettings()
    xc = neutral_xc(subject, params)
    right = RobotModel(
        name="meii_exo",
        arm="right",
        bodies=_bodies(params),
        joints=tuple(joint_chain(params.kin)),
        coordinates=_coordinate_specs(subject, neutral_coordinates(subject, params, xc)),
        closures=_closures(params),
        subject=subject,
        neutral_xc=xc,
        params=params,
    )
    return right if arm == "right" else mirror_model(right)


# --------------------------------------------------------------------------------------
# The left arm.


def mirror_transform(t: np.ndarray) -> np.ndarray:
    """M T M for 4x4 transforms (..., 4, 4): the mirror image, still a proper rigid
    transform."""
    return MIRROR_TRANSFORM @ t @ MIRROR_TRANSFORM


def mirror_inertia(inertia: np.ndarray) -> np.ndarray:
    """M I M: an inertia tensor of the mirror image (the products Ixz, Iyz change sign)."""
    return MIRROR @ inertia @ MIRROR


def mirror_axis(kind: str, axis: np.ndarray) -> np.ndarray:
    """Joint axes reflect as what they are: a rotation axis is a pseudovector (-M a, so that
    the same angle gives the mirrored motion), a translation direction a vector (M a)."""
    if kind == REVOLUTE:
        return -MIRROR @ axis
    if kind == PRISMATIC:
        return MIRROR @ axis
    return axis.copy()


def _mirror_inertial(inertial: Inertial | None) -> Inertial | None:
    if inertial is None:
        return None
    return Inertial(inertial.mass, MIRROR @ inertial.com, mirror_inertia(inertial.inertia))


def arm_pair(model: RobotModel) -> tuple[RobotModel, RobotModel]:
    """(right, left) of a model: the other arm is its :func:`mirror_model`."""
    other = mirror_model(model)
    return (model, other) if model.arm == "right" else (other, model)


def mirror_model(model: RobotModel) -> RobotModel:
    """The other arm: every frame pose becomes M T M for the same coordinate values.

    M is an involution, so this maps the right arm onto the left and the left back onto the
    right (``mirror_model(mirror_model(m))`` has the numbers of ``m``)."""
    joints = tuple(
        replace(j, origin=mirror_transform(j.origin), axis=mirror_axis(j.kind, j.axis))
        for j in model.joints
    )
    bodies = tuple(replace(b, inertial=_mirror_inertial(b.inertial)) for b in model.bodies)
    closures = tuple(
        replace(c, point_1=MIRROR @ c.point_1, point_2=MIRROR @ c.point_2)
        for c in model.closures
    )
    other = "left" if model.arm == "right" else "right"
    return replace(model, arm=other, joints=joints, bodies=bodies, closures=closures)


__all__ = [
    "ACTUATED", "ARMS", "DEPENDENT", "FIXED", "MIRROR", "MIRROR_PLANE_NORMAL", "MIRROR_TRANSFORM",
    "PASSIVE", "STAND_IN_INERTIA", "STAND_IN_MASS", "Body", "CoordinateSpec", "FrictionSpec",
    "Inertial", "LoopClosure", "RobotModel",
    "arm_pair", "build_model", "check_arm", "friction_specs", "mirror_axis", "mirror_inertia",
    "mirror_model", "mirror_transform", "neutral_coordinates", "saturate",
]  # fmt: skip
