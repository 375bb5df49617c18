"""MJCF writer: the robot as a MuJoCo model, ``meii_exo.xml``, with the wrist's loops closed.

Everything comes from :class:`meii_model.robot.model.RobotModel`; this module only translates:

- one ``<body>`` per body, nested as the joint tree, named as the URDF's links; frame 0 is
  MuJoCo's world body (``world``), or with ``--up z`` the static body ``world_y_up`` turned
  by R_X(90 deg) under a +z-up world. Each joint sits at its child body's origin (the
  model's ``parent_child T = origin @ motion``: the body's ``pos``/``quat`` are the origin).
- inertials exactly as the model holds them (``fullinertia`` about the COM); a massless
  moving body gets the stand-in :meth:`meii_model.robot.model.Inertial.stand_in` (MuJoCo refuses a
  moving body without mass).
- the two loop closures as ``<equality><connect>`` between two sites (``rail<i>_tip`` on the
  rail, ``wrist_ring_b<i>`` on the ring), named as the model's closures. The third bearing
  (rail 1's) is the tree itself: the ring hangs from rail 1 through q15-q17.
- the passive coordinates locked at the subject's settings by ``<equality><joint>`` with
  ``polycoef = (value, 0, 0, 0, 0)`` (docs/mujoco.md says why not fixed joints or ranges).
- joint ranges on every joint, ``limited`` on the five actuated ones: they are the robot's
  stops (hardware facts); damping and frictionloss of the elbow and the forearm from Table 2
  (``model.friction``). The wrist rows are defined about alpha and beta, which are not
  joints: their viscous part is carried by two fixed tendons whose coefficients are the
  velocity map d(alpha, beta)/d(l1, l2, l3) at the reference pose of ``physics`` (the level
  wrist, rails at 0.12 m: the tendon's rate is alpha_dot there, so its damping is the row's
  about alpha, as the .osim's bushing); their static part as a frictionloss on each rail, the
  sum of ``physics.rail_friction``'s static terms, the per-rail equivalent the .osim and the
  URDF carry (docs/mujoco.md: the differences, measured).
- a motor per actuated joint, ``ctrlrange`` and ``forcerange`` +-effort (hardware facts).
- gravity along -y of frame 0; a ``neutral`` keyframe (the subject's settings and the neutral
  pose, loops closed); contact exclusions: the SRDF's disabled pairs between bodies.
- the solver options and timestep of :data:`SIMULATION` (measured, docs/mujoco.md).

Numbers are the writers' shortest round-trip repr (``mj_saveLastXML`` would keep 6 digits
and open the loops by 5e-7 m). Meshes are found through ``meshdir`` beside the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.kinematics.serial import ACTUATED, FIXED, PASSIVE, PRISMATIC, REVOLUTE
from meii_model.params import GRAVITY
from meii_model.robot import physics
from meii_model.robot.model import Inertial, RobotModel
from meii_model.writers import srdf, urdf
from meii_model.writers._format import (
    Z_UP_FRAME0,
    Z_UP_ROTATION,
    WriteOptions,
    fmt,
    fmt_vec,
    write_file,
    xml_bytes,
)

FILENAME = "meii_exo.xml"
USES_MESHES = True
NEUTRAL_KEY = "neutral"
JOINT_TYPE = {REVOLUTE: "hinge", PRISMATIC: "slide"}
RAILS = physics.RAILS
#: Geom classes: visual meshes never collide; collision hulls do (group 3, hidden by default).
VISUAL, COLLISION = "visual", "collision"


@dataclass(frozen=True)
class Simulation:
    """Solver options and timestep, chosen by measurement (benchmarks/bench_mjcf.py,
    docs/mujoco.md): the cheapest settings whose 1 s passive drop from neutral keeps every
    loop gap within 1e-5 m / 1.5 on both arms, for the default subject, examples/subject.toml
    and extreme passive settings (measured 3.4e-6 m at worst, RK4 at 2 ms).

    ``timestep`` (s) and ``integrator``: the gap is a discretisation error, largest when the
    elbow lands on its stop, and RK4 at 2 ms holds it as low as Euler at 0.5 ms (3.4e-6 m on
    examples/subject.toml) for 60% of its wall time; the closures and the locks are soft
    constraints whose time constant MuJoCo bounds below by two timesteps (``refsafe``): they
    get that bound, the stiffest the step allows; ``solimp`` impedance 0.9999 (at 0.99 a
    loaded loop rests open by 1.6e-6 m and the worst gap is 3.5x larger); ``iterations`` of
    the Newton solver.
    """

    timestep: float = 0.002
    integrator: str = "RK4"
    solimp: tuple[float, float, float] = (0.9999, 0.9999, 0.0001)
    iterations: int = 50
    #: Joint limits (the stops): MuJoCo's default time constant is 0.02 s; 0.005 s keeps a
    #: fall onto a stop within 1 mm / 1 deg of it.
    limit_solref: tuple[float, float] = (0.005, 1.0)
    #: Dry friction (frictionloss) is a soft constraint too, which lets a loaded joint creep
    #: (at MuJoCo's defaults the wrist creeps 10 mm/s under its own weight): two timesteps
    #: and impedance 0.99 make it hold as Table 2's static friction does.
    friction_solimp: tuple[float, float, float] = (0.99, 0.99, 0.001)

    @property
    def stiff_solref(self) -> tuple[float, float]:
        """(2 timesteps, critical damping): the stiffest soft constraint the step allows."""
        return (2 * self.timestep, 1.0)


SIMULATION = Simulation()


# --------------------------------------------------------------------------------------
# Numbers.


def quaternion(rot: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of a rotation matrix, w >= 0 (Shepperd's method: no lost digits near
    any angle)."""
    m = np.asarray(rot, dtype=float)
    trace = np.trace(m)
    candidates = [trace, m[0, 0], m[1, 1], m[2, 2]]
    k = int(np.argmax(candidates))
    if k == 0:
        w = np.sqrt(1.0 + trace) / 2
        q = [w, (m[2, 1] - m[1, 2]) / (4 * w), (m[0, 2] - m[2, 0]) / (4 * w),
             (m[1, 0] - m[0, 1]) / (4 * w)]  # fmt: skip
    else:
        i = k - 1
        j, k = (i + 1) % 3, (i + 2) % 3
        v = np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k]) / 2
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (m[k, j] - m[j, k]) / (4 * v)
        q[1 + i] = v
        q[1 + j] = (m[j, i] + m[i, j]) / (4 * v)
        q[1 + k] = (m[k, i] + m[i, k]) / (4 * v)
    q = np.array(q)
    return -q if q[0] < 0 else q


def _pose(el: etree._Element, transform: np.ndarray) -> None:
    el.set("pos", fmt_vec(transform[:3, 3]))
    if not np.array_equal(transform[:3, :3], np.eye(3)):
        el.set("quat", fmt_vec(quaternion(transform[:3, :3])))


def _mesh_name(filename: str) -> str:
    return filename.removesuffix(".stl")


# --------------------------------------------------------------------------------------
# The wrist's friction on the rails.


def wrist_friction_map(model: RobotModel) -> dict[str, np.ndarray]:
    """alpha, beta -> d(alpha)/d(l1, l2, l3) (3,) at ``physics``' reference pose: the rows of
    the velocity map rho* (Eq. 12) with the rails given (``physics.wrist_jacobian``). A fixed
    tendon with these coefficients has the length rate alpha_dot (beta_dot) there."""
    rows = physics.rps_friction(model)
    return {f.variable: row for f, row in zip(rows, physics.wrist_jacobian(model), strict=True)}


def tendon_name(direction: str) -> str:
    return f"{direction}_friction"


# --------------------------------------------------------------------------------------
# Elements.


def _compiler(options: WriteOptions) -> etree._Element:
    return etree.Element("compiler", angle="radian", meshdir=options.mesh_dir,
                         autolimits="false", inertiafromgeom="false")  # fmt: skip


def _option(options: WriteOptions, sim: Simulation) -> etree._Element:
    gravity = np.asarray(GRAVITY, dtype=float)
    if options.up == "z":
        gravity = Z_UP_ROTATION @ gravity
    return etree.Element(
        "option", timestep=fmt(sim.timestep), gravity=fmt_vec(gravity),
        integrator=sim.integrator, iterations=str(sim.iterations),
    )  # fmt: skip


def _defaults(sim: Simulation) -> etree._Element:
    default = etree.Element("default")
    etree.SubElement(default, "joint", solreflimit=fmt_vec(sim.limit_solref),
                     solreffriction=fmt_vec(sim.stiff_solref),
                     solimpfriction=fmt_vec(sim.friction_solimp))  # fmt: skip
    etree.SubElement(default, "tendon", solreffriction=fmt_vec(sim.stiff_solref),
                     solimpfriction=fmt_vec(sim.friction_solimp))  # fmt: skip
    etree.SubElement(default, "equality", solref=fmt_vec(sim.stiff_solref),
                     solimp=fmt_vec(sim.solimp))  # fmt: skip
    visual = etree.SubElement(default, "default", attrib={"class": VISUAL})
    etree.SubElement(visual, "geom", type="mesh", contype="0", conaffinity="0", group="2")
    collision = etree.SubElement(default, "default", attrib={"class": COLLISION})
    etree.SubElement(collision, "geom", type="mesh", group="3")
    return default


def _assets(model: RobotModel) -> etree._Element:
    asset = etree.Element("asset")
    for body in model.bodies:
        for filename in (body.mesh, body.collision_mesh):
            if filename is not None:
                etree.SubElement(asset, "mesh", name=_mesh_name(filename), file=filename)
    return asset


def _inertial(inertial: Inertial) -> etree._Element:
    i = inertial.inertia
    return etree.Element(
        "inertial", pos=fmt_vec(inertial.com), mass=fmt(inertial.mass),
        fullinertia=fmt_vec([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]),
    )  # fmt: skip


def rail_static_friction(model: RobotModel) -> dict[str, float]:
    """Rail name -> the static friction (N) of Table 2's wrist rows on it: the sum of
    ``physics.rail_friction``'s static terms, ``sum_rows s_row |d(row)/d(l_i)|`` (exact for
    one rail moving alone at the reference pose)."""
    return {rail.coordinate: float(sum(rail.static)) for rail in physics.rail_friction(model)}


def _joint(joint, coordinate, rail_static: dict[str, float]) -> etree._Element:
    el = etree.Element("joint", name=joint.name, type=JOINT_TYPE[joint.kind],
                       axis=fmt_vec(joint.axis))  # fmt: skip
    el.set("range", fmt_vec([coordinate.lower, coordinate.upper]))
    el.set("limited", "true" if coordinate.role == ACTUATED else "false")
    if coordinate.damping:
        el.set("damping", fmt(coordinate.damping))
    friction = coordinate.friction + rail_static.get(coordinate.name, 0.0)
    if friction:
        el.set("frictionloss", fmt(friction))
    return el


def _body_element(model: RobotModel, name: str, joint, rail_static) -> etree._Element:
    body = model.body(name)
    el = etree.Element("body", name=name)
    _pose(el, joint.origin)
    inertial = body.inertial
    if inertial is None and joint.kind != FIXED:
        inertial = Inertial.stand_in()
    if inertial is not None:
        el.append(_inertial(inertial))
    if joint.kind != FIXED:
        coordinate = model.coordinate(joint.coordinate)
        el.append(_joint(joint, coordinate, rail_static))
    if body.mesh is not None:
        etree.SubElement(el, "geom", mesh=_mesh_name(body.mesh), attrib={"class": VISUAL})
    if body.collision_mesh is not None:
        etree.SubElement(el, "geom", mesh=_mesh_name(body.collision_mesh),
                         attrib={"class": COLLISION})  # fmt: skip
    return el


def _sites(model: RobotModel) -> dict[str, list[tuple[str, np.ndarray]]]:
    out: dict[str, list[tuple[str, np.ndarray]]] = {}
    for c in model.closures:
        out.setdefault(c.body_1, []).append((c.frame_1, c.point_1))
        out.setdefault(c.body_2, []).append((c.frame_2, c.point_2))
    return out


def _worldbody(model: RobotModel, options: WriteOptions) -> etree._Element:
    world = etree.Element("worldbody")
    parent = world
    if options.up == "z":
        turn = np.eye(4)
        turn[:3, :3] = Z_UP_ROTATION
        parent = etree.SubElement(world, "body", name=Z_UP_FRAME0)
        _pose(parent, turn)
    children: dict[str, list] = {}
    for joint in model.joints:
        children.setdefault(joint.parent, []).append(joint)
    sites = _sites(model)
    rail_static = rail_static_friction(model)

    def visit(link: str, el: etree._Element) -> None:
        for name, point in sites.get(link, ()):
            etree.SubElement(el, "site", name=name, pos=fmt_vec(point))
        for joint in children.get(link, ()):
            child = _body_element(model, joint.child, joint, rail_static)
            el.append(child)
            visit(joint.child, child)

    visit(model.root, parent)
    return world


def _tendons(model: RobotModel) -> etree._Element | None:
    rows = wrist_friction_map(model)
    tendon = etree.Element("tendon")
    for spec in model.friction:
        if spec.variable not in rows:
            continue  # elbow and forearm: the joint's own damping and frictionloss
        fixed = etree.SubElement(tendon, "fixed", name=tendon_name(spec.direction),
                                 damping=fmt(spec.viscous))
        for rail, coef in zip(RAILS, rows[spec.variable], strict=True):
            etree.SubElement(fixed, "joint", joint=rail, coef=fmt(coef))
    return tendon if len(tendon) else None


def lock_name(coordinate: str) -> str:
    return f"{coordinate}_lock"


def _equality(model: RobotModel) -> etree._Element:
    eq = etree.Element("equality")
    for c in model.closures:
        etree.SubElement(eq, "connect", name=c.name, site1=c.frame_1, site2=c.frame_2)
    for c in model.coordinates:
        if c.role == PASSIVE:
            etree.SubElement(eq, "joint", name=lock_name(c.name), joint1=c.name,
                             polycoef=fmt_vec([c.default, 0, 0, 0, 0]))  # fmt: skip
    return eq


def motor_name(coordinate: str) -> str:
    return f"{coordinate}_motor"


def _actuators(model: RobotModel) -> etree._Element:
    actuator = etree.Element("actuator")
    for c in model.coordinates:
        if c.role == ACTUATED:
            limits = fmt_vec([-c.effort, c.effort])
            etree.SubElement(actuator, "motor", name=motor_name(c.name), joint=c.name,
                             gear="1", ctrllimited="true", ctrlrange=limits,
                             forcelimited="true", forcerange=limits)  # fmt: skip
    return actuator


def excluded_pairs(model: RobotModel) -> list[tuple[str, str]]:
    """The SRDF's disabled collision pairs between bodies (the closure frames are sites)."""
    bodies = {b.name for b in model.bodies}
    pairs = srdf.adjacent_pairs(model) + list(model.designed_contacts)
    out, seen = [], set()
    for a, b in pairs:
        key = frozenset((a, b))
        if a in bodies and b in bodies and key not in seen:
            seen.add(key)
            out.append((a, b))
    return out


def _contact(model: RobotModel) -> etree._Element:
    contact = etree.Element("contact")
    for a, b in excluded_pairs(model):
        etree.SubElement(contact, "exclude", body1=a, body2=b)
    return contact


def neutral_qpos(model: RobotModel) -> np.ndarray:
    """The ``neutral`` keyframe's qpos: ``model.default_q`` in MuJoCo's order."""
    index = {c.name: i for i, c in enumerate(model.coordinates)}
    return np.array([model.default_q[index[name]] for name in model.depth_first_coordinates])


def _keyframe(model: RobotModel) -> etree._Element:
    keyframe = etree.Element("keyframe")
    etree.SubElement(keyframe, "key", name=NEUTRAL_KEY, qpos=fmt_vec(neutral_qpos(model)))
    return keyframe


def to_element(
    model: RobotModel, options: WriteOptions | None = None, sim: Simulation = SIMULATION
) -> etree._Element:
    """The ``<mujoco>`` element; the leading comment is its preceding sibling."""
    options = options or WriteOptions()
    root = etree.Element("mujoco", model=model.robot_name)
    root.append(_compiler(options))
    root.append(_option(options, sim))
    root.append(_defaults(sim))
    root.append(_assets(model))
    root.append(_worldbody(model, options))
    tendon = _tendons(model)
    if tendon is not None:
        root.append(tendon)
    root.append(_equality(model))
    root.append(_actuators(model))
    root.append(_contact(model))
    root.append(_keyframe(model))
    root.addprevious(etree.Comment(urdf.header_text(model, "MJCF (MuJoCo)")))
    return root


def to_bytes(model: RobotModel, options: WriteOptions | None = None,
             sim: Simulation = SIMULATION) -> bytes:  # fmt: skip
    """The file's bytes: the same model and options always give the same bytes."""
    return xml_bytes(to_element(model, options, sim))


def write(model: RobotModel, out_dir: Path, options: WriteOptions | None = None) -> list[Path]:
    """Write ``meii_exo.xml`` into ``out_dir`` (created if needed)."""
    return write_file(out_dir, FILENAME, to_bytes(model, options))


__all__ = [
    "FILENAME", "NEUTRAL_KEY", "SIMULATION", "Simulation", "excluded_pairs", "lock_name",
    "motor_name", "neutral_qpos", "quaternion", "rail_static_friction", "tendon_name",
    "to_bytes", "to_element", "wrist_friction_map", "write",
]  # fmt: skip
