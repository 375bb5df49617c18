"""The coupled MuJoCo model: the human's MJCF and the exo's own MJCF in one file, shared world.

Composed from two element trees, each kept as its writer or its author made it:

- **The human**: the file flattened by :mod:`.human_mjcf`. Its defaults become the class
  ``human`` (its top-level bodies' ``childclass``, the ``class`` of its other elements that
  had none), so that they reach none of the exo's elements. What its compiler infers is
  written out, exactly as MuJoCo compiled the human file alone: every body's inertial (so its
  ``inertiafromgeom``, ``balanceinertia``, ``boundmass`` and ``boundinertia`` reach none of
  the exo's bodies), and each muscle's ``lengthrange`` and force (its gains and biases). Its
  meshes are referenced where the file has them (paths relative to the output folder), or
  copied into ``human_meshes/`` with ``copy_meshes``.
- **The exo**: :func:`meii_model.writers.mjcf.to_element` of the fitted exo, every name and
  every reference to one prefixed ``exo/`` (so that no name can collide: the human's own
  names stay), its defaults the class ``exo/main``, its bodies under the static body
  ``exo/frame0`` at frame 0's place in the human's world, its meshes in ``exo/meshes/``
  (its build). Its solver options (integrator, iterations) are the coupled model's - they
  hold its loops (docs/mujoco.md) - with the timestep :data:`TIMESTEP`; gravity is the human
  world's. Its
  colliding geoms get a contact bit the human's geoms do not use: the exo collides with
  itself as it does alone, never with the person.
- **The cuffs**: a body ``cuff/<name>`` on the exo's cuff body at the cuff's frame, joined
  to it by three slide joints and a ball joint whose stiffness and damping are the OpenSim
  coupling's bushing's (translational in N/m and N s/m, rotational in N m/rad and
  N m s/rad: springs on the relative translation and the relative rotation vector), and
  welded to the human's segment (``<equality><weld name="cuff/<name>">``, the stiff soft
  constraint of the exo's own loops). docs/coupling.md has the measurement against soft
  welds.
- **The person held still**: every other joint of the person at the reference pose by
  ``<equality><joint name="hold/<joint>">`` (a ball or free joint: a weld of its body), as
  the OpenSim coupling locks them; joints the human file's own equalities drive follow them.
- **The keyframe** ``neutral``: the human at the reference pose, the exo at its own
  ``neutral`` keyframe (loops closed), the cuffs undeflected.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.commands.coupling.assemble import CuffPlacement, HumanMeshes, place_meshes
from meii_model.commands.coupling.human import HumanArm
from meii_model.errors import InputError, MeiiError
from meii_model.robot.model import Inertial, RobotModel
from meii_model.writers import mjcf
from meii_model.writers._format import fmt, fmt_vec

COUPLED_MJCF = "exo_human.xml"
EXO_PREFIX = "exo/"
CUFF_PREFIX = "cuff/"
HOLD_PREFIX = "hold/"
#: The static body that holds the exo at frame 0: the exo's own world, whose references it keeps.
EXO_FRAME0 = "world"
HUMAN_CLASS = "human"
COUPLING_CLASS = "coupling"
HUMAN_MESHES = "human_meshes"
NEUTRAL_KEY = mjcf.NEUTRAL_KEY
#: Attributes of MJCF whose values are names of elements (prefixed with the exo's names).
NAME_ATTRIBUTES = frozenset({
    "name", "class", "childclass", "body", "body1", "body2", "site", "site1", "site2",
    "joint", "joint1", "joint2", "tendon", "tendon1", "tendon2", "mesh", "material",
    "texture", "hfield", "geom", "geom1", "geom2", "actuator", "objname", "refname",
    "target", "slidersite", "cranksite", "jointinparent", "sidesite", "flex", "camera",
})  # fmt: skip
#: Elements that take a default class, by the section they sit in (None: in bodies).
CLASSED = {
    "asset": {"mesh", "material"},
    "tendon": {"spatial", "fixed"},
    "actuator": {"general", "motor", "position", "velocity", "intvelocity", "damper",
                 "cylinder", "muscle", "adhesion"},
    "equality": {"connect", "weld", "joint", "tendon", "flex", "distance"},
    "contact": {"pair"},
    "worldbody": {"geom", "site", "camera", "light", "joint", "frame"},
}  # fmt: skip
#: Compiler settings of how the inertia follows from the geoms: the human's are baked into
#: its bodies, the exo's (explicit inertials) hold.
INERTIA_SETTINGS = ("inertiafromgeom", "inertiagrouprange", "balanceinertia", "boundmass",
                    "boundinertia", "settotalmass", "fitaabb", "exactmeshinertia",
                    "alignfree")  # fmt: skip
#: Solver options the coupled model takes from the exo's file (all of its but gravity and the
#: timestep, :data:`TIMESTEP`).
EXO_OPTION_SKIP = ("gravity", "timestep")
#: The coupled model's timestep (s), with the exo's integrator (RK4). Measured on MyoArm
#: (benchmarks/bench_couple_mjcf.py, docs/coupling.md): at the exo's own 2 ms the person's 40
#: degrees of freedom and 63 muscles run at about 6x real time; at 4 ms at 11-13x, the loops
#: within 4.3e-6 m over 1 s with every muscle at 30 % activation (3.4e-7 m inactive), where
#: Euler or implicitfast at 2 ms (20x) open them by 2.4e-5 m.
TIMESTEP = 0.004
ANGLE_ATTRIBUTES = ("range", "ref", "springref")
#: The inertia of a cuff's springs (kg on each translation, kg m^2 on the rotation), as
#: joint armature: weightless, so that the statics are the OpenSim coupling's. A massless
#: strap would leave its weld no mass to act on (MuJoCo's soft constraints scale with the
#: effective mass); with this much, the springs' periods are 31 ms (2000 N/m) and 31 ms
#: (20 N m/rad), 16 timesteps (docs/coupling.md).
CUFF_INERTIA = (0.05, 5e-4)


@dataclass(frozen=True)
class CoupledMjcf:
    root: etree._Element
    meshes: HumanMeshes
    cuffs: tuple[CuffPlacement, ...]
    frame0_in_world: np.ndarray  # 4x4
    exo_prefix: str
    renamed: dict[str, str] = field(default_factory=dict)  # every exo name takes the prefix


def _sub(parent, tag, **attrib):
    return etree.SubElement(parent, tag, {k: v for k, v in attrib.items() if v is not None})


def _pose_attributes(element, pose: np.ndarray) -> None:
    element.set("pos", fmt_vec(pose[:3, 3]))
    element.set("quat", fmt_vec(mjcf.quaternion(pose[:3, :3])))


def _names(root: etree._Element) -> set[str]:
    return {e.get("name") for e in root.iter() if isinstance(e.tag, str) and e.get("name")}


def _class_names(root) -> set[str]:
    return {d.get("class") for d in root.iter("default") if d.get("class")}


def _free_name(wanted: str, taken: set[str]) -> str:
    while wanted in taken:
        wanted = wanted + "_"
    return wanted


def prefix_names(root: etree._Element, prefix: str) -> None:
    """Prefix every name and every reference to one (:data:`NAME_ATTRIBUTES`)."""
    for element in root.iter():
        if not isinstance(element.tag, str) or element.tag in ("compiler", "option"):
            continue
        for key in NAME_ATTRIBUTES & set(element.attrib):
            element.set(key, prefix + element.get(key))


def _isolate_defaults(root, sections_root, class_name: str, body_parents) -> etree._Element:
    """Move the file's top-level defaults into ``<default class=class_name>`` (returned,
    detached) and give that class to every element of the file that took the main one."""
    wrapper = etree.Element("default", {"class": class_name})
    for default in root.findall("default"):
        for child in list(default):
            wrapper.append(child)
        root.remove(default)
    for element in sections_root.iter():
        for attr in ("class", "childclass"):
            if isinstance(element.tag, str) and element.get(attr) == "main":
                element.set(attr, class_name)
    for section, tags in CLASSED.items():
        for holder in root.findall(section):
            for element in holder:
                if element.tag in tags and element.get("class") is None:
                    element.set("class", class_name)
    for parent in body_parents:
        for element in parent:
            if element.tag in ("body", "frame") and element.get("childclass") is None:
                element.set("childclass", class_name)
    return wrapper


def _merged(root, tag: str) -> dict[str, str]:
    """The attributes of every ``<tag>`` child of the root, later ones winning."""
    out: dict[str, str] = {}
    for element in root.findall(tag):
        out.update(element.attrib)
    return out


def _bake_inertials(root, model) -> None:
    """Every body's inertial as MuJoCo compiled the human file alone (module text)."""
    bodies = [b for world in root.findall("worldbody") for b in world.iter("body")]
    if len(bodies) != model.nbody - 1:
        raise InputError(f"the human model has {model.nbody - 1} bodies compiled but "
                         f"{len(bodies)} <body> elements (replicate/attach elements are not "
                         "supported)")  # fmt: skip
    for index, body in enumerate(bodies, start=1):
        for old in body.findall("inertial"):
            body.remove(old)
        mass = float(model.body_mass[index])
        if mass <= 0.0:
            continue
        inertial = etree.Element("inertial", pos=fmt_vec(model.body_ipos[index]),
                                 quat=fmt_vec(model.body_iquat[index]), mass=fmt(mass),
                                 diaginertia=fmt_vec(model.body_inertia[index]))  # fmt: skip
        body.insert(0, inertial)


def _bake_actuators(root, model) -> None:
    """Each actuator's length range, and a muscle's gains and biases (its force follows from
    the compiled model when the file leaves it to MuJoCo), as compiled alone."""
    actuators = [a for section in root.findall("actuator") for a in section
                 if isinstance(a.tag, str)]  # fmt: skip
    if len(actuators) != model.nu:
        raise InputError(f"the human model has {model.nu} actuators compiled but "
                         f"{len(actuators)} actuator elements")  # fmt: skip
    for index, element in enumerate(actuators):
        lengths = model.actuator_lengthrange[index]
        if np.any(lengths != 0.0):
            element.set("lengthrange", fmt_vec(lengths))
        if element.tag == "muscle":
            element.set("force", fmt(model.actuator_gainprm[index][2]))
        elif element.tag == "general" and int(model.actuator_gaintype[index]) == 2:  # muscle
            element.set("gainprm", fmt_vec(model.actuator_gainprm[index]))
            element.set("biasprm", fmt_vec(model.actuator_biasprm[index]))


def _default_value(root, element, tag: str, attr: str, builtin: str) -> str:
    """The value ``attr`` of ``element`` resolves to through the file's default classes."""
    if element.get(attr) is not None:
        return element.get(attr)
    name = element.get("class")
    parent = element.getparent()
    while name is None and parent is not None:
        name = parent.get("childclass")
        parent = parent.getparent()
    classes = {d.get("class"): d for d in root.iter("default") if d.get("class")}
    default = classes.get(name) if name else next(iter(root.findall("default")), None)
    while default is not None and default.tag == "default":
        for own in default.findall(tag):
            if own.get(attr) is not None:
                return own.get(attr)
        default = default.getparent()
    return builtin


def _free_contact_bit(model) -> int:
    used = 0
    for values in (model.geom_contype, model.geom_conaffinity):
        for value in values:
            used |= int(value)
    for bit in range(31):
        if not used & (1 << bit):
            return 1 << bit
    raise InputError("the human model uses every contact bit: no room for the exo's own")


def _exo_contacts(exo_root, bit: int) -> None:
    for geom in exo_root.find("worldbody").iter("geom"):
        for attr in ("contype", "conaffinity"):
            value = int(_default_value(exo_root, geom, "geom", attr, "1"))
            geom.set(attr, str(bit if value else 0))


def _degrees(exo_root) -> None:
    """The exo's angles in degrees, for a human file whose compiler says so."""
    for joint in exo_root.iter("joint"):
        if joint.getparent().tag == "body" and joint.get("type", "hinge") in ("hinge", "ball"):
            for attr in ANGLE_ATTRIBUTES:
                if joint.get(attr) is not None:
                    joint.set(attr, fmt_vec(np.degrees([float(v) for v in
                                                        joint.get(attr).split()])))
    for element in exo_root.iter():
        if isinstance(element.tag, str) and ({"euler", "axisangle"} & set(element.attrib)):
            raise MeiiError(f"the exo's MJCF has {element.tag} with an euler/axisangle "
                            "orientation: no conversion to degrees")  # fmt: skip


def _human_assets(root, out_dir: Path, copy: bool) -> HumanMeshes:
    """Reference or copy the human's asset files (absolute after flattening)."""
    elements = [e for section in root.findall("asset") for e in section
                if isinstance(e.tag, str) and e.get("file")]  # fmt: skip
    names = [e.get("file") for e in elements]
    written, record = place_meshes(names, (), out_dir, copy, HUMAN_MESHES)
    for element in elements:
        if written[element.get("file")] is None:
            raise InputError(f"--human: {element.tag} file {element.get('file')!r}: no such "
                             "file (MuJoCo needs it)")  # fmt: skip
        element.set("file", written[element.get("file")])
    return record


def _exo_tree(exo: RobotModel, prefix: str) -> etree._Element:
    root = mjcf.to_element(exo)
    prefix_names(root, prefix)
    meshdir = root.find("compiler").get("meshdir") or ""
    for mesh in root.iter("mesh"):
        if mesh.getparent().tag == "asset" and mesh.get("file"):
            mesh.set("file", Path("exo", meshdir, mesh.get("file")).as_posix())
    return root


def _cuff(exo_bodies, equality, cuff: CuffPlacement, prefix: str) -> None:
    parent = exo_bodies[prefix + cuff.exo_body]
    name = CUFF_PREFIX + cuff.name
    body = _sub(parent, "body", name=name, childclass=COUPLING_CLASS)
    _pose_attributes(body, cuff.in_exo)
    stand_in = Inertial.stand_in()
    _sub(body, "inertial", pos="0 0 0", mass=fmt(stand_in.mass),
         diaginertia=fmt_vec(np.diag(stand_in.inertia)))  # fmt: skip
    c = cuff.cuff
    for axis, direction in zip("xyz", np.eye(3), strict=True):
        _sub(body, "joint", name=f"{name}_{axis}", type="slide", axis=fmt_vec(direction),
             limited="false", stiffness=fmt(c.translational_stiffness),
             damping=fmt(c.translational_damping), armature=fmt(CUFF_INERTIA[0]))  # fmt: skip
    _sub(body, "joint", name=f"{name}_rotation", type="ball", limited="false",
         stiffness=fmt(c.rotational_stiffness), damping=fmt(c.rotational_damping),
         armature=fmt(CUFF_INERTIA[1]))  # fmt: skip
    relpose = np.linalg.inv(cuff.in_human)  # the human body in the cuff's frame
    _sub(equality, "weld", name=name, body1=name, body2=cuff.human_body,
         relpose=fmt_vec([*relpose[:3, 3], *mjcf.quaternion(relpose[:3, :3])]))


def _joint_motion(model, joint: int, delta: float) -> np.ndarray:
    """4x4 motion of a body by its hinge or slide joint moved ``delta`` from ``qpos0``."""
    from meii_model.commands.coupling.geometry import Axis, rotation_about

    axis = np.array(model.jnt_axis[joint], float)
    if int(model.jnt_type[joint]) == 2:  # slide
        out = np.eye(4)
        out[:3, 3] = delta * axis
        return out
    return rotation_about(Axis(axis, np.array(model.jnt_pos[joint], float)), delta)


def _hold_rigid(root, human: HumanArm) -> tuple[str, ...]:
    """Remove the joints of the person held still, each body fixed where the reference pose
    puts it, with the human file's equalities among them; return the held joints that must
    stay (a fixed tendon, an actuator or a sensor uses them): they are locked instead."""
    source = human.source
    model = source.model
    welded = set(source.welded)
    held = {n for n in source.locked}
    held |= {model.joint(j).name for j in range(model.njnt)
             if model.body(int(model.jnt_bodyid[j])).name in welded}  # fmt: skip
    held |= {one for one, (two, _) in source.dependents.items() if not two or two in held}
    used = set()
    for section in ("tendon", "actuator", "sensor", "contact"):
        for holder in root.findall(section):
            for element in holder.iter():
                if isinstance(element.tag, str) and element.get("joint") in held:
                    used.add(element.get("joint"))
    remove = held - used
    values = _held_values(human)
    bodies = [b for world in root.findall("worldbody") for b in world.iter("body")]
    for index, body in enumerate(bodies, start=1):
        joints = [model.body_jntadr[index] + k for k in range(model.body_jntnum[index])]
        gone = [j for j in joints if model.joint(j).name in remove]
        if not gone:
            continue
        motion = np.eye(4)
        for j in joints:
            if j in gone and int(model.jnt_type[j]) in (2, 3):
                delta = values.get(model.joint(j).name, 0.0) - float(
                    model.qpos0[model.jnt_qposadr[j]])  # fmt: skip
                motion = motion @ _joint_motion(model, j, delta)
        if not np.allclose(motion, np.eye(4), atol=0.0):
            if body.getparent().tag == "frame":
                raise InputError(f"body {body.get('name')!r}: held away from its reference "
                                 "inside a <frame>: not supported")  # fmt: skip
            local = np.eye(4)
            local[:3, :3] = _rotation(model.body_quat[index])
            local[:3, 3] = model.body_pos[index]
            for attr in ("euler", "axisangle", "xyaxes", "zaxis", "quat", "pos"):
                body.attrib.pop(attr, None)
            _pose_attributes(body, local @ motion)
        names = {model.joint(j).name for j in gone}
        for element in list(body):
            if element.tag in ("joint", "freejoint") and (element.get("name") in names or (
                    element.tag == "freejoint" and model.joint(joints[0]).name in names)):
                body.remove(element)  # fmt: skip
    for holder in root.findall("equality"):
        for element in list(holder):
            if element.tag == "joint" and element.get("joint1") in remove and (
                    element.get("joint2") in remove or element.get("joint2") is None):
                holder.remove(element)  # fmt: skip
    return tuple(sorted(used))


def _rotation(quat) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    w, x, y, z = (float(v) for v in quat)
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def _held_values(human: HumanArm) -> dict[str, float]:
    """Every joint held still -> its value at the reference pose (dependents by the
    human file's polynomials, ``q1 - q1_0 = c0 + c1 (q2 - q2_0) + ...``)."""
    source = human.source
    model = source.model
    values = dict(source.reference)

    def zero(name):
        return float(model.qpos0[model.jnt_qposadr[model.joint(name).id]])

    for one, (two, coef) in source.dependents.items():
        d = values[two] - zero(two) if two else 0.0
        values[one] = zero(one) + sum(c * d**k for k, c in enumerate(coef))
    return values


def _holds(equality, human: HumanArm, joints: tuple[str, ...]) -> None:
    """The held joints that must stay, locked at the reference pose."""
    source = human.source
    model = source.model
    values = _held_values(human)
    for name in joints:
        address = model.jnt_qposadr[model.joint(name).id]
        offset = values[name] - float(model.qpos0[address])
        _sub(equality, "joint", name=HOLD_PREFIX + name, joint1=name,
             polycoef=fmt_vec([offset, 0, 0, 0, 0]))  # fmt: skip


def composed(human: HumanArm, exo: RobotModel, frame0: np.ndarray,
             cuffs: tuple[CuffPlacement, ...], out_dir: Path,
             copy_meshes: bool = False) -> CoupledMjcf:  # fmt: skip
    """The ``<mujoco>`` element of the coupled model, without its keyframe (module text)."""
    source = human.source
    root = etree.fromstring(etree.tostring(source.root))
    taken = _names(root)
    prefix = EXO_PREFIX
    while any(n.startswith(prefix) for n in taken):
        prefix = "_" + prefix
    exo_root = _exo_tree(exo, prefix)
    classes = _class_names(root) | _class_names(exo_root)
    human_class = _free_name(HUMAN_CLASS, classes)
    coupling_class = _free_name(COUPLING_CLASS, classes | {human_class})
    human_compiler = _merged(root, "compiler")
    exo_compiler = dict(exo_root.find("compiler").attrib)
    if human_compiler.get("angle", "degree") == "degree":
        _degrees(exo_root)
    _bake_inertials(root, source.model)
    _bake_actuators(root, source.model)
    locked = _hold_rigid(root, human)
    meshes = _human_assets(root, Path(os.path.abspath(out_dir)), copy_meshes)
    _exo_contacts(exo_root, _free_contact_bit(source.model))
    human_default = _isolate_defaults(root, root, human_class, root.findall("worldbody"))
    exo_default = _isolate_defaults(exo_root, exo_root, prefix + "main",
                                    exo_root.findall("worldbody"))  # fmt: skip
    exo_equality_default = exo_default.find("equality")
    # The compiler and the options: one of each, first.
    compiler_children = [child for c in root.findall("compiler") for child in c]
    human_option = _merged(root, "option")
    option_children = [child for o in root.findall("option") for child in o]
    for element in root.findall("compiler") + root.findall("option"):
        root.remove(element)
    compiler = etree.Element("compiler", {k: v for k, v in human_compiler.items()
                                          if k not in INERTIA_SETTINGS})  # fmt: skip
    for key in INERTIA_SETTINGS:
        if key in exo_compiler:
            compiler.set(key, exo_compiler[key])
    compiler.set("inertiafromgeom", "false")
    compiler.extend(compiler_children)
    option = etree.Element("option", human_option)
    for key, value in exo_root.find("option").attrib.items():
        if key not in EXO_OPTION_SKIP:
            option.set(key, value)
    option.set("timestep", fmt(TIMESTEP))
    option.extend(option_children)
    root.insert(0, option)
    root.insert(0, compiler)
    default = etree.Element("default")
    default.append(human_default)
    default.append(exo_default)
    coupling = _sub(default, "default", **{"class": coupling_class})
    if exo_equality_default is not None:
        _sub(coupling, "equality", **dict(exo_equality_default.attrib))
    root.insert(2, default)
    # The exo's bodies at frame 0.
    frame0_world = human.world_from_ground.copy()
    frame0_world[:3, 3] = human.world_from_ground[:3, :3] @ frame0
    holder = _sub(root.findall("worldbody")[-1], "body", name=prefix + EXO_FRAME0,
                  childclass=prefix + "main")
    _pose_attributes(holder, frame0_world)
    for child in list(exo_root.find("worldbody")):
        holder.append(child)
    for tag in ("asset", "tendon", "equality", "actuator", "contact"):
        for section in exo_root.findall(tag):
            root.append(section)
    exo_bodies = {b.get("name"): b for b in holder.iter("body")}
    equality = _sub(root, "equality")
    for cuff in cuffs:
        _cuff(exo_bodies, equality, cuff, prefix)
    _holds(equality, human, locked)
    for element in equality:
        element.set("class", coupling_class)
    for keyframe in root.findall("keyframe"):
        root.remove(keyframe)
    root.set("model", f"{human.model_name}_with_{exo.robot_name}")
    return CoupledMjcf(root, meshes, cuffs, frame0_world, prefix)


def exo_neutral(exo: RobotModel, prefix: str) -> dict[str, float]:
    """The exo's joint -> value (prefixed names) of its own ``neutral`` keyframe, read by
    compiling its MJCF (without meshes) and mapping the keyframe's qpos to joint names."""
    from meii_model.commands.coupling.human_mjcf import compile_quietly
    from meii_model.engines.mjcf_engine import without_meshes

    tree = etree.ElementTree(mjcf.to_element(exo))
    model = compile_quietly(without_meshes(tree).decode("utf-8"), "the exo's MJCF")
    key = next(i for i in range(model.nkey) if model.key(i).name == NEUTRAL_KEY)
    qpos = model.key_qpos[key]
    return {prefix + model.joint(j).name: float(qpos[model.jnt_qposadr[j]])
            for j in range(model.njnt)}  # fmt: skip


def neutral_qpos(model, human: HumanArm, exo_values: dict[str, float]) -> np.ndarray:
    """qpos of the coupled model's ``neutral`` keyframe (module text)."""
    from meii_model.errors import require

    mujoco = require("mujoco", "engines")
    qpos = np.array(model.qpos0, float)
    values = _held_values(human)
    values.update(exo_values)
    for name, value in values.items():
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if joint >= 0:  # held joints were removed
            qpos[model.jnt_qposadr[joint]] = value
    return qpos


def add_keyframe(root: etree._Element, qpos: np.ndarray) -> None:
    keyframe = _sub(root, "keyframe")
    _sub(keyframe, "key", name=NEUTRAL_KEY, qpos=fmt_vec(qpos))




def write_coupled(work: Path, target: Path, human: HumanArm, exo: RobotModel,
                  frame0: np.ndarray, cuffs: tuple[CuffPlacement, ...],
                  copy_meshes: bool) -> CoupledMjcf:  # fmt: skip
    """Write ``exo_human.xml`` (and ``human_meshes/``) into ``work``, the folder that becomes
    ``target``; the keyframe from the coupled model compiled from that file."""
    import shutil

    from meii_model.commands.coupling.human_mjcf import compile_file
    from meii_model.writers._format import xml_bytes

    coupled = composed(human, exo, frame0, cuffs, target, copy_meshes)
    if coupled.meshes.copied:
        (work / HUMAN_MESHES).mkdir()
        for src, name in coupled.meshes.copied:
            shutil.copyfile(src, work / HUMAN_MESHES / name)
    path = work / COUPLED_MJCF
    path.write_bytes(xml_bytes(coupled.root))
    model = compile_file(path, COUPLED_MJCF)
    qpos = neutral_qpos(model, human, exo_neutral(exo, coupled.exo_prefix))
    add_keyframe(coupled.root, qpos)
    path.write_bytes(xml_bytes(coupled.root))
    return coupled


def check_loads(path: Path) -> dict:
    """Load the coupled MJCF with MuJoCo and go to its ``neutral`` keyframe: a warning of
    MuJoCo's (on loading, or counted in ``mjData.warning``) is an error of this tool."""
    from meii_model.commands.coupling.human_mjcf import compile_file, equality_violation
    from meii_model.errors import require

    mujoco = require("mujoco", "engines")
    try:
        model = compile_file(path, path.name)
    except InputError as exc:
        raise MeiiError(str(exc)) from None
    data = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, NEUTRAL_KEY)
    mujoco.mj_resetDataKeyframe(model, data, key)
    mujoco.mj_forward(model, data)
    warnings = int(sum(w.number for w in data.warning))
    if warnings:
        raise MeiiError(f"{path.name}: MuJoCo counts {warnings} warnings at its neutral keyframe")
    muscles = int(np.sum(model.actuator_dyntype == int(mujoco.mjtDyn.mjDYN_MUSCLE)))
    return {"warnings": 0, "constraint_error_m": equality_violation(model, data),
            "bodies": int(model.nbody), "coordinates": int(model.njnt),
            "degrees_of_freedom": int(model.nv),
            "muscles": muscles}  # fmt: skip


__all__ = ["COUPLED_MJCF", "CoupledMjcf", "add_keyframe", "check_loads", "composed",
           "exo_neutral", "neutral_qpos", "prefix_names", "write_coupled"]  # fmt: skip
