"""Reading a human MuJoCo model (MJCF): find its arm, and measure it at the reference pose.

The same arm as :mod:`.human` reads from an OpenSim model, from an MJCF file (MyoSuite's
MyoArm, or any other):

- **The file, flattened**: its ``<include>`` elements replaced by the included files' content
  (paths relative to the main file's folder, as MuJoCo reads them) and every asset file made
  absolute as MuJoCo resolves it (``meshdir``/``texturedir``/``assetdir`` of the compiler,
  the last one given winning), so that the coupled file can reference or copy them.
- **Compiled once by MuJoCo** (its warnings are errors of the input): the joint graph for
  :mod:`.recognise` - every hinge and slide joint, its body and the body's parent; a joint
  that an equality constraint of the file drives (``<equality><joint>``) is a dependent - and
  the axes of the hinges (``xaxis``/``xanchor``, positive as the joint turns).
- **Frame 0**: OpenSim's ground has frame 0's axes (x forward, y up, z to the right); a MuJoCo
  world has its own. Here y points against gravity and x is the forearm's direction at the
  reference pose made horizontal - with the elbow flexed 90 deg under an upper arm that hangs,
  the forearm points forward - and z = x cross y. Every measurement of the HumanArm is in
  that frame (``HumanArm.world_from_ground`` maps it into the file's world).
- **The reference pose**: the file's reference configuration ``qpos0``, the elbow at
  ``elbow_deg`` and ``[reference]`` of the coupling file (deg, or m for a slide). The arm's
  screws are measured there by finite differences of ``mj_kinematics``, as in :mod:`.human`.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.commands.coupling.geometry import Axis, screw_axis
from meii_model.commands.coupling.human import (
    FAMILY_REFERENCE,
    STEP,
    CoordinateInfo,
    HumanArm,
    family_of,
    inverse_point,
    mapped_roles,
    measured_arm,
)
from meii_model.commands.coupling.options import ROLES, CouplingOptions
from meii_model.commands.coupling.recognise import (
    GraphCoordinate,
    JointGraph,
    axis_side,
    find_arm,
)
from meii_model.errors import InputError, require

#: Asset elements whose ``file`` MuJoCo looks up under the compiler's folder of that kind.
ASSET_FOLDERS = {"mesh": "meshdir", "hfield": "meshdir", "skin": "meshdir",
                 "texture": "texturedir"}  # fmt: skip
#: Include depth beyond which a file is refused (MuJoCo's own limit is far lower in practice).
MAX_INCLUDE_DEPTH = 16


@dataclass(eq=False)
class MjcfHuman:
    """What the MJCF coupling needs of the human file beyond the HumanArm."""

    root: etree._Element  # the flattened file, asset paths absolute
    model: object  # its compiled mujoco.MjModel
    reference: dict[str, float]  # every hinge/slide joint -> value at the reference pose
    locked: tuple[str, ...]  # joints held at the reference (all but the arm and dependents)
    welded: tuple[str, ...]  # bodies of ball and free joints, held by a weld
    dependents: dict[str, tuple[str, tuple[float, ...]]]  # joint1 -> (joint2, polycoef)
    body_names: tuple[str, ...]  # by body id


def _mujoco():
    return require("mujoco", "engines")


def is_mjcf(path: Path) -> bool:
    """Whether the file's root element is ``<mujoco>`` (read no further than that)."""
    try:
        for _, element in etree.iterparse(str(path), events=("start",),
                                          resolve_entities=False, no_network=True):  # fmt: skip
            return element.tag == "mujoco"
    except (etree.XMLSyntaxError, OSError):
        return False
    return False


def _parse(path: Path, source: str) -> etree._Element:
    parser = etree.XMLParser(resolve_entities=False, no_network=True, remove_comments=True,
                             remove_blank_text=True)
    try:
        return etree.parse(str(path), parser).getroot()
    except (etree.XMLSyntaxError, OSError) as exc:
        raise InputError(f"{source}: not a MuJoCo model ({exc})") from None


def flatten(path: Path, source: str) -> etree._Element:
    """The file with its includes expanded and its asset files absolute (module text)."""
    folder = Path(os.path.abspath(path)).parent
    root = _parse(path, source)
    if root.tag != "mujoco":
        raise InputError(f"{source}: not a MuJoCo model (root <{root.tag}>, expected <mujoco>)")
    _expand(root, folder, source, 0)
    dirs = {"meshdir": None, "texturedir": None}
    for compiler in root.iter("compiler"):
        if compiler.get("assetdir") is not None:
            dirs = dict.fromkeys(dirs, compiler.get("assetdir"))
        for key in dirs:
            if compiler.get(key) is not None:
                dirs[key] = compiler.get(key)
        for key in ("assetdir", "meshdir", "texturedir"):
            compiler.attrib.pop(key, None)
    for element in root.iter(*ASSET_FOLDERS):
        name = element.get("file")
        if not name or element.getparent().tag != "asset":
            continue
        base = dirs[ASSET_FOLDERS[element.tag]]
        base_path = folder if base is None else folder / base
        element.set("file", os.path.normpath(base_path / name) if not os.path.isabs(name)
                    else name)  # fmt: skip
    return root


def _expand(element: etree._Element, folder: Path, source: str, depth: int) -> None:
    for include in list(element.iter("include")):
        if depth >= MAX_INCLUDE_DEPTH:
            raise InputError(f"{source}: includes nested deeper than {MAX_INCLUDE_DEPTH}")
        name = include.get("file") or ""
        target = folder / name
        if not target.is_file():
            raise InputError(f"{source}: include {name!r}: no such file (looked in {folder})")
        included = _parse(target, f"{source}: include {name!r}")
        _expand(included, folder, source, depth + 1)
        parent = include.getparent()
        index = parent.index(include)
        for offset, child in enumerate(list(included)):
            parent.insert(index + offset, child)
        parent.remove(include)


def compile_quietly(text: str, source: str):
    """MjModel of an MJCF text; MuJoCo's warnings and errors are an InputError of ``source``."""
    mujoco = _mujoco()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            model = mujoco.MjModel.from_xml_string(text)
        except ValueError as exc:
            raise InputError(f"{source}: MuJoCo cannot load it ({_first_line(exc)})") from None
    if caught:
        raise InputError(f"{source}: MuJoCo warns on loading it: {_first_line(caught[0].message)}")
    return model


def _first_line(exc) -> str:
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return lines[0] if lines else type(exc).__name__


def body_names(model) -> tuple[str, ...]:
    """Every body's name by id; an unnamed body is ``body<id>``."""
    return tuple(model.body(i).name or f"body{i}" for i in range(model.nbody))


def dependents(model) -> dict[str, tuple[str, tuple[float, ...]]]:
    """joint1 -> (joint2 or "", polycoef) of every active joint equality of the file."""
    mujoco = _mujoco()
    out = {}
    for i in range(model.neq):
        if int(model.eq_type[i]) == int(mujoco.mjtEq.mjEQ_JOINT) and model.eq_active0[i]:
            one = model.joint(int(model.eq_obj1id[i])).name
            two = model.joint(int(model.eq_obj2id[i])).name if model.eq_obj2id[i] >= 0 else ""
            out[one] = (two, tuple(float(v) for v in model.eq_data[i][:5]))
    return out


def mjcf_graph(model, names: tuple[str, ...], driven: set[str]) -> JointGraph:
    """The hinge and slide joints in the body tree (:mod:`.recognise`)."""
    mujoco = _mujoco()
    coordinates, seen = [], {}
    for j in range(model.njnt):
        kind = int(model.jnt_type[j])
        if kind not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            continue
        body = int(model.jnt_bodyid[j])
        index = seen.get(body, 0)
        seen[body] = index + 1
        lower, upper = (model.jnt_range[j] if model.jnt_limited[j] else (-math.inf, math.inf))
        hinge = kind == int(mujoco.mjtJoint.mjJNT_HINGE)
        coordinates.append(GraphCoordinate(
            model.joint(j).name, f"{names[body]}:joints", names[int(model.body_parentid[body])],
            names[body], index, hinge, float(lower), float(upper),
            model.joint(j).name in driven))  # fmt: skip
    parents = {names[b]: names[int(model.body_parentid[b])] for b in range(1, model.nbody)}
    return JointGraph(coordinates, parents)


def _pose(data, body: int) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = data.xmat[body].reshape(3, 3)
    out[:3, 3] = data.xpos[body]
    return out


def _screws(model, data, qpos: np.ndarray, joints: dict[str, str]) -> dict[str, Axis]:
    """role -> the screw of its joint's body for a +-STEP change at ``qpos`` (world)."""
    mujoco = _mujoco()
    out = {}
    for role, name in joints.items():
        joint = model.joint(name).id
        body, address = int(model.jnt_bodyid[joint]), int(model.jnt_qposadr[joint])
        ends = []
        for sign in (-1.0, 1.0):
            data.qpos[:] = qpos
            data.qpos[address] += sign * STEP
            mujoco.mj_kinematics(model, data)
            ends.append(_pose(data, body))
        out[role] = screw_axis(ends[0], ends[1])
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    return out


def _frame0_axes(axes: dict[str, Axis], gravity: np.ndarray, source: str) -> np.ndarray:
    """world_from_ground (4x4 rotation): frame 0's axes in the world (module text)."""
    up = -gravity / np.linalg.norm(gravity)
    elbow = axes["elbow"].closest_point(axes["pro_sup"])
    wrist = axes["wrist_flexion"].closest_point(axes["wrist_deviation"])
    forward = (wrist - elbow) - ((wrist - elbow) @ up) * up
    if np.linalg.norm(forward) < 1e-3:
        raise InputError(f"{source}: the forearm is vertical at the reference pose: no forward "
                         "direction for frame 0; set the elbow (--elbow) or the shoulder "
                         "([reference]) so that it is not")  # fmt: skip
    x = forward / np.linalg.norm(forward)
    out = np.eye(4)
    out[:3, :3] = np.column_stack([x, up, np.cross(x, up)])
    return out


def _joint_value(model, name: str, value: float) -> float:
    """A [reference] value (deg for a hinge, m for a slide) in qpos units."""
    mujoco = _mujoco()
    joint = model.joint(name).id
    hinge = int(model.jnt_type[joint]) == int(mujoco.mjtJoint.mjJNT_HINGE)
    return math.radians(value) if hinge else value


def read_human_mjcf(path: str | Path, side: str, options: CouplingOptions | None = None,
                    elbow_deg: float = 90.0) -> HumanArm:  # fmt: skip
    """Find and measure the ``side`` arm of the MJCF model at ``path`` (module text)."""
    mujoco = _mujoco()
    path = Path(path)
    options = options or CouplingOptions()
    source = f"--human {path}"
    if not path.is_file():
        raise InputError(f"{source}: no such file")
    root = flatten(path, source)
    model = compile_quietly(etree.tostring(root, encoding="unicode"), source)
    names = body_names(model)
    driven = dependents(model)
    graph = mjcf_graph(model, names, set(driven))
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    mujoco.mj_kinematics(model, data)
    hinges = {c.name: c.name for c in graph.coordinates if c.rotational and not c.dependent}
    graph.axes.update(_screws(model, data, model.qpos0.copy(), hinges))
    joint_names = {c.name for c in graph.coordinates}
    if options.coordinates is not None:
        family, roles, sided = "mapped", mapped_roles(joint_names, options, source), True
    else:
        found = find_arm(graph, side, source)
        family, roles, sided = family_of(found.roles, found.family), found.roles, (
            found.side is not None)  # fmt: skip
    reference = _reference(model, graph, roles, family, side, options, elbow_deg, source)
    qpos = model.qpos0.copy()
    for name, value in reference.items():
        qpos[model.jnt_qposadr[model.joint(name).id]] = value
    axes_world = _screws(model, data, qpos, roles)
    if not sided and axis_side(axes_world) != side:
        other = axis_side(axes_world)
        raise InputError(f"{source}: no {side} arm (the model has a {other} arm); use "
                         f"--side {other}")  # fmt: skip
    gravity = np.array(model.opt.gravity, float)
    if np.linalg.norm(gravity) == 0:
        raise InputError(f"{source}: the model has no gravity: no up for frame 0")
    world = _frame0_axes(axes_world, gravity, source)
    to_ground = np.linalg.inv(world)
    axes = {role: axis.transformed(to_ground) for role, axis in axes_world.items()}
    joint_body = {role: int(model.jnt_bodyid[model.joint(name).id]) for role, name in roles.items()}
    segment_bodies = {
        "upper_arm": int(model.body_parentid[joint_body["elbow"]]),
        "forearm": joint_body["elbow"], "radius": joint_body["pro_sup"],
        "hand": joint_body["wrist_deviation"],
    }  # fmt: skip
    for segment, body in segment_bodies.items():
        if segment != "upper_arm" and not model.body(body).name:
            raise InputError(f"{source}: the {segment} body (id {body}) has no name; the cuffs "
                             "need one")  # fmt: skip
    poses = {s: to_ground @ _pose(data, b) for s, b in segment_bodies.items()}
    bodies = {s: names[b] for s, b in segment_bodies.items()}
    grip_body = options.grip_body or bodies["hand"]
    if grip_body not in names:
        raise InputError(f"{source}: no body {grip_body!r} (grip.body of the coupling file)")
    grip_id = names.index(grip_body)
    grip_pose = _pose(data, grip_id)
    carried = _subtree(model, grip_id)
    com = sum(model.body_mass[b] * data.xipos[b] for b in carried) / max(
        float(sum(model.body_mass[b] for b in carried)), 1e-300)  # fmt: skip
    local = (np.array(options.grip_point) if options.grip_point is not None
             else inverse_point(grip_pose, com))
    info = _coordinate_info(model, roles, reference)
    subtree = _subtree(model, joint_body["elbow"])
    distal_mass = float(sum(model.body_mass[b] for b in subtree))
    distal_com = sum(model.body_mass[b] * data.xipos[b] for b in subtree) / max(distal_mass,
                                                                                 1e-300)
    locked, welded = _held(model, graph, roles, driven)
    human = MjcfHuman(root, model, reference, locked, welded, driven, names)
    return measured_arm(
        path=path, model_name=root.get("model") or path.stem, side=side, family=family,
        coordinates=info, bodies=bodies, axes=axes, chain=_chain(graph, roles),
        reference_poses=poses, grip_pose=to_ground @ grip_pose, grip_local=local,
        grip_given=options.grip_point is not None, grip_body=grip_body,
        distal_mass=distal_mass, distal_com=(to_ground[:3, :3] @ distal_com),
        xml=etree.ElementTree(root), locked_elsewhere=locked + welded,
        total_mass=float(sum(model.body_mass)), ground=names[0],
        up=to_ground[:3, :3] @ (-gravity / np.linalg.norm(gravity)), engine="mujoco",
        world_from_ground=world, source=human,
    )  # fmt: skip


def _reference(model, graph, roles, family, side, options, elbow_deg, source) -> dict[str, float]:
    """Every hinge/slide joint's value at the reference pose (module text)."""
    values = {c.name: float(model.qpos0[model.jnt_qposadr[model.joint(c.name).id]])
              for c in graph.coordinates}  # fmt: skip
    elbow = roles["elbow"]
    coordinate = graph.by_name(elbow)
    value = math.radians(elbow_deg)
    if not coordinate.lower - 1e-9 <= value <= coordinate.upper + 1e-9:
        raise InputError(
            f"--elbow {elbow_deg:g}: {elbow} = {elbow_deg:.6g} deg at the reference pose is "
            f"outside its range {math.degrees(coordinate.lower):.6g} .. "
            f"{math.degrees(coordinate.upper):.6g} deg"
        )
    values[elbow] = min(max(value, coordinate.lower), coordinate.upper)
    given = {k: v for k, v in FAMILY_REFERENCE.get(family, {}).get(side, {}).items()
             if k in values}  # fmt: skip
    given.update(options.reference)
    for name, value in given.items():
        if name in roles.values() or name not in values:
            raise InputError(f"{source}: reference.{name}: not a joint of the model outside "
                             "the coupled arm")  # fmt: skip
        values[name] = _joint_value(model, name, value)
    for name in roles.values():
        c = graph.by_name(name)
        if not c.lower - 1e-9 <= values[name] <= c.upper + 1e-9:
            raise InputError(f"{source}: {name} = {math.degrees(values[name]):.6g} deg at the "
                             f"reference pose is outside its range {math.degrees(c.lower):.6g} "
                             f".. {math.degrees(c.upper):.6g} deg")  # fmt: skip
    return values


def _coordinate_info(model, roles, reference) -> dict[str, CoordinateInfo]:
    out = {}
    for role in ROLES:
        joint = model.joint(roles[role]).id
        limited = bool(model.jnt_limited[joint])
        lower, upper = model.jnt_range[joint] if limited else (-math.inf, math.inf)
        default = float(model.qpos0[model.jnt_qposadr[joint]])
        out[role] = CoordinateInfo(roles[role], default, reference[roles[role]], float(lower),
                                   float(upper), False, limited)  # fmt: skip
    return out


def _subtree(model, root: int) -> list[int]:
    out = []
    for body in range(model.nbody):
        b = body
        while b not in (root, 0):
            b = int(model.body_parentid[b])
        if b == root:
            out.append(body)
    return out


def _held(model, graph: JointGraph, roles, driven) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(hinge/slide joints locked at the reference, bodies of ball/free joints welded)."""
    mujoco = _mujoco()
    arm = set(roles.values())
    locked = tuple(c.name for c in graph.coordinates if c.name not in arm and not c.dependent)
    welded = []
    for j in range(model.njnt):
        if int(model.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_BALL),
                                      int(mujoco.mjtJoint.mjJNT_FREE)):
            welded.append(model.body(int(model.jnt_bodyid[j])).name)
    for name in driven:
        if name in arm:
            raise InputError(f"joint {name!r} of the arm is driven by an equality constraint "
                             "of the model: the exo cannot move it")  # fmt: skip
    return locked, tuple(dict.fromkeys(welded))


def _chain(graph: JointGraph, roles: dict[str, str]) -> tuple[str, ...]:
    """The roles base to tip: by body depth, then by the joint's place in its body (MuJoCo
    applies a body's joints in the order they are given)."""

    def key(role):
        c = graph.by_name(roles[role])
        return graph.depth(c.child), c.index

    return tuple(sorted(ROLES, key=key))




def compile_file(path: Path, source: str):
    """MjModel of an MJCF file (its relative paths from its folder); warnings are errors."""
    mujoco = _mujoco()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:
            raise InputError(f"{source}: MuJoCo cannot load it ({_first_line(exc)})") from None
    if caught:
        raise InputError(f"{source}: MuJoCo warns on loading it: {_first_line(caught[0].message)}")
    return model


def equality_violation(model, data) -> float:
    """The largest violation of an equality constraint after ``mj_forward`` (m or rad)."""
    mujoco = _mujoco()
    rows = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    return float(np.max(np.abs(data.efc_pos[rows]), initial=0.0))


__all__ = ["MjcfHuman", "body_names", "compile_file", "compile_quietly", "equality_violation",
           "flatten", "is_mjcf", "read_human_mjcf"]  # fmt: skip
