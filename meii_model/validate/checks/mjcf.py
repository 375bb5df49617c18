"""The MJCF's joints, locks, motors, friction, stops, keyframe and gravity against the model.

Read from the parsed file (``meii_exo.xml``), compared exactly (``COORDINATE_VALUES`` = 0:
every number is written with the shortest round-trip repr) with the model rebuilt from the
manifest: one joint per coordinate with its type, range, and ``limited`` on the actuated
ones; Table 2's damping and frictionloss where ``writers.mjcf.joint_friction`` puts them
(the elbow, the forearm and the wrist body's alpha and beta; or, with ``--wrist-friction
rails``, the rails' rows of ``physics.rail_friction``; no tendon); the wrist body's six
joints and its weld; a lock per passive coordinate at its setting; a motor per actuated
coordinate with +-effort; the ``neutral`` keyframe equal to the model's default q in
MuJoCo's order (then the wrist body's coordinates); gravity -y of frame 0 (turned with ``--up z``).

Then, from MuJoCo's compiled model (``MjcfEngine.soft_law``): every stop is the spring-damper
of ``physics.hard_stops`` (K, B) and every frictionloss the ramp s / v0 of Table 2's static
term, within ``tolerances.SOFT_LAW`` (MuJoCo scales both by its ``dof_invweight0``), and the
inertia the soft rows add stays below ``tolerances.SOFT_INERTIA`` of the joint's own.
"""

from __future__ import annotations

import numpy as np

from meii_model.kinematics.serial import ACTUATED, PASSIVE, REVOLUTE
from meii_model.params import GRAVITY
from meii_model.robot import physics
from meii_model.validate import tolerances
from meii_model.validate.context import Context
from meii_model.validate.report import CheckResult, Failure, count_check
from meii_model.writers import mjcf as mjcf_writer
from meii_model.writers._format import Z_UP_ROTATION

GROUP = "coordinates"
MJCF = "mjcf/mujoco"


def _floats(text: str | None) -> list[float]:
    return [float(v) for v in (text or "").split()]


def _soft_law_failures(ctx: Context, file: str, friction: dict) -> list[Failure]:
    """The stops and the dry friction as MuJoCo compiled them, against the model's laws."""
    engine = ctx.engines[MJCF]
    failures = []

    def expect(element: str, what: str, found: float, wanted: float) -> None:
        if not abs(found - wanted) <= tolerances.SOFT_LAW * abs(wanted):
            failures.append(Failure(file, element, f"{file} [mujoco]: {element}: {what} = "
                                    f"{found!r}; expected {wanted!r} (the model)"))  # fmt: skip

    def small(element: str, added: float, weight: float) -> None:
        share = added * weight  # the added inertia over the joint's own at qpos0
        if not share <= tolerances.SOFT_INERTIA:
            failures.append(Failure(file, element, f"{file} [mujoco]: {element}: its soft row "
                                    f"adds {share:.3e} of the joint's inertia > "
                                    f"{tolerances.SOFT_INERTIA:g}"))  # fmt: skip

    for stop in physics.hard_stops(ctx.expected):
        law = engine.soft_law(stop.coordinate)
        element = f"joint {stop.coordinate} (stop)"
        expect(element, "stiffness", law["stiffness"], stop.stiffness)
        expect(element, "damping", law["damping"], stop.damping)
        small(element, law["limit_inertia"], law["weight"])
    for name, row in friction.items():
        law = engine.soft_law(name)
        element = f"joint {name} (dry friction)"
        expect(element, "frictionloss", law["frictionloss"], row.static)
        expect(element, "ramp", law["friction_ramp"], row.static / row.smoothing_velocity)
        small(element, law["friction_inertia"], law["weight"])
    return failures


def run(ctx: Context) -> list[CheckResult]:
    if "mjcf" not in ctx.trees or ctx.expected is None:
        return []
    root, model, file = ctx.trees["mjcf"], ctx.expected, ctx.files["mjcf"]
    wrist = ctx.wrist
    failures: list[Failure] = []

    def expect(element: str, what: str, found, wanted) -> None:
        if found != wanted:
            failures.append(Failure(file, element, f"{file}: {element}: {what} = {found!r}; "
                                    f"expected {wanted!r} (the model)"))  # fmt: skip

    joints = {el.get("name"): el for el in root.iter("joint") if el.getparent().tag == "body"}
    friction = mjcf_writer.joint_friction(model, wrist is not None)
    specs = [(c.name, c.kind, c.lower, c.upper, c.role == ACTUATED) for c in model.coordinates]
    specs += [(c.name, c.kind, c.lower, c.upper, False) for c in (wrist.coordinates if wrist
                                                                  else ())]  # fmt: skip
    for name, kind, lower, upper, limited in specs:
        el = joints.get(name)
        if el is None:
            failures.append(Failure(file, f"joint {name}", f"{file}: no joint {name!r}"))
            continue
        element = f"joint {name}"
        expect(element, "type", el.get("type"), "hinge" if kind == REVOLUTE else "slide")
        expect(element, "range", _floats(el.get("range")), [lower, upper])
        expect(element, "limited", el.get("limited"), "true" if limited else "false")
        row = friction.get(name)
        expect(element, "damping", float(el.get("damping", "0")), row.viscous if row else 0.0)
        expect(element, "frictionloss", float(el.get("frictionloss", "0")),
               row.static if row else 0.0)  # fmt: skip
    welds = {el.get("name") for el in root.iterfind("equality/weld")}
    expect("equality weld", "names", sorted(welds), [wrist.weld] if wrist else [])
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
    tendons = sorted(el.get("name") or "" for el in root.iterfind("tendon/*"))
    expect("tendon", "names", tendons, [])
    key = root.find(f"keyframe/key[@name='{mjcf_writer.NEUTRAL_KEY}']")
    expect("keyframe neutral", "qpos", _floats(key.get("qpos")) if key is not None else None,
           [float(v) for v in mjcf_writer.neutral_qpos(model, wrist is not None)])  # fmt: skip
    gravity = np.asarray(GRAVITY, dtype=float)
    if ctx.up == "z":
        gravity = Z_UP_ROTATION @ gravity
    option = root.find("option")
    expect("option", "gravity", _floats(option.get("gravity")) if option is not None else None,
           [float(v) + 0.0 for v in gravity])  # fmt: skip
    rows = [count_check(f"coordinates & names: {file}", GROUP, "mismatches", failures)]
    if MJCF in ctx.engines:
        rows.append(count_check(f"coordinates & names: {file} [mujoco] stops and dry friction "
                                "as compiled", GROUP, "mismatches",
                                _soft_law_failures(ctx, file, friction)))  # fmt: skip
    return rows


__all__ = ["run"]
