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
  (``model.friction``). The wrist rows are defined about alpha and beta, which are joints of
  the auxiliary wrist body (``physics.wrist_body``) in the default build; with
  ``--wrist-friction rails`` they are each rail's row of ``physics.rail_friction`` as its
  damping and frictionloss, the law the .osim and the URDF carry (docs/mujoco.md).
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
from meii_model.robot.model import FrictionSpec, Inertial, RobotModel
from meii_model.writers import urdf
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
    docs/mujoco.md).

    ``timestep`` (s) and ``integrator``: MuJoCo integrates a soft constraint's damping
    explicitly, and the files hold two stiff ones: the stops' damping (B = 100 N m s/rad on
    the forearm's 0.025 kg m^2: 4000 /s) and Table 2's static friction's ramp on the wrist
    (0.109 N m / v0 on alpha's 0.002 kg m^2: 5400 /s). RK4 at 0.25 ms keeps both well inside
    its stability bound (2.8 / dt = 11000 /s) and follows OpenSim's drop within 0.5 mm; at
    0.5 ms it is at the bound, and a 2 ms step diverges. ``solimp`` of the closures, the
    locks and the weld, at the stiffest time constant the step allows (two timesteps,
    ``refsafe``): impedance 0.9999. ``iterations`` of the Newton solver.

    ``impedance``: the stops and the dry friction are MuJoCo's soft limits and frictionloss
    in direct form (``solref = (-k, -b)``), whose force is ``k r / ((1 - d) a0)`` and
    ``b v / ((1 - d) a0)`` with d this impedance and a0 the joint's inverse inertia at
    qpos0 (``dof_invweight0``), plus ``d / ((1 - d) a0)`` times the joint's acceleration: at
    d = 0.001 that added inertia is 0.1% of a0's inertia, and k, b are set from a0 so that the
    force is the model's (:func:`limit_solref`, :func:`friction_solref`).
    """

    timestep: float = 0.00025
    integrator: str = "RK4"
    solimp: tuple[float, float, float] = (0.9999, 0.9999, 0.0001)
    iterations: int = 50
    impedance: float = 0.001

    @property
    def stiff_solref(self) -> tuple[float, float]:
        """(2 timesteps, critical damping): the stiffest soft constraint the step allows."""
        return (2 * self.timestep, 1.0)

    @property
    def direct_solimp(self) -> tuple[float, float, float, float, float]:
        """A constant impedance d (``solimp = d d width 0.5 2``) for the direct-form rows."""
        return (self.impedance, self.impedance, 0.001, 0.5, 2.0)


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
# The tree MuJoCo compiles: what its soft constraints are scaled by.


def tree(model: RobotModel, wrist: physics.WristBody | None):
    """(joints, masses) of the file's body tree: the model's joints (and the wrist body's),
    every inertial as written (the stand-in on a massless moving body, the ring's remainder
    and the wrist body's share with the wrist body)."""
    joints = list(model.joints) + list(wrist.joints if wrist else ())
    moving = {j.child for j in model.joints if j.kind != FIXED}
    masses = []
    for body in model.bodies:
        inertial = body.inertial
        if wrist is not None and body.name == wrist.ring:
            inertial = wrist.ring_inertial
        if inertial is None and body.name in moving:
            inertial = Inertial.stand_in()
        if inertial is not None:
            masses.append((body.name, inertial))
    if wrist is not None:
        masses.append((wrist.name, wrist.inertial))
    return joints, masses


def inverse_weights(model: RobotModel, wrist: physics.WristBody | None) -> dict[str, float]:
    """Joint -> MuJoCo's ``dof_invweight0``: the diagonal of M^-1 of the file's tree at
    qpos0 (every joint at 0), which MuJoCo scales a limit's and a frictionloss's softness by
    (``R = (1 - d) / d dof_invweight0``; tests/writers/test_mjcf.py compares with MuJoCo's)."""
    from meii_model.dynamics.open_tree import tree_dynamics, tree_poses

    joints, masses = tree(model, wrist)
    names = [j.coordinate for j in joints if j.coordinate is not None]
    index = {name: k for k, name in enumerate(names)}
    mass, _ = tree_dynamics(joints, masses, tree_poses(joints, {}, 1), index)
    diagonal = np.diag(np.linalg.inv(mass[0]))
    return {name: float(diagonal[k]) for name, k in index.items()}


def limit_solref(stop: physics.HardStop, weight: float, sim: Simulation) -> tuple[float, float]:
    """``solreflimit`` (direct form) that makes MuJoCo's limit the stop's spring-damper:
    ``(-K (1 - d) a0, -B (1 - d) a0)``, a0 the joint's ``dof_invweight0``."""
    scale = (1.0 - sim.impedance) * weight
    return (-stop.stiffness * scale, -stop.damping * scale)


def friction_solref(row: FrictionSpec, weight: float, sim: Simulation) -> tuple[float, float]:
    """``solreffriction`` (direct form) that makes MuJoCo's frictionloss the static term
    ``s sat(v / v0)``: a viscous ramp of slope s / v0 up to s, ``(0, -(s / v0) (1 - d) a0)``."""
    return (0.0, -row.static / row.smoothing_velocity * (1.0 - sim.impedance) * weight)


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


def joint_friction(model: RobotModel, exact: bool) -> dict[str, FrictionSpec]:
    """Joint -> the friction row MuJoCo's ``damping`` and ``frictionloss`` carry on it: the
    elbow and forearm rows; the wrist rows on ``wrist_alpha``, ``wrist_beta`` (``exact``) or
    else each rail's row of ``physics.rail_friction``."""
    rows = {row.variable: row for row in physics.coordinate_friction(model)}
    wrist_rows = physics.wrist_body(model).friction if exact else physics.rail_friction(model)
    rows.update({row.variable: row for row in wrist_rows})
    return rows


@dataclass(frozen=True)
class _JointPhysics:
    """What the file's joints carry beyond their axes: the friction rows, the stops, and
    the inverse weights their direct-form soft constraints are scaled by."""

    friction: dict
    stops: dict
    weights: dict
    sim: Simulation


def _joint_element(name: str, kind: str, axis, lower: float, upper: float,
                   physics_: _JointPhysics) -> etree._Element:  # fmt: skip
    el = etree.Element("joint", name=name, type=JOINT_TYPE[kind], axis=fmt_vec(axis))
    el.set("range", fmt_vec([lower, upper]))
    stop = physics_.stops.get(name)
    el.set("limited", "true" if stop is not None else "false")
    sim = physics_.sim
    if stop is not None:
        el.set("solreflimit", fmt_vec(limit_solref(stop, physics_.weights[name], sim)))
        el.set("solimplimit", fmt_vec(sim.direct_solimp))
    row = physics_.friction.get(name)
    if row is not None:
        if row.viscous:
            el.set("damping", fmt(row.viscous))
        el.set("frictionloss", fmt(row.static))
        el.set("solreffriction", fmt_vec(friction_solref(row, physics_.weights[name], sim)))
        el.set("solimpfriction", fmt_vec(sim.direct_solimp))
    return el


def _body_element(model: RobotModel, name: str, joint, physics_: _JointPhysics,
                  inertial: Inertial | None) -> etree._Element:  # fmt: skip
    body = model.body(name)
    el = etree.Element("body", name=name)
    _pose(el, joint.origin)
    if inertial is None and joint.kind != FIXED:
        inertial = Inertial.stand_in()
    if inertial is not None:
        el.append(_inertial(inertial))
    if joint.kind != FIXED:
        c = model.coordinate(joint.coordinate)
        el.append(_joint_element(joint.name, joint.kind, joint.axis, c.lower, c.upper,
                                 physics_))  # fmt: skip
    if body.mesh is not None:
        etree.SubElement(el, "geom", mesh=_mesh_name(body.mesh), attrib={"class": VISUAL})
    if body.collision_mesh is not None:
        etree.SubElement(el, "geom", mesh=_mesh_name(body.collision_mesh),
                         attrib={"class": COLLISION})  # fmt: skip
    return el


#: The weld's sites: bearing 1 on the ring, and the same point on the wrist body (away from
#: both origins: MuJoCo treats a site within 1e-6 m of its body's origin as at the origin).
RING_WELD_SITE = "wrist_ring_b1"
WRIST_WELD_SITE = "wrist_rps_b1"


def _wrist_element(wrist: physics.WristBody, physics_: _JointPhysics,
                   bearing1: np.ndarray) -> etree._Element:  # fmt: skip
    """The auxiliary wrist body: its six joints in one body (MuJoCo composes them in order,
    ``Trans(xc, yc, zc) R_Y(alpha) R_Z(beta) R_X(gamma)``), at frame 5's origin."""
    el = etree.Element("body", name=wrist.name, pos="0 0 0")
    el.append(_inertial(wrist.inertial))
    specs = {c.name: c for c in wrist.coordinates}
    for joint in wrist.joints:
        c = specs[joint.coordinate]
        el.append(_joint_element(joint.name, joint.kind, joint.axis, c.lower, c.upper,
                                 physics_))  # fmt: skip
    etree.SubElement(el, "site", name=WRIST_WELD_SITE, pos=fmt_vec(bearing1 - wrist.centre))
    return el


def _sites(model: RobotModel) -> dict[str, list[tuple[str, np.ndarray]]]:
    out: dict[str, list[tuple[str, np.ndarray]]] = {}
    for c in model.closures:
        out.setdefault(c.body_1, []).append((c.frame_1, c.point_1))
        out.setdefault(c.body_2, []).append((c.frame_2, c.point_2))
    return out


def _bearing1(model: RobotModel) -> np.ndarray:
    """Bearing 1 (frame 12's origin) in frame 13."""
    mount = model.joint("wrist_ring_mount").origin
    return -(mount[:3, :3] * mount[:3, 3][:, None]).sum(axis=0)


def _worldbody(model: RobotModel, options: WriteOptions, wrist: physics.WristBody | None,
               physics_: _JointPhysics) -> etree._Element:  # fmt: skip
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
    bearing1 = _bearing1(model)
    if wrist is not None:
        sites.setdefault(wrist.ring, []).append((RING_WELD_SITE, bearing1))

    def visit(link: str, el: etree._Element) -> None:
        for name, point in sites.get(link, ()):
            etree.SubElement(el, "site", name=name, pos=fmt_vec(point))
        for joint in children.get(link, ()):
            inertial = model.body(joint.child).inertial
            if wrist is not None and joint.child == wrist.ring:
                inertial = wrist.ring_inertial
            child = _body_element(model, joint.child, joint, physics_, inertial)
            el.append(child)
            visit(joint.child, child)
        if wrist is not None and link == wrist.parent:  # last: its qpos after q1..q18's
            el.append(_wrist_element(wrist, physics_, bearing1))

    visit(model.root, parent)
    return world


def _joint_physics(model: RobotModel, wrist: physics.WristBody | None,
                   sim: Simulation) -> _JointPhysics:  # fmt: skip
    return _JointPhysics(
        friction=joint_friction(model, wrist is not None),
        stops={stop.coordinate: stop for stop in physics.hard_stops(model)},
        weights=inverse_weights(model, wrist), sim=sim,
    )  # fmt: skip


def lock_name(coordinate: str) -> str:
    return f"{coordinate}_lock"


def _equality(model: RobotModel, wrist: physics.WristBody | None) -> etree._Element:
    eq = etree.Element("equality")
    for c in model.closures:
        etree.SubElement(eq, "connect", name=c.name, site1=c.frame_1, site2=c.frame_2)
    if wrist is not None:
        etree.SubElement(eq, "weld", name=wrist.weld, site1=WRIST_WELD_SITE,
                         site2=RING_WELD_SITE)  # fmt: skip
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
    """Every pair of the exo's bodies that carry collision geometry: the robot's own parts
    never touch within its travel (its stops hold it), and their convex hulls overlap where
    the real parts pass through each other's openings (docs/mujoco.md); contacts with
    anything else (a person, the world) stay on."""
    bodies = [b.name for b in model.bodies if b.collision_mesh is not None]
    return [(a, b) for i, a in enumerate(bodies) for b in bodies[i + 1:]]


def _contact(model: RobotModel) -> etree._Element:
    contact = etree.Element("contact")
    for a, b in excluded_pairs(model):
        etree.SubElement(contact, "exclude", body1=a, body2=b)
    return contact


def qpos_coordinates(model: RobotModel, exact: bool = True) -> tuple[str, ...]:
    """The file's joints in qpos (and dof) order: the tree depth first, q1..q18 first and
    then (``exact``) the auxiliary wrist coordinates, the last child of frame 5's body."""
    extra = physics.WRIST_COORDINATES if exact else ()
    return tuple(model.depth_first_coordinates) + extra


def neutral_qpos(model: RobotModel, exact: bool = True) -> np.ndarray:
    """The ``neutral`` keyframe's qpos: ``model.default_q`` in MuJoCo's order, then the
    auxiliary coordinates at the RPS variables of that pose (their defaults)."""
    index = {c.name: i for i, c in enumerate(model.coordinates)}
    values = [model.default_q[index[name]] for name in model.depth_first_coordinates]
    if exact:
        values += [c.default for c in physics.wrist_body(model).coordinates]
    return np.array(values)


def _keyframe(model: RobotModel, exact: bool) -> etree._Element:
    keyframe = etree.Element("keyframe")
    etree.SubElement(keyframe, "key", name=NEUTRAL_KEY,
                     qpos=fmt_vec(neutral_qpos(model, exact)))  # fmt: skip
    return keyframe


def to_element(
    model: RobotModel, options: WriteOptions | None = None, sim: Simulation = SIMULATION
) -> etree._Element:
    """The ``<mujoco>`` element; the leading comment is its preceding sibling."""
    options = options or WriteOptions()
    wrist = physics.wrist_body(model) if options.exact_wrist_friction else None
    root = etree.Element("mujoco", model=model.robot_name)
    root.append(_compiler(options))
    root.append(_option(options, sim))
    root.append(_defaults(sim))
    root.append(_assets(model))
    root.append(_worldbody(model, options, wrist, _joint_physics(model, wrist, sim)))
    root.append(_equality(model, wrist))
    root.append(_actuators(model))
    root.append(_contact(model))
    root.append(_keyframe(model, wrist is not None))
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
    "FILENAME", "NEUTRAL_KEY", "RING_WELD_SITE", "SIMULATION", "Simulation", "WRIST_WELD_SITE",
    "excluded_pairs", "friction_solref", "inverse_weights", "joint_friction", "limit_solref",
    "lock_name", "motor_name", "neutral_qpos", "qpos_coordinates", "quaternion",
    "to_bytes", "to_element", "tree", "write",
]  # fmt: skip
