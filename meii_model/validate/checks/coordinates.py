"""Coordinate names, types, limits, defaults and roles agree across files and the manifest.

The expected values are the model rebuilt from the manifest's arm and subject
(:func:`meii_model.robot.model.build_model`: hardware limits, the subject's settings, the neutral
pose solved). Per file:

- manifest.json: every coordinate's q index, type, role, lock, range, default, effort,
  velocity, damping, friction and format names; the frames' link/body names; the closures;
  the robot name, mirror plane and every Table 5 value, the derived ones (alpha5', alpha5'',
  alpha13', alpha13'': the base angle -+ 2 pi / 3) recomputed from the paper's base values;
- URDF and the expanded xacro: one joint per coordinate with its type, ``<limit>`` and
  ``<dynamics>``, and no other movable joint; the xacro's passive arguments and the
  manifest's ``xacro_args``;
- SRDF: the group's joints, the ``subject_neutral`` group_state (every default) and the
  passive joints;
- .osim (XML and OpenSim's API): every Coordinate's motion type, range, default, lock and
  whether the assembler may move it; the actuators' optimal force and control bounds, the
  friction forces and the stops (``robot.physics``); with the auxiliary wrist body, its six
  coordinates (and the manifest's ``auxiliary_coordinates``, ``wrist_body``) and its weld.

Numbers are compared exactly (``COORDINATE_VALUES`` = 0).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

from lxml import etree

from meii_model.kinematics.serial import DEPENDENT, PASSIVE, PRISMATIC, REVOLUTE
from meii_model.params import DEFAULT, KinematicParams
from meii_model.robot import physics
from meii_model.robot.model import ACTUATED, RobotModel
from meii_model.validate import tolerances
from meii_model.validate.context import Context
from meii_model.validate.report import CheckResult, Failure, count_check
from meii_model.writers import osim as osim_writer
from meii_model.writers._format import WriteOptions, fmt
from meii_model.writers.manifest import TABLE5, frame_key

GROUP = "coordinates"
#: OpenSim's Coordinate::MotionType.
OSIM_MOTION = {REVOLUTE: 1, PRISMATIC: 2}
#: Table 5's angles around the rings, derived from a base angle: key -> (base, offset).
DERIVED_TABLE5 = {
    f"{base}_{suffix}": (base, sign * 2.0 * math.pi / 3.0)
    for base in ("alpha5", "alpha13")
    for suffix, sign in (("prime", -1.0), ("double_prime", 1.0))
}


def table5_expected(kin: KinematicParams = DEFAULT.kin) -> dict[str, float]:
    """Every key of the manifest's ``parameters.table5`` and its value: the paper's values,
    and the derived angles (:data:`DERIVED_TABLE5`) computed here from the base ones."""
    out = {key: float(getattr(kin, attribute)) for key, (attribute, _) in TABLE5.items()}
    out.update({key: out[base] + offset for key, (base, offset) in DERIVED_TABLE5.items()})
    return out


def _same(value, expected) -> bool:
    if isinstance(expected, float):
        try:
            value = float(value)
        except (TypeError, ValueError):
            return False
        return abs(value - expected) <= tolerances.COORDINATE_VALUES * abs(expected)
    return value == expected


class Findings:
    """Collects the mismatches of one file."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.failures: list[Failure] = []
        self.compared = 0

    def expect(self, element: str, what: str, value, expected, source: str = "") -> None:
        self.compared += 1
        if not _same(value, expected):
            where = f" ({source})" if source else ""
            self.fail(element, f"{what} = {value!r}; expected {expected!r}{where}")

    def fail(self, element: str, text: str) -> None:
        self.failures.append(Failure(self.file, element, f"{self.file}: {element}: {text}"))

    def result(self, name: str) -> CheckResult:
        return count_check(name, GROUP, "mismatches", self.failures, {"compared": self.compared})


# --------------------------------------------------------------------------------------
# manifest.json


def check_manifest(ctx: Context, model: RobotModel) -> Findings:
    found = Findings("manifest.json")
    manifest = ctx.manifest
    found.expect("robot", "robot_name", manifest.get("robot_name"), model.robot_name)
    found.expect(
        "robot",
        "mirror_plane_normal",
        [float(v) for v in manifest.get("mirror_plane_normal", [])],
        list(model.mirror_plane_normal),
    )
    entries = {c.get("name"): c for c in manifest.get("coordinates", [])}
    for extra in sorted(set(entries) - {c.name for c in model.coordinates}):
        found.fail(f"coordinate {extra}", "not a coordinate of the model (Table 6)")
    for spec in model.coordinates:
        element = f"coordinate {spec.name}"
        entry = entries.get(spec.name)
        if entry is None:
            found.fail(element, f"missing (q{spec.q})")
            continue
        expected = {
            "q": spec.q, "type": spec.kind, "role": spec.role, "locked": spec.locked,
            "default": spec.default, "effort": spec.effort, "velocity": spec.velocity,
            "damping": spec.damping, "friction": spec.friction, "urdf_joint": spec.name,
            "osim_coordinate": spec.name,
        }  # fmt: skip
        for key, want in expected.items():
            found.expect(element, key, entry.get(key), want)
        rng = entry.get("range") or [None, None]
        found.expect(element, "range lower", rng[0], spec.lower)
        found.expect(element, "range upper", rng[-1], spec.upper)
    for label, body in model.frame_bodies.items():
        entry = manifest.get("frames", {}).get(frame_key(label), {})
        ground = label == "0"
        frame0 = WriteOptions(up=str(manifest.get("up", "y"))).frame0_link()
        for key in ("urdf_link", "mjcf_body"):
            found.expect(f"frame {frame_key(label)}", key, entry.get(key),
                         frame0 if ground else body)  # fmt: skip
        found.expect(f"frame {frame_key(label)}", "osim_body", entry.get("osim_body"),
                     "ground" if ground else body)  # fmt: skip
    closures = {c.get("name"): c for c in manifest.get("closures", [])}
    for closure in model.closures:
        entry = closures.get(closure.name, {})
        element = f"closure {closure.name}"
        found.expect(element, "bodies", entry.get("bodies"), [closure.body_1, closure.body_2])
        found.expect(element, "urdf_links", entry.get("urdf_links"),
                     [closure.frame_1, closure.frame_2])  # fmt: skip
        found.expect(element, "osim_constraint", entry.get("osim_constraint"), closure.name)
    check_manifest_wrist(ctx, model, found)
    table5 = manifest.get("parameters", {}).get("table5", {})
    expected_table5 = table5_expected()
    for key in sorted(set(table5) - set(expected_table5)):
        found.fail(f"parameter {key}", "not a parameter of Table 5")
    for key, want in expected_table5.items():
        entry = table5.get(key)
        if not isinstance(entry, dict):
            found.fail(f"parameter {key}", "missing")
            continue
        source = "paper Table 5"
        if key in DERIVED_TABLE5:
            base, offset = DERIVED_TABLE5[key]
            source += f", {base} {'-' if offset < 0 else '+'} 2 pi / 3"
        found.expect(f"parameter {key}", "value", entry.get("value"), want, source)
    return found


def check_manifest_wrist(ctx: Context, model: RobotModel, found: Findings) -> None:
    """The manifest's auxiliary coordinates and wrist body: the model's, marked auxiliary."""
    manifest = ctx.manifest
    wrist = ctx.wrist
    entries = manifest.get("auxiliary_coordinates", [])
    if wrist is None:
        found.expect("auxiliary_coordinates", "count", len(entries), 0)
        return
    body = manifest.get("wrist_body", {})
    for key, want in (("name", wrist.name), ("osim_body", wrist.name), ("mjcf_body", wrist.name),
                      ("osim_constraint", wrist.weld), ("mjcf_equality", wrist.weld),
                      ("mass_fraction", physics.WRIST_MASS_FRACTION)):  # fmt: skip
        found.expect("wrist_body", key, body.get(key), want)
    found.expect("auxiliary_coordinates", "names", [e.get("name") for e in entries],
                 list(wrist.names))  # fmt: skip
    friction = {row.variable: row for row in wrist.friction}
    start = len(model.coordinates)
    by_name = {e.get("name"): e for e in entries}
    for k, spec in enumerate(wrist.coordinates):
        entry = by_name.get(spec.name, {})
        row = friction.get(spec.name)
        element = f"auxiliary coordinate {spec.name}"
        for key, want in (("role", physics.AUXILIARY), ("variable", spec.variable),
                          ("type", spec.kind), ("default", spec.default),
                          ("damping", row.viscous if row else 0.0),
                          ("friction", row.static if row else 0.0),
                          ("osim_coordinate", spec.name), ("mjcf_joint", spec.name),
                          ("mjcf_qpos_address", start + k), ("mjcf_dof_address", start + k)):
            found.expect(element, key, entry.get(key), want)


# --------------------------------------------------------------------------------------
# URDF, xacro, SRDF


def _urdf_joints(root: etree._Element) -> dict[str, etree._Element]:
    return {j.get("name"): j for j in root.findall("joint")}


def check_urdf(file: str, root: etree._Element, model: RobotModel) -> Findings:
    found = Findings(file)
    found.expect("robot", "name", root.get("name"), model.robot_name)
    joints = _urdf_joints(root)
    names = {c.name for c in model.coordinates}
    for name, joint in sorted(joints.items()):
        if joint.get("type") not in ("fixed", None) and name not in names:
            found.fail(f"joint {name}", f"a {joint.get('type')} joint that is no coordinate of "
                       "the model (Table 6)")  # fmt: skip
    expected_dynamics = physics.urdf_dynamics(model)
    for spec in model.coordinates:
        element = f"joint {spec.name}"
        joint = joints.get(spec.name)
        if joint is None:
            found.fail(element, f"missing: no joint for coordinate q{spec.q} ({spec.name})")
            continue
        found.expect(element, "type", joint.get("type"), spec.kind)
        limit = joint.find("limit")
        limit = limit.attrib if limit is not None else {}
        for key, want in (("lower", spec.lower), ("upper", spec.upper), ("effort", spec.effort),
                          ("velocity", spec.velocity)):  # fmt: skip
            found.expect(element, f"limit {key}", limit.get(key), want)
        dynamics = joint.find("dynamics")
        dynamics = dynamics.attrib if dynamics is not None else {}
        damping, friction = expected_dynamics.get(spec.name, (0.0, 0.0))
        found.expect(element, "dynamics damping", dynamics.get("damping", 0.0), damping,
                     "Table 2, physics.urdf_dynamics")  # fmt: skip
        found.expect(element, "dynamics friction", dynamics.get("friction", 0.0), friction,
                     "Table 2, physics.urdf_dynamics")  # fmt: skip
    return found


def check_xacro_args(ctx: Context, model: RobotModel, found: Findings) -> None:
    """The template's passive arguments default to the subject's settings, and the manifest's
    ``xacro_args`` expand it for this arm (the template as :func:`loading.parse_files` read
    it, ``ctx.xacro_template``)."""
    if ctx.xacro_template is None:
        found.fail("xacro:arg", "cannot read the template")
        return
    declared = ctx.xacro_template.args
    args = ctx.manifest.get("xacro_args", {})
    found.expect("xacro_args", "arm (manifest.json)", args.get("arm"), model.arm)
    for spec in model.coordinates:
        if spec.role != PASSIVE:
            continue
        element = f"xacro:arg {spec.name}"
        if spec.name not in declared:
            found.fail(element, "missing")
            continue
        found.expect(element, "default", declared[spec.name], spec.default)
        found.expect(element, "value in manifest.json xacro_args", args.get(spec.name),
                     spec.default)  # fmt: skip


def check_srdf(file: str, root: etree._Element, model: RobotModel) -> Findings:
    found = Findings(file)
    found.expect("robot", "name", root.get("name"), model.robot_name)
    names = [c.name for c in model.coordinates]
    group = root.find("group[@name='arm']")
    found.expect(
        "group arm",
        "joints",
        [] if group is None else [j.get("name") for j in group.findall("joint")],
        names,
    )
    state = root.find("group_state[@name='subject_neutral']")
    values = {} if state is None else {j.get("name"): j.get("value") for j in state}
    for spec in model.coordinates:
        element = f"group_state subject_neutral joint {spec.name}"
        if spec.name not in values:
            found.fail(element, "missing")
            continue
        found.expect(element, "value", values[spec.name], spec.default)
    passive = sorted(j.get("name") for j in root.findall("passive_joint"))
    found.expect("passive_joint", "names", passive,
                 sorted(c.name for c in model.coordinates if c.role == PASSIVE))  # fmt: skip
    return found


# --------------------------------------------------------------------------------------
# OpenSim


def _osim_coordinates(root: etree._Element) -> dict[str, etree._Element]:
    return {c.get("name"): c for c in root.iter("Coordinate")}


def _flag(text: str | None) -> bool | None:
    return {"true": True, "false": False}.get((text or "").strip().lower())


def check_osim_xml(file: str, root: etree._Element, model: RobotModel,
                   wrist: physics.WristBody | None = None) -> Findings:  # fmt: skip
    found = Findings(file)
    model_el = root.find("Model")
    found.expect("Model", "name", None if model_el is None else model_el.get("name"),
                 model.robot_name)  # fmt: skip
    coordinates = _osim_coordinates(root)
    names = {c.name for c in model.coordinates} | set(wrist.names if wrist else ())
    for extra in sorted(set(coordinates) - names):
        found.fail(f"Coordinate {extra}", "no coordinate of the model (Table 6) and no "
                   "auxiliary one has this name")  # fmt: skip
    for spec in wrist.coordinates if wrist else ():
        element = f"Coordinate {spec.name} (auxiliary)"
        el = coordinates.get(spec.name)
        if el is None:
            found.fail(element, "missing: the wrist body's coordinate")
            continue
        rng = (el.findtext("range") or "").split()
        found.expect(element, "range lower", rng[0] if rng else None, spec.lower)
        found.expect(element, "range upper", rng[-1] if rng else None, spec.upper)
        found.expect(element, "default_value", el.findtext("default_value"), spec.default)
        for key, want in (("locked", False), ("clamped", False),
                          ("is_free_to_satisfy_constraints", True)):  # fmt: skip
            found.expect(element, key, _flag(el.findtext(key)), want)
    if wrist is not None:
        weld = root.find(f".//WeldConstraint[@name='{wrist.weld}']")
        if weld is None:
            found.fail(f"WeldConstraint {wrist.weld}", "missing (the wrist body's weld)")
        else:
            centre = osim_writer.RING_CENTRE_FRAME
            frame = weld.find(f"frames/PhysicalOffsetFrame[@name='{centre}']")
            translation = None if frame is None else frame.findtext("translation")
            found.expect(f"WeldConstraint {wrist.weld}", "ring centre",
                         [float(v) for v in (translation or "").split()],
                         [float(v) for v in wrist.centre])  # fmt: skip
    for spec in model.coordinates:
        element = f"Coordinate {spec.name}"
        el = coordinates.get(spec.name)
        if el is None:
            found.fail(element, f"missing: no Coordinate for q{spec.q} ({spec.name})")
            continue
        rng = (el.findtext("range") or "").split()
        found.expect(element, "range lower", rng[0] if rng else None, spec.lower)
        found.expect(element, "range upper", rng[-1] if rng else None, spec.upper)
        found.expect(element, "default_value", el.findtext("default_value"), spec.default)
        found.expect(element, "locked", _flag(el.findtext("locked")), spec.locked)
        found.expect(element, "is_free_to_satisfy_constraints",
                     _flag(el.findtext("is_free_to_satisfy_constraints")),
                     spec.role == DEPENDENT)  # fmt: skip
    actuators = {a.findtext("coordinate"): a for a in root.iter("CoordinateActuator")}
    dampers = {f.get("name"): f for f in root.iter("ExpressionBasedCoordinateForce")}
    for spec in model.coordinates:
        if spec.role == ACTUATED:
            actuator = actuators.get(spec.name)
            if actuator is None:
                found.fail(f"CoordinateActuator {spec.name}", "missing")
            else:
                element = f"CoordinateActuator {spec.name}"
                found.expect(element, "optimal_force", actuator.findtext("optimal_force"),
                             spec.effort)  # fmt: skip
                found.expect(element, "min_control", actuator.findtext("min_control"), -1.0)
                found.expect(element, "max_control", actuator.findtext("max_control"), 1.0)
    check_osim_physics(root, model, found, dampers, wrist)
    return found


def check_osim_physics(root, model: RobotModel, found: Findings, forces: dict,
                       wrist: physics.WristBody | None = None) -> None:  # fmt: skip
    """Table 2's friction and the hard stops as the .osim's forces.

    The forces come from ``meii_model.robot.physics``: the wrist rows on the wrist body's
    coordinates (``wrist``), or else as one row per rail (``physics.rail_friction``).
    """
    rows = list(physics.coordinate_friction(model))
    rows += list(wrist.friction) if wrist else list(physics.rail_friction(model))
    expected = {f"{row.variable}_friction": (row.variable, physics.friction_expression(row, fmt))
                for row in rows}  # fmt: skip
    for stop in physics.hard_stops(model):
        expected[osim_writer.stop_name(stop.coordinate)] = (
            stop.coordinate, physics.stop_expression(stop, fmt))
    for name, (coordinate, expression) in expected.items():
        element = f"ExpressionBasedCoordinateForce {name}"
        force = forces.get(name)
        if force is None:
            found.fail(element, "missing (Table 2 friction)")
            continue
        found.expect(element, "coordinate", force.findtext("coordinate"), coordinate)
        found.expect(element, "expression", force.findtext("expression"), expression, "Table 2")
    for bushing in root.iter("BushingForce"):
        found.fail(f"BushingForce {bushing.get('name')}", "not the model's: Table 2's wrist "
                   "rows are ExpressionBasedCoordinateForces (physics.rail_friction)")
    for force in root.iter("CoordinateLimitForce"):
        found.fail(f"CoordinateLimitForce {force.get('name')}", "a stop whose damping pulls "
                   "the joint back in; the stops are the one-sided ExpressionBasedCoordinate"
                   "Forces of physics.HardStop")  # fmt: skip


def check_osim_api(file: str, engine, model: RobotModel,
                   wrist: physics.WristBody | None = None) -> Findings:  # fmt: skip
    found = Findings(file)
    found.expect("Model", "name", engine.model.getName(), model.robot_name)
    coordinate_set = engine.model.getCoordinateSet()
    names = {coordinate_set.get(i).getName() for i in range(coordinate_set.getSize())}
    known = {c.name for c in model.coordinates} | set(wrist.names if wrist else ())
    for extra in sorted(names - known):
        found.fail(f"Coordinate {extra}", "no coordinate of the model (Table 6) and no "
                   "auxiliary one has this name")  # fmt: skip
    for spec in wrist.coordinates if wrist else ():
        element = f"Coordinate {spec.name} (auxiliary)"
        if spec.name not in names:
            found.fail(element, "missing: the wrist body's coordinate")
            continue
        coordinate = coordinate_set.get(spec.name)
        found.expect(element, "motion type", int(coordinate.getMotionType()),
                     OSIM_MOTION[spec.kind])  # fmt: skip
        found.expect(element, "default value", coordinate.getDefaultValue(), spec.default)
    for spec, locked in zip(model.coordinates, engine.locked, strict=True):
        element = f"Coordinate {spec.name}"
        coordinate = coordinate_set.get(spec.name)
        found.expect(element, "motion type", int(coordinate.getMotionType()),
                     OSIM_MOTION[spec.kind])  # fmt: skip
        found.expect(element, "range min", coordinate.getRangeMin(), spec.lower)
        found.expect(element, "range max", coordinate.getRangeMax(), spec.upper)
        found.expect(element, "default value", coordinate.getDefaultValue(), spec.default)
        found.expect(element, "locked (default state)", locked, spec.locked)
    return found


def _checks(ctx: Context, model: RobotModel) -> Iterator[tuple[str, Findings]]:
    yield "manifest.json", check_manifest(ctx, model)
    if "urdf" in ctx.trees:
        yield ctx.files["urdf"], check_urdf(ctx.files["urdf"], ctx.trees["urdf"], model)
    if "xacro" in ctx.trees:
        file = f"{ctx.files['xacro']} (expanded)"
        found = check_urdf(file, ctx.trees["xacro"], model)
        check_xacro_args(ctx, model, found)
        yield file, found
    if "srdf" in ctx.trees:
        yield ctx.files["srdf"], check_srdf(ctx.files["srdf"], ctx.trees["srdf"], model)
    if "osim" in ctx.trees:
        file = f"{ctx.files['osim']} (XML)"
        yield file, check_osim_xml(file, ctx.trees["osim"], model, ctx.wrist)
    if "osim/opensim" in ctx.engines:
        file = f"{ctx.files['osim']} (OpenSim API)"
        yield file, check_osim_api(file, ctx.engines["osim/opensim"], model, ctx.wrist)


def run(ctx: Context) -> list[CheckResult]:
    if ctx.expected is None:
        return []
    checks = _checks(ctx, ctx.expected)
    return [found.result(f"coordinates & names: {file}") for file, found in checks]


__all__ = [
    "check_manifest", "check_manifest_wrist", "check_osim_api", "check_osim_physics",
    "check_osim_xml", "check_srdf", "check_urdf", "run",
]  # fmt: skip
