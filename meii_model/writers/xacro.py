"""xacro writer: one template for both arms, ``templates/meii_exo.urdf.xacro``.

Expanding the template (``xacro meii_exo.urdf.xacro arm:=left``) gives the robot
:mod:`meii_model.writers.urdf` writes for that model: the same elements built by the same
functions, with numbers written as expressions of one sign property.

- Arguments: ``arm`` (right | left), ``mesh_prefix`` (default ``meshes``; e.g.
  ``package://meii_exo_description/meshes``), ``up`` (y | z: z roots the robot in a +z-up
  ``world`` with frame 0 the link ``world_y_up``, as ``--up z``) and the seven passive
  settings q1-q5, q7, q18 in SI units. Only ``arm``, ``mesh_prefix`` and ``up`` change the
  URDF: URDF holds no joint positions.
  The settings are range-checked and become xacro properties of the same names for files
  that include this one (docs/urdf.md).
- The left arm is the mirror image of the right (:func:`meii_model.robot.model.mirror_model`). The
  template holds the right arm's numbers, with ``s`` = 1 (right) or -1 (left) on each number
  the mirror negates. Which numbers those are is not written here: the URDF elements of both
  arms are built and compared number by number (:func:`signed_elements`), so the template
  follows the model's mirror wherever it goes (for the record: z of positions and COMs, r and
  p of rpy, x and y of revolute axes, z of prismatic axes, ixz and iyz).
- One ``xacro:macro`` holds a slider/rail unit (slider i, rail i and their joints), called
  three times with the slider's origin; its mass properties are xacro properties.
"""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass
from pathlib import Path

from lxml import etree

from meii_model.kinematics.serial import PASSIVE
from meii_model.robot.model import ARMS, RobotModel, arm_pair
from meii_model.writers import urdf
from meii_model.writers._format import Z_UP_FRAME0, WriteOptions, fmt, write_file, xml_bytes

FILENAME = "meii_exo.urdf.xacro"
USES_MESHES = True
#: The committed template: generated from the right-arm default model, checked by a test.
TEMPLATE = Path(__file__).resolve().parents[2] / "templates" / FILENAME
XACRO_NS = "http://www.ros.org/wiki/xacro"
UNIT_MACRO = "slider_rail_unit"
UNIT_PARTS = ("slider", "rail")
UNITS = (1, 2, 3)


def _x(tag: str) -> str:
    return f"{{{XACRO_NS}}}{tag}"


#: Two numbers of the arms are the same (or opposite) when they differ by at most this,
#: relative: the left arm's rpy come from M R M and may round differently from -r, -p.
_SIGN_RELATIVE = 1e-9


def signed(right: str, left: str) -> str:
    """One number of the right arm (its text), times ``s`` where the left arm's is its
    negative."""
    if right == left:
        return right
    r, l_ = float(right), float(left)
    scale = max(abs(r), abs(l_))
    if abs(r - l_) <= _SIGN_RELATIVE * scale:
        return right
    if abs(r + l_) > _SIGN_RELATIVE * scale:
        raise ValueError(f"the mirror maps {right} to {left}: neither the same nor its negative")
    return {"1": "${s}", "-1": "${-s}"}.get(right, f"${{{right}*s}}")


def _signed_text(right: str, left: str) -> str:
    """An attribute of the right arm's element with the mirror's signs, token by token."""
    if right == left:
        return right
    r_tokens, l_tokens = right.split(" "), left.split(" ")
    if len(r_tokens) != len(l_tokens):
        raise ValueError(f"the arms' elements differ beyond their numbers: {right!r}, {left!r}")
    return " ".join(signed(r, l_) for r, l_ in zip(r_tokens, l_tokens, strict=True))


def signed_elements(
    right: list[etree._Element], left: list[etree._Element]
) -> list[etree._Element]:
    """The right arm's URDF elements with ``s`` on every number the left arm's negates."""
    out = [copy.deepcopy(el) for el in right]
    for mine, other in zip(out, left, strict=True):
        for a, b in zip(mine.iter(), other.iter(), strict=True):
            if a.tag != b.tag or set(a.attrib) != set(b.attrib):
                raise ValueError(f"the arms' elements differ: {a.tag} {b.tag}")
            for key, value in a.attrib.items():
                a.set(key, _signed_text(value, b.get(key)))
    return out


@dataclass(frozen=True)
class XacroStyle(urdf.Style):
    """Meshes under the ``mesh_prefix`` argument."""

    def mesh(self, filename: str) -> str:
        return f"${{mesh_prefix}}/{filename}"

    def parent(self, link: str, root: str) -> str:
        return "${frame0}" if link == root else link

    def up_elements(self, root: str) -> list[etree._Element]:
        """The z-up root's elements, present when ``up:=z``."""
        block = etree.Element(_x("if"), value="${up == 'z'}")
        block.extend(urdf.z_up_elements(root, urdf.Style(self.options)))
        return [block]


def mesh_prefix(model: RobotModel, options: WriteOptions) -> str:
    """The default of the ``mesh_prefix`` argument: what precedes every mesh file name."""
    prefix = options.mesh_path("").rstrip("/")
    for body in model.bodies:
        for name in (body.mesh, body.collision_mesh):
            if name is not None and options.mesh_path(name) != f"{prefix}/{name}":
                raise ValueError(f"mesh {name}: {options.mesh_path(name)!r} is not under {prefix}")
    return prefix


# --------------------------------------------------------------------------------------
# Arguments and properties.


def _passive(model: RobotModel):
    return [c for c in model.coordinates if c.role == PASSIVE]


def xacro_args(model: RobotModel, options: WriteOptions | None = None) -> dict[str, str]:
    """The arguments with which the template expands to this model's URDF, as strings: the
    arm, the mesh prefix and the passive settings (SI, exact). A template written from the
    model has them as its defaults; the build's manifest records them."""
    options = options or WriteOptions()
    args = {"arm": model.arm, "mesh_prefix": mesh_prefix(model, options), "up": options.up}
    args.update({c.name: fmt(c.default) for c in _passive(model)})
    return args


def _arguments(model: RobotModel, options: WriteOptions) -> list[etree._Element]:
    defaults = xacro_args(model, options)
    out = [
        etree.Comment(" arm: right | left (the left arm mirrors the right through z = 0) "),
        etree.Element(_x("arg"), name="arm", default=defaults.pop("arm")),
        etree.Comment(
            " mesh_prefix: what precedes each mesh file name; the left arm's meshes are the"
            " mirror images of the right's, so point it at the arm's own mesh folder "
        ),
        etree.Element(_x("arg"), name="mesh_prefix", default=defaults.pop("mesh_prefix")),
        etree.Comment(" up: y (frame 0 is the root) | z (a +z-up root world, REP-103) "),
        etree.Element(_x("arg"), name="up", default=defaults.pop("up")),
        etree.Comment(
            "\n    The subject's passive settings q1-q5, q7, q18 (rad, m). URDF holds no joint"
            "\n    positions, so they do not change the robot: they are range-checked and kept as"
            "\n    properties of the same names for files that include this one. meii_exo.srdf"
            "\n    holds them, with the neutral pose, as the group_state subject_neutral.\n  "
        ),
    ]
    out += [etree.Element(_x("arg"), name=k, default=v) for k, v in defaults.items()]
    return out


def _fatal_unless(condition: str, message: str) -> etree._Element:
    check = etree.Element(_x("unless"), value=f"${{{condition}}}")
    check.text = f"${{xacro.fatal({message})}}"
    return check


def _properties(model: RobotModel) -> list[etree._Element]:
    allowed = ", ".join(repr(a) for a in ARMS)
    out = [
        etree.Element(_x("property"), name="arm", value="$(arg arm)"),
        _fatal_unless(
            f"arm in ({allowed})",
            f"'arm:=' + str(arm) + ': allowed values are {' or '.join(ARMS)}'",
        ),
        etree.Comment(" s: the sign the mirror M = diag(1, 1, -1) gives a z component "),
        etree.Element(_x("property"), name="s", value="${1 if arm == 'right' else -1}"),
        etree.Element(_x("property"), name="mesh_prefix", value="$(arg mesh_prefix)"),
        etree.Element(_x("property"), name="up", value="$(arg up)"),
        _fatal_unless("up in ('y', 'z')", "'up:=' + str(up) + ': allowed values are y or z'"),
        etree.Comment(" frame0: the link of frame 0 (the root, or world_y_up below it) "),
        etree.Element(_x("property"), name="frame0",
                      value=f"${{'{Z_UP_FRAME0}' if up == 'z' else 'world'}}"),
    ]
    for c in _passive(model):
        lower, upper = fmt(c.lower), fmt(c.upper)
        unit = c.unit
        out.append(etree.Element(_x("property"), name=c.name, value=f"$(arg {c.name})"))
        out.append(
            _fatal_unless(
                f"{lower} <= float({c.name}) <= {upper}",
                f"'{c.name}:=' + str({c.name}) + ': outside the allowed range"
                f" {lower} .. {upper} {unit}'",
            )
        )
    return out


# --------------------------------------------------------------------------------------
# The slider/rail unit.


#: The rail joint's ``<dynamics>`` attributes, passed per unit to the macro.
UNIT_DYNAMICS = ("damping", "friction")


def _unit_names(model: RobotModel, i: int) -> tuple[str, ...]:
    """Links and joints of unit i: slider i, its joint, rail i, its joint."""
    names = []
    for part in UNIT_PARTS:
        link = f"{part}{i}"
        names += [link, next(j.name for j in model.joints if j.child == link)]
    return tuple(names)


def _parametrize(element: etree._Element, i: int) -> etree._Element:
    """Unit i's element with its index as ``${index}`` in every name and file name."""
    pattern = re.compile(rf"\b({'|'.join(UNIT_PARTS)}){i}(?![0-9])")
    out = copy.deepcopy(element)
    for el in out.iter():
        for key, value in el.attrib.items():
            el.set(key, pattern.sub(r"\1${index}", value))
    return out


def _hoist(el: etree._Element, key: str, prop: str, props: dict[str, str]) -> None:
    props[prop] = el.get(key)
    el.set(key, f"${{{prop}}}")


def _unit_body(elements: list[etree._Element], i: int):
    """Unit i as macro body, its slider origin (the call's arguments) and mass properties."""
    body = [_parametrize(el, i) for el in elements]
    origin = body[1].find("origin")
    call = {"xyz": origin.get("xyz"), "rpy": origin.get("rpy")}
    origin.set("xyz", "${xyz}")
    origin.set("rpy", "${rpy}")
    # Each rail carries its own share of the wrist's friction (physics.urdf_dynamics).
    dynamics = body[3].find("dynamics")
    if dynamics is not None:
        for key in UNIT_DYNAMICS:
            call[key] = dynamics.get(key)
            dynamics.set(key, f"${{{key}}}")
    props: dict[str, str] = {}
    for part, link in zip(UNIT_PARTS, (body[0], body[2]), strict=True):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        _hoist(inertial.find("origin"), "xyz", f"{part}_com", props)
        _hoist(inertial.find("mass"), "value", f"{part}_mass", props)
        for key in urdf.INERTIA_KEYS:
            _hoist(inertial.find("inertia"), key, f"{part}_{key}", props)
    return body, call, props


def _same(a: list[etree._Element], b: list[etree._Element]) -> bool:
    return [etree.tostring(x) for x in a] == [etree.tostring(x) for x in b]


def unit_macro(model: RobotModel, by_name: dict[str, etree._Element]):
    """The macro, its three calls and the mass properties, checked to give all three units."""
    bodies, calls, props = [], [], []
    for i in UNITS:
        body, call, unit_props = _unit_body([by_name[n] for n in _unit_names(model, i)], i)
        bodies.append(body)
        calls.append(etree.Element(_x(UNIT_MACRO), index=str(i), **call))
        props.append(unit_props)
    if not all(_same(b, bodies[0]) and p == props[0] for b, p in zip(bodies, props, strict=True)):
        raise ValueError("the three slider/rail units differ beyond their origins: no macro")
    params = " ".join(["index", "xyz", "rpy", *(k for k in UNIT_DYNAMICS if k in calls[0].attrib)])
    macro = etree.Element(_x("macro"), name=UNIT_MACRO, params=params)
    macro.extend(bodies[0])
    properties = [etree.Element(_x("property"), name=k, value=v) for k, v in props[0].items()]
    return macro, calls, properties


# --------------------------------------------------------------------------------------
# The document.


def _header(model: RobotModel) -> str:
    text = urdf.header_text(model, "xacro template", arm="both arms (arm:=right | left)")
    usage = (
        "  The numbers are the right arm's; s = -1 mirrors them for the left arm. Expand with\n"
        "  xacro meii_exo.urdf.xacro arm:=left mesh_prefix:=package://<package>/meshes\n"
    )
    return text + usage


def to_element(model: RobotModel, options: WriteOptions | None = None) -> etree._Element:
    """The template's ``<robot>`` element (leading comment as its preceding sibling)."""
    options = options or WriteOptions()
    right, left = arm_pair(model)
    style = XacroStyle(options)
    elements = signed_elements(
        urdf.robot_elements(right, style), urdf.robot_elements(left, style)
    )
    by_name = {el.get("name"): el for el in elements}
    unit_members = {n for i in UNITS for n in _unit_names(right, i)}
    macro, calls, mass_properties = unit_macro(right, by_name)

    root = etree.Element("robot", nsmap={"xacro": XACRO_NS})
    root.extend(_arguments(model, options))
    root.extend(_properties(model))
    # xacro evaluates the root's attributes before its xacro:arg children: name it here.
    root.append(etree.Element(_x("attribute"), name="name", value=f"{model.name}_${{arm}}"))
    root.append(urdf.mujoco_element(options))
    root.append(etree.Comment(" One slider/rail unit of the 3-RPS wrist (frames 6-11) "))
    root.extend(mass_properties)
    root.append(macro)
    for el in elements:
        if el.get("name") not in unit_members:
            root.append(el)
        elif el.get("name") == _unit_names(right, UNITS[0])[0]:
            root.extend(calls)
    root.addprevious(etree.Comment(_header(model)))
    return root


def to_bytes(model: RobotModel, options: WriteOptions | None = None) -> bytes:
    """The template's bytes: the same model and options always give the same bytes."""
    return xml_bytes(to_element(model, options))


def write(model: RobotModel, out_dir: Path, options: WriteOptions | None = None) -> list[Path]:
    """Write ``meii_exo.urdf.xacro`` into ``out_dir`` (created if needed)."""
    return write_file(out_dir, FILENAME, to_bytes(model, options))


def template_bytes() -> bytes:
    """What ``templates/meii_exo.urdf.xacro`` must hold: the right-arm default model."""
    from meii_model.robot.model import build_model

    return to_bytes(build_model("right"), WriteOptions())


def update_template() -> Path:
    """Regenerate the committed template (``python -m meii_model.writers.xacro``), in a
    source checkout only: an installed package is never written."""
    from meii_model.files.output import atomic_write
    from meii_model.files.resources import require_checkout

    require_checkout("regenerating templates/")
    TEMPLATE.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(TEMPLATE, template_bytes(), "template")
    return TEMPLATE


if __name__ == "__main__":
    print(update_template())
