"""The MJCF's joints, locks, motors, friction, keyframe and gravity against the model.

Read from the parsed file (``meii_exo.xml``), compared exactly (``COORDINATE_VALUES`` = 0:
every number is written with the shortest round-trip repr) with the model rebuilt from the
manifest: one joint per coordinate with its type, range, and ``limited`` on the actuated
ones; the elbow's and forearm's damping and frictionloss (Table 2), the rails' per-rail static
friction and the wrist tendons (``writers.mjcf``); a lock per passive coordinate at its
setting; a motor per actuated coordinate with +-effort; the ``neutral`` keyframe equal to the
model's default q in MuJoCo's order; gravity -y of frame 0 (turned with ``--up z``).
"""

from __future__ import annotations

import numpy as np

from meii_model.kinematics.serial import ACTUATED, PASSIVE, REVOLUTE
from meii_model.params import GRAVITY
from meii_model.validate.context import Context
from meii_model.validate.report import CheckResult, Failure, count_check
from meii_model.writers import mjcf as mjcf_writer
from meii_model.writers._format import Z_UP_ROTATION

GROUP = "coordinates"


def _floats(text: str | None) -> list[float]:
    return [float(v) for v in (text or "").split()]


def run(ctx: Context) -> list[CheckResult]:
    if "mjcf" not in ctx.trees or ctx.expected is None:
        return []
    root, model, file = ctx.trees["mjcf"], ctx.expected, ctx.files["mjcf"]
    failures: list[Failure] = []

    def expect(element: str, what: str, found, wanted) -> None:
        if found != wanted:
            failures.append(Failure(file, element, f"{file}: {element}: {what} = {found!r}; "
                                    f"expected {wanted!r} (the model)"))  # fmt: skip

    joints = {el.get("name"): el for el in root.iter("joint") if el.getparent().tag == "body"}
    rail_static = mjcf_writer.rail_static_friction(model)
    for c in model.coordinates:
        el = joints.get(c.name)
        if el is None:
            failures.append(Failure(file, f"joint {c.name}", f"{file}: no joint {c.name!r}"))
            continue
        element = f"joint {c.name}"
        expect(element, "type", el.get("type"), "hinge" if c.kind == REVOLUTE else "slide")
        expect(element, "range", _floats(el.get("range")), [c.lower, c.upper])
        expect(element, "limited", el.get("limited"), "true" if c.role == ACTUATED else "false")
        expect(element, "damping", float(el.get("damping", "0")), c.damping)
        expect(element, "frictionloss", float(el.get("frictionloss", "0")),
               c.friction + rail_static.get(c.name, 0.0))  # fmt: skip
    locks = {el.get("joint1"): el for el in root.iterfind("equality/joint")}
    for c in model.coordinates:
        if c.role == PASSIVE:
            lock = locks.get(c.name)
            found = _floats(lock.get("polycoef"))[:1] if lock is not None else None
            expect(f"lock {c.name}", "polycoef[0]", found, [c.default])
    motors = {el.get("joint"): el for el in root.iterfind("actuator/motor")}
    for c in model.coordinates:
        if c.role == ACTUATED:
            motor = motors.get(c.name)
            found = _floats(motor.get("ctrlrange")) if motor is not None else None
            expect(f"motor {c.name}", "ctrlrange", found, [-c.effort, c.effort])
    tendons = {el.get("name"): el for el in root.iterfind("tendon/fixed")}
    coefficients = mjcf_writer.wrist_friction_map(model)
    for f in model.friction:
        if f.variable in coefficients:
            name = mjcf_writer.tendon_name(f.direction)
            el = tendons.get(name)
            expect(f"tendon {name}", "damping",
                   float(el.get("damping")) if el is not None else None, f.viscous)  # fmt: skip
            found = [float(j.get("coef")) for j in el.iterfind("joint")] if el is not None else []
            expect(f"tendon {name}", "coef", found, [float(v) for v in coefficients[f.variable]])
    key = root.find(f"keyframe/key[@name='{mjcf_writer.NEUTRAL_KEY}']")
    expect("keyframe neutral", "qpos", _floats(key.get("qpos")) if key is not None else None,
           [float(v) for v in mjcf_writer.neutral_qpos(model)])  # fmt: skip
    gravity = np.asarray(GRAVITY, dtype=float)
    if ctx.up == "z":
        gravity = Z_UP_ROTATION @ gravity
    option = root.find("option")
    expect("option", "gravity", _floats(option.get("gravity")) if option is not None else None,
           [float(v) + 0.0 for v in gravity])  # fmt: skip
    return [count_check(f"coordinates & names: {file}", GROUP, "mismatches", failures)]


__all__ = ["run"]
