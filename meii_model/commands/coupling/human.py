"""Reading a human OpenSim model: find its arm, and measure it at the reference pose.

The arm is found in the model's joint graph (:mod:`.recognise`: by the coordinates' names, by
the graph's order and by the axes), or by the ``[coordinates]`` table of a coupling file. The
bodies follow from the joints: the elbow's parent is the upper arm (any body, ground
included), its child the forearm bone the exo's forearm cuff holds (the ulna, which does not
turn with pronation), the pro/sup joint's child the radius, the wrist's child the hand.

The reference pose is the model's default pose with the elbow at ``elbow_deg`` of flexion
(the exo's neutral, Table 4's 0, is 90 deg). There every arm axis is measured as a screw
(:func:`~meii_model.commands.coupling.geometry.screw_axis`) from OpenSim's own body poses, so any
joint type works; :meth:`HumanArm.body_poses` moves the arm by the product of exponentials of
those screws, exact for revolute joints (tests compare it with OpenSim).

When the elbow hangs from ground (a forearm-and-hand model) or from a body whose origin is no
shoulder (closer to the elbow than :data:`SHOULDER_DISTANCE`), the shoulder - frame 0's origin,
the upper-arm cuff's segment - is placed above the elbow centre, against gravity, at the
upper arm's length for this forearm (de Leva's ratio, :data:`UPPER_TO_FOREARM`).
"""

from __future__ import annotations

import contextlib
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.commands.coupling.geometry import Axis, rotation_about, screw_axis
from meii_model.commands.coupling.options import ROLES, CouplingOptions
from meii_model.commands.coupling.recognise import (
    GraphCoordinate,
    JointGraph,
    axis_side,
    find_arm,
)
from meii_model.errors import InputError, cut, shown

#: The name families the report names (family -> side -> role -> coordinate name); any other
#: set of names the recogniser accepts is reported by how it was found.
FAMILIES: dict[str, dict[str, dict[str, str]]] = {
    "Rajagopal/Hamner/Pose2Sim": {
        side: {"elbow": f"elbow_flex_{s}", "pro_sup": f"pro_sup_{s}",
               "wrist_flexion": f"wrist_flex_{s}", "wrist_deviation": f"wrist_dev_{s}"}
        for side, s in (("right", "r"), ("left", "l"))
    },
    "MoBL-ARMS/Gonzalez": {  # a right arm
        "right": {"elbow": "elbow_flexion", "pro_sup": "pro_sup",
                  "wrist_flexion": "flexion", "wrist_deviation": "deviation"},
    },
}  # fmt: skip
#: The reference pose of a family's shoulder (deg): the upper arm hanging beside the trunk
#: (Pose2Sim's files default to a T-pose, which the exo's shoulder cannot hold).
FAMILY_REFERENCE: dict[str, dict[str, dict[str, float]]] = {
    "Rajagopal/Hamner/Pose2Sim": {
        side: {f"arm_flex_{s}": 0.0, f"arm_add_{s}": 0.0, f"arm_rot_{s}": 0.0}
        for side, s in (("right", "r"), ("left", "l"))
    },
}
#: Finite-difference step (rad) for the screw axes.
STEP = 1e-5
#: Where the grip sits when the hand body has no centre of mass to go by (m from the wrist).
GRIP_FALLBACK = 0.07
#: An arm's segments (bodies) and the roles whose motion moves each, base to tip.
SEGMENTS = ("upper_arm", "forearm", "radius", "hand")
#: An upper-arm body whose origin is closer than this to the elbow centre has no shoulder
#: there (m); nor has ground.
SHOULDER_DISTANCE = 0.1
#: Upper arm over forearm length, de Leva (1996) Table 4, males: 281.7 / 268.9 mm.
UPPER_TO_FOREARM = 0.2817 / 0.2689


@dataclass(frozen=True)
class CoordinateInfo:
    name: str
    default: float  # the file's default value (rad)
    reference: float  # its value at the reference pose (rad)
    lower: float
    upper: float
    locked: bool  # in the file
    clamped: bool  # in the file


@dataclass(eq=False)
class HumanArm:
    """One arm of a human model at its reference pose (ground frame, SI)."""

    path: Path
    model_name: str
    side: str
    family: str
    coordinates: dict[str, CoordinateInfo]  # role -> info
    bodies: dict[str, str]  # segment -> body name (upper_arm, forearm, radius, hand)
    axes: dict[str, Axis]  # role -> axis in ground at the reference pose
    chain: tuple[str, ...]  # roles, base to tip
    reference_poses: dict[str, np.ndarray]  # segment -> 4x4 in ground
    shoulder: np.ndarray  # the upper arm body's origin in ground
    elbow_centre: np.ndarray
    wrist_centre: np.ndarray
    grip_point: np.ndarray  # in ground
    grip_body: str
    distal_mass: float  # kg of everything the elbow carries
    distal_com: np.ndarray  # their centre of mass, ground
    xml: etree._ElementTree  # the model as OpenSim 4.6 prints it, arm at the reference pose
    locked_elsewhere: tuple[str, ...]  # coordinates locked in the coupled model
    total_mass: float
    ground: str = "ground"  # the model's ground body
    shoulder_estimated: bool = False  # no shoulder in the model: placed above the elbow
    engine: str = "opensim"
    #: The ground frame of the measurements in the model's world (4x4): identity for OpenSim,
    #: whose ground has frame 0's axes; for MuJoCo frame 0's axes in its world.
    world_from_ground: np.ndarray = field(default_factory=lambda: np.eye(4))
    source: object = None  # the engine's reader's own data (MJCF: human_mjcf.MjcfHuman)

    @property
    def upper_arm_length(self) -> float:
        return float(np.linalg.norm(self.elbow_centre - self.shoulder))

    @property
    def forearm_length(self) -> float:
        return float(np.linalg.norm(self.wrist_centre - self.elbow_centre))

    @property
    def distal(self) -> np.ndarray:
        """Unit vector from the elbow centre to the wrist centre."""
        v = self.wrist_centre - self.elbow_centre
        return v / np.linalg.norm(v)

    def body_poses(self, deltas: dict[str, float]) -> dict[str, np.ndarray]:
        """Pose of each segment when the arm's coordinates move by ``deltas`` (rad, role ->
        change from the reference): the product of exponentials of the reference screws."""
        motion = np.eye(4)
        moved = {"upper_arm": self.reference_poses["upper_arm"]}
        moving = {"forearm": "elbow", "radius": "pro_sup", "hand": None}
        for role in self.chain:
            motion = motion @ rotation_about(self.axes[role], deltas.get(role, 0.0))
            for segment, last in moving.items():
                if last == role:
                    moved[segment] = motion @ self.reference_poses[segment]
        moved["hand"] = motion @ self.reference_poses["hand"]
        return moved


#: The most bodies and coordinates a human model may have: the full-body Rajagopal-family
#: models have 22 bodies and 37 coordinates, MoBL-ARMS 33 and 50 (jointless bodies are
#: joined to ground by OpenSim, 6 more coordinates each, and its set-up grows with them).
MAX_BODIES = 300
MAX_COORDINATES = 600
#: The elements of a human model that hold numbers OpenSim places the bodies with.
NUMERIC_TAGS = frozenset({"mass", "mass_center", "inertia", "location", "orientation",
                          "translation", "translation_in_parent", "orientation_in_parent",
                          "location_in_parent", "default_value", "range", "coordinates",
                          "axis", "scale_factors"})  # fmt: skip


def _parse(path: Path) -> etree._ElementTree:
    """The human model's XML: a regular file within the limit of a human model, an
    ``<OpenSimDocument>`` with a ``<Model>``, at most :data:`MAX_BODIES` bodies and
    :data:`MAX_COORDINATES` coordinates, and no NaN or infinite number where OpenSim places
    the bodies (all refused before OpenSim reads the file)."""
    from meii_model.files.reading import is_stdio, read_regular

    where = f"--human {path}"
    if is_stdio(path):
        raise InputError(f"{where}: standard input is not accepted here; OpenSim reads the "
                         "model from a file (its meshes are found beside it)")  # fmt: skip
    data = read_regular(path, where, "human model")
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        raise InputError(f"{where}: not an OpenSim model ({exc})") from None
    if root.tag != "OpenSimDocument" or root.find("Model") is None:
        raise InputError(f"{where}: not an OpenSim model (root <{cut(str(root.tag), 40)}>,"
                         " expected <OpenSimDocument> with a <Model>)")  # fmt: skip
    for tag, limit in (("Body", MAX_BODIES), ("Coordinate", MAX_COORDINATES)):
        count = sum(1 for _ in root.iter(tag))
        if count > limit:
            raise InputError(f"{where}: {count} {tag.lower()} elements; a human model this tool "
                             f"couples has at most {limit}")  # fmt: skip
    _check_finite(root, where)
    return etree.ElementTree(root)


def _check_finite(root: etree._Element, where: str) -> None:
    for element in root.iter(*NUMERIC_TAGS):
        words = (element.text or "").split()
        try:
            values = [float(word) for word in words]
        except ValueError:
            continue  # not numbers: OpenSim reports what it makes of it
        if not all(math.isfinite(v) for v in values):
            owner = element.getparent()
            name = owner.get("name") if owner is not None else None
            of = f" of {owner.tag} {shown(name, 40)}" if name else ""
            raise InputError(f"{where}, line {element.sourceline}: <{element.tag}>{of} = "
                             f"{shown(element.text.strip(), 60)}: not a finite number")


def mapped_roles(names: set[str], options: CouplingOptions, source: str) -> dict[str, str]:
    """The ``[coordinates]`` table of the coupling file, its names checked."""
    missing = [n for n in options.coordinates.values() if n not in names]
    if missing:
        raise InputError(f"{source}: no coordinate {missing[0]!r} (from [coordinates] of the "
                         "coupling file)")  # fmt: skip
    return dict(options.coordinates)


def family_of(roles: dict[str, str], how: str) -> str:
    """The known family whose names these are, else how the arm was found."""
    for family, sides in FAMILIES.items():
        if any(roles == dict(names) for names in sides.values()):
            return family
    return f"found {how}"


def opensim_graph(model) -> JointGraph:
    """The model's coordinates in its joint graph (:mod:`.recognise`), axes not measured."""
    coords = model.getCoordinateSet()
    dependents = _coupler_dependents(model)
    out = []
    for i in range(coords.getSize()):
        coord = coords.get(i)
        joint = coord.getJoint()
        index = next(k for k in range(joint.numCoordinates())
                     if joint.get_coordinates(k).getName() == coord.getName())  # fmt: skip
        out.append(GraphCoordinate(
            coord.getName(), joint.getName(), joint.getParentFrame().findBaseFrame().getName(),
            joint.getChildFrame().findBaseFrame().getName(), index, coord.getMotionType() == 1,
            coord.getRangeMin(), coord.getRangeMax(), coord.getName() in dependents))  # fmt: skip
    return JointGraph(out, _parent_map(model))


def _measure_opensim(model):
    """A callable filling a graph's axes: every rotation's screw at the file's default pose."""

    def measure(graph: JointGraph) -> None:
        with quiet():
            state = model.initSystem()
        coords = model.getCoordinateSet()
        for c in graph.coordinates:
            if c.rotational and not c.dependent:
                coord = coords.get(c.name)
                frame = coord.getJoint().getChildFrame()
                with contextlib.suppress(ValueError):  # a rotation that only translates here
                    graph.axes[c.name] = _screw(model, state, coord, frame, coord.getValue(state))

    return measure


def _screw(model, state, coord, frame, value: float) -> Axis:
    ends = []
    for sign in (-1.0, 1.0):
        coord.setValue(state, value + sign * STEP, False)
        model.realizePosition(state)
        ends.append(_pose(frame, state))
    coord.setValue(state, value, False)
    model.realizePosition(state)
    return screw_axis(ends[0], ends[1])


def _pose(frame, state) -> np.ndarray:
    transform = frame.getTransformInGround(state)
    out = np.eye(4)
    rot = transform.R()
    for r in range(3):
        for c in range(3):
            out[r, c] = rot.get(r, c)
    out[:3, 3] = transform.p().to_numpy()
    return out


def _coupler_dependents(model) -> set[str]:
    import opensim as osim

    out = set()
    constraints = model.getConstraintSet()
    for i in range(constraints.getSize()):
        coupler = osim.CoordinateCouplerConstraint.safeDownCast(constraints.get(i))
        if coupler is not None:
            out.add(coupler.getDependentCoordinateName())
    return out


def read_human(
    path: str | Path, side: str, options: CouplingOptions | None = None, elbow_deg: float = 90.0
) -> HumanArm:
    """Find and measure the ``side`` arm of the model at ``path`` (see the module's text)."""
    from meii_model.engines.opensim_engine import opensim_module

    path = Path(path)
    options = options or CouplingOptions()
    tree = _parse(path)
    names = {c.get("name") for c in tree.iter("Coordinate") if c.get("name")}
    osim = opensim_module()
    with quiet():  # an older file's "Updating Model file", its missing meshes: handled here
        try:
            model = osim.Model(str(path))
            model.finalizeConnections()
        except RuntimeError as exc:
            raise InputError(
                f"--human {path}: OpenSim cannot load it ({_first_line(exc)})"
            ) from None
    source = f"--human {path}"
    if options.coordinates is not None:
        family, roles, sided = "mapped", mapped_roles(names, options, source), True
    else:
        found = find_arm(opensim_graph(model), side, source, _measure_opensim(model))
        family, roles, sided = family_of(found.roles, found.family), found.roles, (
            found.side is not None)  # fmt: skip
    coords = model.getCoordinateSet()
    info: dict[str, CoordinateInfo] = {}
    for role, name in roles.items():
        coord = coords.get(name)
        lower, upper = coord.getRangeMin(), coord.getRangeMax()
        default = coord.getDefaultValue()
        reference = math.radians(elbow_deg) if role == "elbow" else default
        if not lower - 1e-9 <= reference <= upper + 1e-9:
            # The elbow's reference is --elbow's, not the file's (which may be the embedded arm,
            # written to a temporary folder the user never named).
            given = f"--elbow {elbow_deg:g}" if role == "elbow" else f"--human {path}"
            raise InputError(
                f"{given}: {name} = {math.degrees(reference):.6g} deg at the reference "
                f"pose is outside its range {math.degrees(lower):.6g} .. "
                f"{math.degrees(upper):.6g} deg"
            )
        info[role] = CoordinateInfo(name, default, min(max(reference, lower), upper), lower,
                                    upper, coord.getDefaultLocked(), coord.getDefaultClamped())
    # The coupled model: the arm free from the elbow on, the rest of the person held still.
    arm_names = set(roles.values())
    dependents = _coupler_dependents(model)
    locked = []
    for i in range(coords.getSize()):
        coord = coords.get(i)
        name = coord.getName()
        if name in arm_names:
            role = next(r for r, n in roles.items() if n == name)
            coord.setDefaultValue(info[role].reference)
            coord.setDefaultLocked(False)
        elif name not in dependents and not coord.getDefaultIsPrescribed():
            if not coord.getDefaultLocked():
                locked.append(name)
            coord.setDefaultLocked(True)
    family_reference = FAMILY_REFERENCE.get(family, {}).get(side, {})
    reference = {k: v for k, v in family_reference.items() if coords.contains(k)}
    reference.update(options.reference)
    for name, value in reference.items():
        if name in arm_names or not coords.contains(name):
            raise InputError(f"--human {path}: reference.{name}: not a coordinate of the model "
                             "outside the coupled arm")  # fmt: skip
        coord = coords.get(name)
        si = math.radians(value) if coord.getMotionType() != 2 else value  # 2: translational
        coord.setDefaultValue(min(max(si, coord.getRangeMin()), coord.getRangeMax()))
    with quiet():
        try:
            state = model.initSystem()
        except RuntimeError as exc:
            raise InputError(f"--human {path}: OpenSim cannot initialise it "
                             f"({_first_line(exc)})") from None  # fmt: skip
    joints = {role: coords.get(name).getJoint() for role, name in roles.items()}
    base_frames = {
        "upper_arm": joints["elbow"].getParentFrame().findBaseFrame(),
        "forearm": joints["elbow"].getChildFrame().findBaseFrame(),
        "radius": joints["pro_sup"].getChildFrame().findBaseFrame(),
        "hand": joints["wrist_deviation"].getChildFrame().findBaseFrame(),
    }
    bodies = {segment: frame.getName() for segment, frame in base_frames.items()}
    poses = {segment: _pose(frame, state) for segment, frame in base_frames.items()}
    axes = {}
    for role, name in roles.items():
        moved = base_frames["hand"] if role.startswith("wrist") else (
            base_frames["forearm"] if role == "elbow" else base_frames["radius"])  # fmt: skip
        try:
            axes[role] = _screw(model, state, coords.get(name), moved, info[role].reference)
        except ValueError:
            raise InputError(f"{source}: {name} ({role}) does not turn the arm: it is no "
                             "rotation") from None  # fmt: skip
    if not sided and axis_side(axes) != side:
        other = axis_side(axes)
        raise InputError(f"{source}: no {side} arm (the model has a {other} arm); use "
                         f"--side {other}")  # fmt: skip
    chain = _chain_order(model, roles)
    body_set = model.getBodySet()
    grip_body = options.grip_body or bodies["hand"]
    if not body_set.contains(grip_body):
        raise InputError(f"--human {path}: no body {grip_body!r} (grip.body of the coupling file)")
    grip_pose = _pose(body_set.get(grip_body), state)
    local = (np.array(options.grip_point) if options.grip_point is not None
             else inverse_point(grip_pose, _subtree_mass(model, state, grip_body)[1]))
    gravity = model.getGravity().to_numpy()
    distal_mass, distal_com = _subtree_mass(model, state, bodies["forearm"])
    total = sum(body_set.get(i).getMass() for i in range(body_set.getSize()))
    ground = model.getGround().getName()
    return measured_arm(
        path=path, model_name=model.getName(), side=side, family=family, coordinates=info,
        bodies=bodies, axes=axes, chain=chain, reference_poses=poses,
        grip_pose=grip_pose, grip_local=local, grip_given=options.grip_point is not None,
        grip_body=grip_body, distal_mass=distal_mass, distal_com=distal_com,
        xml=_printed(model), locked_elsewhere=tuple(locked), total_mass=float(total),
        ground=ground, up=-gravity / np.linalg.norm(gravity),
    )  # fmt: skip


def inverse_point(pose: np.ndarray, point: np.ndarray) -> np.ndarray:
    """``point`` (ground) in the frame ``pose`` (4x4) places."""
    return pose[:3, :3].T @ (np.asarray(point, float) - pose[:3, 3])


def measured_arm(*, axes, reference_poses, bodies, ground, up, grip_pose, grip_local,
                 grip_given, **fields) -> HumanArm:  # fmt: skip
    """The HumanArm of the measurements (both engines): the joint centres from the axes, the
    grip, and the shoulder (module text). ``grip_local``: the grip in the grip body's frame,
    given or the centre of mass of the body and all it carries (the fingers of a hand of many
    bones); within 1 mm of the body's origin it is taken as none (:data:`GRIP_FALLBACK`)."""
    elbow_centre = axes["elbow"].closest_point(axes["pro_sup"])
    wrist_centre = axes["wrist_flexion"].closest_point(axes["wrist_deviation"])
    if not grip_given and np.linalg.norm(grip_local) < 1e-3:
        grip = wrist_centre + GRIP_FALLBACK * _unit(wrist_centre - elbow_centre)
    else:
        grip = grip_pose[:3, :3] @ grip_local + grip_pose[:3, 3]
    shoulder = reference_poses["upper_arm"][:3, 3].copy()
    estimated = bodies["upper_arm"] == ground or bool(
        np.linalg.norm(shoulder - elbow_centre) < SHOULDER_DISTANCE)  # fmt: skip
    if estimated:
        length = UPPER_TO_FOREARM * float(np.linalg.norm(wrist_centre - elbow_centre))
        shoulder = elbow_centre + length * np.asarray(up, float)
    return HumanArm(
        axes=axes, reference_poses=reference_poses, bodies=bodies, ground=ground,
        shoulder=shoulder, elbow_centre=elbow_centre, wrist_centre=wrist_centre,
        grip_point=grip, shoulder_estimated=estimated, **fields,
    )  # fmt: skip


@contextlib.contextmanager
def quiet():
    """OpenSim's console silenced (its level back to "warn" afterwards)."""
    from meii_model.engines.opensim_engine import opensim_module

    osim = opensim_module()
    osim.Logger.setLevelString("off")
    try:
        yield
    finally:
        osim.Logger.setLevelString("warn")


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _first_line(exc: BaseException) -> str:
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return lines[0] if lines else type(exc).__name__


def _chain_order(model, roles: dict[str, str]) -> tuple[str, ...]:
    """The roles base to tip: by the depth of each joint's child body, then by the
    coordinate's place in its joint (a universal joint turns about its first axis first)."""
    coords = model.getCoordinateSet()

    def key(role):
        joint = coords.get(roles[role]).getJoint()
        depth, frame = 0, joint.getParentFrame().findBaseFrame()
        parents = _parent_map(model)
        name = frame.getName()
        while name in parents:
            name, depth = parents[name], depth + 1
        index = next(i for i in range(joint.numCoordinates())
                     if joint.get_coordinates(i).getName() == roles[role])  # fmt: skip
        return depth, index

    return tuple(sorted(ROLES, key=key))


def _parent_map(model) -> dict[str, str]:
    joints = model.getJointSet()
    return {
        joints.get(i).getChildFrame().findBaseFrame().getName():
        joints.get(i).getParentFrame().findBaseFrame().getName()
        for i in range(joints.getSize())
    }  # fmt: skip


def _subtree_mass(model, state, root: str) -> tuple[float, np.ndarray]:
    parents = _parent_map(model)
    body_set = model.getBodySet()
    mass, moment = 0.0, np.zeros(3)
    for i in range(body_set.getSize()):
        body = body_set.get(i)
        name = body.getName()
        while name != root and name in parents:
            name = parents[name]
        if name == root:
            pose = _pose(body, state)
            m = body.getMass()
            mass += m
            moment += m * (pose[:3, :3] @ body.getMassCenter().to_numpy() + pose[:3, 3])
    return mass, (moment / mass if mass > 0 else np.zeros(3))


def _printed(model) -> etree._ElementTree:
    """The model as OpenSim 4.6 writes it (the current file format, whatever the input's)."""
    with tempfile.TemporaryDirectory(prefix="meii-couple-") as folder:
        out = Path(folder) / "human.osim"
        model.printToXML(str(out))
        parser = etree.XMLParser(remove_blank_text=True, remove_comments=True)
        return etree.parse(str(out), parser)
