"""The Moco-ready model (``meii_exo_moco.osim``) against the ``.osim`` and the model.

Runs when the build holds a ``moco`` file. The Moco-ready model has the passive joints
welded at the subject's settings, so every comparison is made at the sampled
configurations with the passive coordinates (q1-q5, q7, q18) at their defaults:

- **Moco accepts it**: OpenSim's own ``MocoStudy`` takes the file as written
  (:func:`~meii_model.engines.opensim_moco.moco_refusal`), no coordinate is locked, and its
  coordinates are exactly the model's moving ones (actuated and dependent);
- **frames**: every Table 7 frame's pose in OpenSim against the reference kinematics and
  against the ``.osim`` in OpenSim (``POSE_POSITION``, ``POSE_ROTATION``);
- **closures**: ``getQErr`` of its PointConstraints (``CLOSURE``);
- **M and g** of the open tree against the ``.osim``'s (the rows and columns of the moving
  coordinates) and against the model's reference dynamics (``DYNAMICS``, relative);
- **mass properties** of every body as OpenSim holds them against the model's: exact;
- **forces, constraints, actuators**: the same forces and constraints (names and kinds) as
  the ``.osim``, and each actuator's control bounds times ``optimal_force`` equal to its
  coordinate's effort limit (hardware facts).
"""

from __future__ import annotations

import numpy as np

from meii_model.kinematics.serial import PASSIVE
from meii_model.robot.model import RobotModel
from meii_model.validate import tolerances
from meii_model.validate.checks.dynamics import model_dynamics
from meii_model.validate.checks.poses import pose_errors
from meii_model.validate.context import Context, first_line, reference_poses
from meii_model.validate.report import CheckResult, Failure, count_check

GROUP = "moco"
ROLE = "moco"
OPENSIM = "osim/opensim"
#: At most this many configurations: the checks pose, and compute M and g, one at a time.
SAMPLES = tolerances.DYNAMICS_SAMPLES


def fixed_configurations(ctx: Context, model: RobotModel) -> np.ndarray:
    """The sampled configurations with the passive coordinates at the model's settings."""
    q = np.array(ctx.q[:SAMPLES], dtype=float)
    passive = [k for k, c in enumerate(model.coordinates) if c.role == PASSIVE]
    q[:, passive] = model.default_q[passive]
    return q


def _frames(ctx: Context, engine, q) -> dict[str, np.ndarray]:
    """Table 7 frame label -> (N, 4, 4) in the Moco-ready model (the .osim's bodies)."""
    poses = engine.link_poses(q)
    out = {}
    for label, entry in ctx.manifest["frames"].items():
        body = entry["osim_body"]
        out[label] = (np.broadcast_to(np.eye(4), (q.shape[0], 4, 4)) if body == "ground"
                      else poses[body])  # fmt: skip
    return out


def _pose_rows(ctx: Context, file: str, found, expected, against: str) -> list[CheckResult]:
    labels = sorted(set(found) & set(expected))
    position, rotation = pose_errors(found, expected, labels)
    rows = []
    for quantity, errors, tolerance, unit in (
        ("position", position, tolerances.POSE_POSITION, "m"),
        ("rotation", rotation, tolerances.POSE_ROTATION, "rad"),
    ):
        k, f = np.unravel_index(int(np.argmax(errors)), errors.shape)
        worst = float(errors[k, f])
        failures = []
        if not worst <= tolerance:
            failures.append(Failure(file, f"frame {labels[f]}",
                                    f"{file}: frame {labels[f]} {quantity} differs from "
                                    f"{against} by {worst:.3e} {unit} > {tolerance:g}",
                                    int(k), tuple(map(float, ctx.q[k]))))  # fmt: skip
        rows.append(CheckResult(f"moco frames {quantity}: {against} ~ {file}", GROUP, worst,
                                tolerance, unit, tuple(failures)))  # fmt: skip
    return rows


def _expected_frames(ctx: Context, q) -> list[tuple[str, dict[str, np.ndarray]]]:
    from meii_model.writers.manifest import frame_key

    reference = {frame_key(label): pose for label, pose in reference_poses(q, ctx.arm).items()}
    out = [("reference", reference)]
    if OPENSIM in ctx.engines:
        out.append((ctx.files["osim"], _frames(ctx, ctx.engines[OPENSIM], q)))
    return out


def _relative_rows(name: str, file: str, found, expected, index) -> CheckResult:
    """worst |found - expected[index]| / max|expected| over the configurations."""
    grid = expected[(slice(None), *np.ix_(index, index))] if found.ndim == 3 else \
        expected[:, index]  # fmt: skip
    scale = np.max(np.abs(grid.reshape(grid.shape[0], -1)), axis=1)
    errors = np.max(np.abs((found - grid).reshape(grid.shape[0], -1)), axis=1) / scale
    k = int(np.argmax(errors))
    worst = float(errors[k])
    failures = () if worst <= tolerances.DYNAMICS else (Failure(
        file, name, f"{file}: {name} differs by {worst:.3e} (relative) > "
        f"{tolerances.DYNAMICS:g}", k),)  # fmt: skip
    return CheckResult(name, GROUP, worst, tolerances.DYNAMICS, "relative", failures)


def _dynamics_rows(ctx: Context, file: str, engine, model: RobotModel, q) -> list[CheckResult]:
    from meii_model.kinematics.serial import COORDINATE_INDEX

    mass, force = engine.dynamics(q)
    index = [COORDINATE_INDEX[name] for name in engine.names]
    sources = [("reference", *model_dynamics(model, q))]
    if OPENSIM in ctx.engines:
        sources.append((ctx.files["osim"], *ctx.engines[OPENSIM].dynamics(q)))
    rows = []
    for label, m, g in sources:
        rows.append(_relative_rows(f"moco M(q): {label} ~ {file}", file, mass, m, index))
        rows.append(_relative_rows(f"moco g(q): {label} ~ {file}", file, force, g, index))
    return rows


def _accepted(file: str, path, engine, model: RobotModel) -> CheckResult:
    from meii_model.engines.opensim_moco import moco_refusal

    failures = []
    refusal = moco_refusal(path)
    if refusal is not None:
        failures.append(Failure(file, "MocoStudy", f"{file}: Moco refuses it: {refusal}"))
    for name in engine.locked:
        failures.append(Failure(file, f"coordinate {name}",
                                f"{file}: coordinate {name} is locked; Moco refuses locked "
                                "coordinates"))  # fmt: skip
    moving = [c.name for c in model.coordinates if c.role != PASSIVE]
    if sorted(engine.names) != sorted(moving):
        failures.append(Failure(file, "coordinates",
                                f"{file}: coordinates {', '.join(engine.names)}; expected the "
                                f"moving ones {', '.join(moving)}"))  # fmt: skip
    return count_check(f"moco: {file} in a plain MocoStudy", GROUP, "failures", failures,
                       {"coordinates": list(engine.names)})  # fmt: skip


def _mass_row(file: str, engine, model: RobotModel, wrist=None) -> CheckResult:
    """Every body's mass properties against the model's; with the auxiliary wrist body
    (``wrist``), the ring holds the share of its own the body does not, and the body the
    rest, as in the .osim."""
    failures = []
    inertials = {b.name: b.inertial for b in model.bodies}
    if wrist is not None:
        inertials |= {wrist.ring: wrist.ring_inertial, wrist.name: wrist.inertial}
    for name, found in sorted(engine.mass_properties().items()):
        inertial = inertials.get(name)
        mass, com, inertia = ((0.0, np.zeros(3), np.zeros((3, 3))) if inertial is None else
                              (inertial.mass, inertial.com, inertial.inertia))  # fmt: skip
        if name not in inertials or not (found.mass == mass and np.array_equal(found.com, com)
                                         and np.array_equal(found.inertia, inertia)):
            failures.append(Failure(file, f"body {name}",
                                    f"{file}: body {name}: mass {found.mass!r} kg, COM "
                                    f"{found.com.tolist()}, inertia {found.inertia.tolist()}; "
                                    f"the model's: {mass!r} kg, {np.asarray(com).tolist()}, "
                                    f"{np.asarray(inertia).tolist()}"))  # fmt: skip
    return count_check(f"moco mass properties: model ~ {file}", GROUP, "bodies", failures)


def _osim_components(tree, kind: str) -> dict[str, str]:
    path = "Model/ForceSet/objects" if kind == "force" else "Model/ConstraintSet/objects"
    objects = tree.find(path)
    return {} if objects is None else {e.get("name"): e.tag for e in objects
                                       if isinstance(e.tag, str)}  # fmt: skip


def _forces_row(ctx: Context, file: str, engine, model: RobotModel) -> CheckResult:
    failures = []
    if "osim" in ctx.trees:
        osim_file = ctx.files["osim"]
        for kind in ("force", "constraint"):
            ours, theirs = engine.components(kind), _osim_components(ctx.trees["osim"], kind)
            if ours != theirs:
                lost = sorted(set(theirs.items()) - set(ours.items()))
                added = sorted(set(ours.items()) - set(theirs.items()))
                failures.append(Failure(file, f"{kind}s",
                                        f"{file}: its {kind}s differ from {osim_file}'s: "
                                        f"missing {lost}, extra {added}"))  # fmt: skip
    efforts = {c.name: c.effort for c in model.coordinates if c.effort > 0}
    bounds = engine.actuator_bounds()
    held = {coordinate: (low, high) for coordinate, low, high in bounds.values()}
    for coordinate, effort in sorted(efforts.items()):
        if held.get(coordinate) != (-effort, effort):
            failures.append(Failure(file, f"actuator of {coordinate}",
                                    f"{file}: the actuator of {coordinate} is bounded to "
                                    f"{held.get(coordinate)}; its effort limit is "
                                    f"+-{effort:g}"))  # fmt: skip
    return count_check(f"moco forces, constraints and actuator limits: {file}", GROUP,
                       "failures", failures, {"actuators": bounds})  # fmt: skip


def run(ctx: Context) -> list[CheckResult]:
    if ROLE not in ctx.files or ctx.expected is None:
        return []
    from meii_model.engines import opensim_moco

    file, path, model = ctx.files[ROLE], ctx.path(ROLE), ctx.expected
    try:
        engine = opensim_moco.load(path)
    except Exception as exc:  # noqa: BLE001 - a file OpenSim cannot load is the verdict
        failure = Failure(file, "file", f"{file}: OpenSim cannot load it: {first_line(exc)}")
        return [count_check(f"moco: {file} in a plain MocoStudy", GROUP, "failures", [failure])]
    q = fixed_configurations(ctx, model)
    rows = [_accepted(file, path, engine, model)]
    found = _frames(ctx, engine, q)
    for against, expected in _expected_frames(ctx, q):
        rows += _pose_rows(ctx, file, found, expected, against)
    errors = np.abs(engine.constraint_errors(q))
    worst = float(errors.max(initial=0.0))
    failures = () if worst <= tolerances.CLOSURE else (
        Failure(file, "closures", f"{file}: getQErr {worst:.3e} m > {tolerances.CLOSURE:g} m",
                int(np.argmax(errors.max(axis=1)))),)  # fmt: skip
    rows.append(CheckResult(f"moco closures: {file} getQErr", GROUP, worst, tolerances.CLOSURE,
                            "m", failures))  # fmt: skip
    rows += _dynamics_rows(ctx, file, engine, model, q)
    rows.append(_mass_row(file, engine, model, ctx.wrist))
    rows.append(_forces_row(ctx, file, engine, model))
    return rows


__all__ = ["fixed_configurations", "run"]
