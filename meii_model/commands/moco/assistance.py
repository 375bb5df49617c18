"""The assistance study: how much of a person's effort the exo takes, by MocoInverse.

On a coupled folder (``meii-model couple``), the study's model is the coupled model made
ready for Moco (:func:`study_model`):

- every locked joint of the person and of the exo a WeldJoint where it stands
  (:func:`meii_model.writers.moco.weld_locked_joints`, the child frames placed by OpenSim's
  own pose of the coupled model: any joint type, any coordinate function); forces and
  constraints on those coordinates (the person's actuators on joints that no longer move)
  are left out;
- each cuff a **WeldConstraint** between the cuff's two frames (the bushing's): with the
  motion prescribed, a compliant cuff's force would be fixed by the kinematics, leaving the
  motors no way to carry any of the person's load; a rigid cuff's force is an unknown of
  the problem (a Lagrange multiplier). A cuff whose two bodies are both welded to ground
  carries nothing and is left out;
- the person's actuators: its muscles where the model has them, and a reserve
  CoordinateActuator (1 N m per unit control) on every free coordinate of the person; the
  exo's five motors as they are (controls within +-1 times their effort limits); meshes
  are left out (Moco needs none).

The motion (the exo's from the recording, the person's mapped through ``coupling.json``'s
Table 4 mapping or read from ``--human-motion``) is prescribed, and MocoInverse minimises
the person's squared controls plus :data:`EXO_WEIGHT` times the motors', plus
:data:`MULTIPLIER_WEIGHT` times the squared multipliers (cuff forces and the loops' loads):
the smallest cuff forces among those that realise the motion, which also keeps the rigid
cuffs from carrying load where the person's and the exo's axes do not quite meet (a
misaligned rigid cuff would otherwise be a structure that holds the arm with no actuator).
It is solved twice: the motors bounded to 0 (a passive exo the person carries) and free
within their limits (assisting).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.commands.inverse_dynamics import solved_recording
from meii_model.commands.moco import outputs
from meii_model.commands.moco.exo import check_span, limit_report, motor_actuators
from meii_model.commands.moco.solve import (
    MAX_ITERATIONS,
    SolveResult,
    SolverSettings,
    solve_inverse,
)
from meii_model.commands.moco.tables import (
    coordinate_paths,
    kinematics_table,
    worst_constraint_errors,
)
from meii_model.engines._common import SAFE_PARSER
from meii_model.engines.opensim_engine import captured_log, opensim_module
from meii_model.errors import InputError, StudyFailed
from meii_model.kinematics.rps import VARIABLE_INDEX
from meii_model.kinematics.serial import COORDINATE_INDEX
from meii_model.kinematics.serial_map import rps_from_serial
from meii_model.robot import physics
from meii_model.writers._format import fmt, xml_bytes
from meii_model.writers.build_folder import BuildFolder
from meii_model.writers.moco import weld_locked_joints

#: The mesh of the assistance study (s).
MESH_INTERVAL = 0.05
#: Weight of the motors' squared controls (each control: force / effort limit) against
#: the person's (reserves: N m; muscles: excitation): low, so that the motors take what
#: they can.
EXO_WEIGHT = 0.01
#: Weight of the squared Lagrange multipliers (N, N m) in the objective (module docstring).
MULTIPLIER_WEIGHT = 0.01
#: The person's reserve actuators: N m per unit control, and the control bound.
RESERVE_FORCE = 1.0
RESERVE_LIMIT = 1000.0
#: The model the study solves, written into OUT.
MODEL_NAME = "exo_human_moco.osim"
TORQUES_PLOT = "human_torques.png"
#: coupling.json's roles and the exo quantity each maps: q6, q8 (serial), alpha, beta (RPS).
ROLE_SOURCES = {"elbow": ("q", COORDINATE_INDEX["elbow_flexion"]),
                "pro_sup": ("q", COORDINATE_INDEX["forearm_pronation"]),
                "wrist_flexion": ("rps", VARIABLE_INDEX["alpha"]),
                "wrist_deviation": ("rps", VARIABLE_INDEX["beta"])}  # fmt: skip
SOLVES = ("passive", "active")


# --------------------------------------------------------------------------------------
# The study's model.


def _grounded_bodies(model: etree._Element) -> set[str]:
    """Bodies held to ground by WeldJoints only (ground included, as "ground")."""
    parent_of = {}
    for joint in model.find("JointSet/objects"):
        if joint.tag != "WeldJoint":
            continue
        frames = {f.get("name"): (f.findtext("socket_parent") or "").strip()
                  for f in joint.iterfind("frames/PhysicalOffsetFrame")}  # fmt: skip
        parent = (joint.findtext("socket_parent_frame") or "").strip()
        child = (joint.findtext("socket_child_frame") or "").strip()
        parent_of[_body(frames.get(child, child))] = _body(frames.get(parent, parent))
    grounded = {"ground"}
    changed = True
    while changed:
        changed = False
        for child, parent in parent_of.items():
            if parent in grounded and child not in grounded:
                grounded.add(child)
                changed = True
    return grounded


def _body(path: str) -> str:
    return path.rstrip("/").rsplit("/", 1)[-1]


def _rigid_cuffs(model: etree._Element, cuff_names: list[str]) -> dict[str, str]:
    """Each cuff's BushingForce as a WeldConstraint between the same two frames; name ->
    "rigid" or why it was left out."""
    forces = model.find("ForceSet/objects")
    constraints = model.find("ConstraintSet/objects")
    if constraints is None:
        constraints = etree.SubElement(etree.SubElement(model, "ConstraintSet",
                                                        name="constraintset"), "objects")
    grounded = _grounded_bodies(model)
    out = {}
    for name in cuff_names:
        bushing = next((f for f in forces if f.get("name") == f"{name}_cuff"), None)
        if bushing is None:
            raise InputError(f"the coupled model has no cuff {name}_cuff")
        frames = list(bushing.iterfind("components/PhysicalOffsetFrame"))
        bodies = {_body((f.findtext("socket_parent") or "").strip()) for f in frames}
        forces.remove(bushing)
        if bodies <= grounded:
            out[name] = "left out: both its bodies are welded to ground"
            continue
        weld = etree.SubElement(constraints, "WeldConstraint", name=f"{name}_cuff")
        components = etree.SubElement(weld, "components")
        for frame in frames:
            components.append(frame)
        for tag in ("socket_frame1", "socket_frame2"):
            etree.SubElement(weld, tag).text = bushing.findtext(tag)
        out[name] = "rigid"
    return out


def _reserves(model: etree._Element, coordinates: list[str]) -> None:
    forces = model.find("ForceSet/objects")
    for name in coordinates:
        actuator = etree.SubElement(forces, "CoordinateActuator", name=f"{name}_reserve")
        etree.SubElement(actuator, "min_control").text = fmt(-RESERVE_LIMIT)
        etree.SubElement(actuator, "max_control").text = fmt(RESERVE_LIMIT)
        etree.SubElement(actuator, "coordinate").text = name
        etree.SubElement(actuator, "optimal_force").text = fmt(RESERVE_FORCE)


def study_model(coupled: Path, cuffs: list[str], exo_coordinates: set[str]):
    """The Moco model of the assistance study (module docstring) as an element tree, the
    cuffs' handling, the person's free coordinates and whether it has muscles."""
    from meii_model.engines.opensim_moco import joint_transforms

    measured = joint_transforms(coupled)
    root = etree.parse(str(coupled), SAFE_PARSER).getroot()
    dropped: list[str] = []

    def drop(element) -> bool:
        dropped.append(element.get("name"))
        return True

    try:
        root = weld_locked_joints(root, lambda joint, _: measured[joint.get("name")], drop)
    except ValueError as exc:
        raise InputError(f"{coupled}: cannot make it ready for Moco: {exc}") from None
    model = root.find("Model")
    for geometry in list(model.iter("attached_geometry")):
        geometry.getparent().remove(geometry)
    handled = _rigid_cuffs(model, cuffs)
    free = [c.get("name") for c in model.iter("Coordinate")
            if c.get("name") not in exo_coordinates]  # fmt: skip
    muscles = any(str(f.tag).endswith("Muscle") for f in model.find("ForceSet/objects"))
    _reserves(model, free)
    return root, handled, free, muscles, dropped


# --------------------------------------------------------------------------------------
# The person's motion.


def mapped_motion(report: dict, q: np.ndarray, params) -> dict[str, np.ndarray]:
    """The person's coordinates from the exo's (Table 4 through ``coupling.json``'s
    ``mapping``: human = zero + sign * exo)."""
    rps = rps_from_serial(q[:, 8:17], params)
    out = {}
    for role, (kind, k) in ROLE_SOURCES.items():
        entry = report["mapping"][role]
        exo = q[:, k] if kind == "q" else rps[:, k]
        out[entry["human"]] = math.radians(entry["human_at_exo_zero_deg"]) + entry["sign"] * exo
    return out


def exo_following(report: dict, human: dict[str, np.ndarray], recording, exo_model):
    """The exo's motion that follows the person's: q6, q8, alpha and beta from the person's
    coordinates through the mapping (exo = (human - zero) / sign), the ring's xc at the
    subject's neutral setting (a hand cannot slide along the forearm as the ring can), the
    wrist solved as ``meii-model motion`` solves an anatomical recording. A frame the exo
    cannot reach is an InputError naming it."""
    from meii_model.commands.motion import ANATOMICAL, Recording, model_info, solve_motion
    from meii_model.robot.subject import neutral_xc

    ok = recording.ok
    time = recording.recording.time[ok]
    columns = []
    for role in ("elbow", "pro_sup", "wrist_flexion", "wrist_deviation"):
        entry = report["mapping"][role]
        zero = math.radians(entry["human_at_exo_zero_deg"])
        columns.append((human[entry["human"]] - zero) / entry["sign"])
    xc = neutral_xc(exo_model.subject, exo_model.params)
    values = np.column_stack([*columns, np.full(time.shape, xc)])
    following = Recording(recording.recording.path, ANATOMICAL,
                          ("time", "elbow_rad", "forearm_rad", "alpha_rad", "beta_rad", "xc_m"),
                          time, values, recording.recording.lines[ok])  # fmt: skip
    motion = solve_motion(following, model_info(exo_model), exo_model.params)
    if motion.bad_count:
        first = motion.bad_rows(1)[0]
        raise InputError(f"the exo cannot follow the person's motion at {first} (the exo's "
                         f"wrist at the neutral xc = {xc:.4g} m)")  # fmt: skip
    return motion.q


def read_human_motion(path: Path, time: np.ndarray, names: list[str]) -> dict[str, np.ndarray]:
    """The person's free coordinates from an OpenSim ``.mot`` (columns named by coordinate
    or by ``<path>/value``; degrees when its header says ``inDegrees=yes``), at ``time``."""
    osim = opensim_module()
    if not Path(path).is_file():
        raise InputError(f"--human-motion {path}: no such file")
    with captured_log():
        try:
            table = osim.TimeSeriesTable(str(path))
        except RuntimeError as exc:
            raise InputError(f"--human-motion {path}: OpenSim cannot read it "
                             f"({' '.join(str(exc).split())[:200]})") from None  # fmt: skip
    degrees = table.hasTableMetaDataKey("inDegrees") and \
        table.getTableMetaDataAsString("inDegrees").strip().lower() == "yes"  # fmt: skip
    labels = list(table.getColumnLabels())
    by_name = {label.removesuffix("/value").rsplit("/", 1)[-1]: label for label in labels}
    source_time = np.array(table.getIndependentColumn(), dtype=float)
    if source_time.size < 2 or time[0] < source_time[0] - 1e-9 or \
            time[-1] > source_time[-1] + 1e-9:  # fmt: skip
        raise InputError(f"--human-motion {path}: covers {source_time[0]:g} .. "
                         f"{source_time[-1]:g} s; the recording {time[0]:g} .. {time[-1]:g} s")
    out = {}
    for name in names:
        if name in by_name:
            column = table.getDependentColumn(by_name[name]).to_numpy()
            values = np.radians(column) if degrees else column
            out[name] = np.interp(time, source_time, values)
    if not out:
        raise InputError(f"--human-motion {path}: no column for the person's coordinates "
                         f"{', '.join(names)}; found {', '.join(labels[:8])}")  # fmt: skip
    return out


# --------------------------------------------------------------------------------------
# The two solves and what they say.


def effort(result: SolveResult, reserves: dict[str, str],
           muscles: tuple[str, ...] = ()) -> tuple[float, dict]:  # fmt: skip
    """The person's effort: the time mean of the sum of its squared controls (the reserves'
    in N m, so that without muscles it is the sum of squared joint torques, N^2 m^2; a
    muscle's excitation, 0 .. 1), and each reserve torque's RMS (N m)."""
    time = result.time
    duration = time[-1] - time[0]
    torques = {name: result.controls(path) * RESERVE_FORCE for name, path in reserves.items()}
    squared = [t**2 for t in torques.values()] + [result.controls(m) ** 2 for m in muscles]
    total = sum(np.trapezoid(c, time) for c in squared) / duration
    rms = {name: float(np.sqrt(np.trapezoid(t**2, time) / duration))
           for name, t in torques.items()}  # fmt: skip
    return float(total), rms


def cuff_forces(result: SolveResult, constraint_names: list[str], cuffs: list[str]) -> dict:
    """Peak and RMS magnitude of each rigid cuff's force (N) and moment (N m): its weld's
    Lagrange multipliers (Simbody: the three rotational, then the three translational)."""
    solution = result.solution
    names = [solution.getMultiplierNames()[i] for i in range(solution.getNumMultipliers())]
    by_constraint: dict[int, list[str]] = {}
    for name in names:
        cid = int(name.split("cid", 1)[1].split("_", 1)[0])
        by_constraint.setdefault(cid, []).append(name)
    groups = [by_constraint[k] for k in sorted(by_constraint)]
    if len(groups) != len(constraint_names):
        return {}
    out = {}
    time = result.time
    duration = time[-1] - time[0]
    for constraint, group in zip(constraint_names, groups, strict=True):
        cuff = constraint.removesuffix("_cuff")
        if cuff not in cuffs or len(group) != 6:
            continue
        values = np.column_stack([solution.getMultiplierMat(n).ravel() for n in group])
        moment, force = (np.linalg.norm(values[:, :3], axis=1),
                         np.linalg.norm(values[:, 3:], axis=1))  # fmt: skip
        out[cuff] = {
            "peak_force_n": float(force.max()), "peak_moment_nm": float(moment.max()),
            "rms_force_n": float(np.sqrt(np.trapezoid(force**2, time) / duration)),
            "rms_moment_nm": float(np.sqrt(np.trapezoid(moment**2, time) / duration)),
        }  # fmt: skip
    return out


def plot_torques(path: Path, results: dict[str, SolveResult], reserves: dict[str, str],
                 title: str) -> None:  # fmt: skip
    plt = outputs.figure()
    fig, axes = plt.subplots(len(reserves), 1, figsize=(7, 2 * len(reserves) + 1), sharex=True)
    axes = np.atleast_1d(axes)
    styles = {"passive": ("C3", "exo passive (motors off)"), "active": ("C0", "exo assisting")}
    for ax, (name, control) in zip(axes, reserves.items(), strict=True):
        for solve, result in results.items():
            color, label = styles[solve]
            ax.plot(result.time, result.controls(control) * RESERVE_FORCE, color=color,
                    label=label)  # fmt: skip
        ax.set_ylabel(f"{name}\n(N m)", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title(title, fontsize=9)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    outputs.save_figure(fig, path)


def _configure(motors: dict, passive: bool):
    osim = opensim_module()

    def configure(study) -> None:
        problem = study.updProblem()
        goal = osim.MocoControlGoal.safeDownCast(problem.updGoal("excitation_effort"))
        for actuator in motors.values():
            goal.setWeightForControl(actuator.path, EXO_WEIGHT)
            if passive:
                problem.setControlInfo(actuator.path, osim.MocoBounds(0.0, 0.0))

    return configure


def _model_processor_model(path: Path, muscles: bool):
    """The study's ``opensim.Model``: with muscles, the DeGroote-Fregly muscles MocoInverse
    works with (tendons rigid, passive fibre forces off)."""
    osim = opensim_module()
    if not muscles:
        model = osim.Model(str(path))
        model.initSystem()
        return model
    processor = osim.ModelProcessor(str(path))
    processor.append(osim.ModOpReplaceMusclesWithDeGrooteFregly2016())
    processor.append(osim.ModOpIgnoreTendonCompliance())
    processor.append(osim.ModOpIgnorePassiveFiberForcesDGF())
    model = processor.process()
    model.initSystem()
    return model


def run(recording, folder: Path, out, human_motion: Path | None = None,
        source: str | None = None, skip_bad: bool = False, mesh_interval: float | None = None,
        threads: int = 0, max_iterations: int | None = None,
        settings: SolverSettings | None = None, force: bool = False,
        progress=None) -> tuple[Path, dict]:  # fmt: skip
    """The assistance study of ``recording`` on the coupled folder ``folder``."""
    from meii_model.commands.coupling.couple import COUPLED_NAME, EXO_FOLDER, REPORT_NAME

    settings = settings or SolverSettings(mesh_interval or MESH_INTERVAL, threads=threads,
                                          max_iterations=max_iterations or MAX_ITERATIONS,
                                          multiplier_weight=MULTIPLIER_WEIGHT)  # fmt: skip
    outputs.check_output(out, force, {"RECORDING": Path(recording), "--model": folder,
                                      "--human-motion": human_motion})  # fmt: skip
    report = json.loads((folder / REPORT_NAME).read_text(encoding="utf-8"))
    try:
        exo_model = BuildFolder.open(folder / EXO_FOLDER).model
    except InputError as exc:
        raise InputError(f"--model {folder}: its exo build: {exc}") from None
    if progress:
        progress("reading the recording")
    motion = solved_recording(recording, exo_model, source, skip_bad)
    ok = motion.ok
    time, q = motion.recording.time[ok], motion.q[ok]
    span = check_span(time, settings.mesh_interval, recording)
    renamed = report.get("renamed", {})
    exo_names = {renamed.get(c.name, c.name): c.name for c in exo_model.coordinates}
    # the exo's wrist body (its coordinates the RPS variables of the motion), not the person's
    exo_names |= {renamed.get(n, n): n for n in physics.WRIST_COORDINATES}
    cuffs = sorted(report.get("cuffs", {}))
    if progress:
        progress("making the coupled model ready for Moco")
    root, handled, free, muscles, dropped = study_model(folder / COUPLED_NAME, cuffs,
                                                        set(exo_names))  # fmt: skip
    human = (mapped_motion(report, q, exo_model.params) if human_motion is None else
             read_human_motion(human_motion, time, free))  # fmt: skip
    missing = [report["mapping"][r]["human"] for r in ROLE_SOURCES
               if report["mapping"][r]["human"] not in human]  # fmt: skip
    if missing:
        raise InputError(f"--human-motion {human_motion}: no column for {', '.join(missing)}")
    q = exo_following(report, human, motion, exo_model)
    return outputs.write_folder(out, force, {}, lambda work: _solve_and_write(
        work, root, handled, free, muscles, dropped, human, exo_names, time, q, span,
        settings, motion, report, human_motion, progress))  # fmt: skip


def _solve_and_write(work: Path, root, handled, free, muscles, dropped, human, exo_names,
                     time, q, span, settings, motion, report, human_motion, progress) -> dict:
    model_path = work / MODEL_NAME
    model_path.write_bytes(xml_bytes(root))
    with captured_log():
        model = _model_processor_model(model_path, muscles)
    paths = coordinate_paths(model)
    wrist = physics.wrist_values(q)
    values = {name: (wrist[:, physics.WRIST_COORDINATES.index(exo_names[name])]
                     if exo_names[name] in physics.WRIST_COORDINATES else
                     q[:, COORDINATE_INDEX[exo_names[name]]])
              for name in paths if name in exo_names}  # fmt: skip
    fixed = []
    for name in paths:
        if name not in values:
            if name in human:
                values[name] = human[name]
            else:  # a free coordinate no motion sets: held at its default
                values[name] = np.full(time.shape, model.getCoordinateSet().get(name)
                                       .getDefaultValue())  # fmt: skip
                fixed.append(name)
    table = kinematics_table(model, time, values)
    motors = motor_actuators(model)
    forces = model.getForceSet()
    reserves = {name: forces.get(f"{name}_reserve").getAbsolutePathString() for name in free}
    muscle_paths = tuple(model.getMuscles().get(i).getAbsolutePathString()
                         for i in range(model.getMuscles().getSize()))  # fmt: skip
    constraints = model.getConstraintSet()
    constraint_names = [constraints.get(i).getName() for i in range(constraints.getSize())]
    results: dict[str, SolveResult] = {}
    for solve in SOLVES:
        result = solve_inverse(model, table, span, settings, _configure(motors, solve == "passive"),
                               label=f"{solve} exo", progress=progress, assemble=False)  # fmt: skip
        if not result.success:
            if solve == "active":
                from meii_model.commands.moco.exo import cannot_follow

                cannot_follow(result, motors, f"{motion.recording.path} (assisting)")
            raise StudyFailed(f"Moco did not solve {motion.recording.path} with the exo "
                              f"passive: {result.reason()}")  # fmt: skip
        result.solution.write(str(work / f"solution_{solve}.sto"))
        results[solve] = result
    title = (f"{Path(motion.recording.path).name} on {report['human']['model']}: the "
             "person's joint torques")  # fmt: skip
    plot_torques(work / TORQUES_PLOT, results, reserves, title)
    efforts = {solve: effort(results[solve], reserves, muscle_paths) for solve in SOLVES}
    peak = max(float(np.max(np.abs(results["active"].controls(a.path)))) for a in motors.values())
    passive_effort, active_effort = efforts["passive"][0], efforts["active"][0]
    solves = {}
    for solve, result in results.items():
        errors = worst_constraint_errors(model, result.solution)
        solves[solve] = {
            "success": result.success, "status": result.status,
            "iterations": result.iterations, "objective": result.objective,
            "wall_time_s": result.wall_time,
            "constraint_error": errors,
            "human_torque_rms_nm": efforts[solve][1],
            "cuff_forces": cuff_forces(result, constraint_names, list(handled)),
        }  # fmt: skip
    return {
        "study": "assistance",
        "coupled": {"human": report["human"]["model"], "side": report["human"]["side"],
                    "built_in_arm": bool(report["human"].get("built_in")),
                    "model": MODEL_NAME, "cuffs": handled, "left_out": dropped,
                    "human_actuators": ("muscles and reserves" if muscles else
                                        "reserve CoordinateActuators"),
                    "human_coordinates": free, "held_at_default": fixed},
        "input": Path(motion.recording.path).name, "source": motion.recording.source,
        "human_motion": (str(Path(human_motion).name) if human_motion is not None else
                         "the recording through coupling.json's mapping (Table 4)"),
        "frames": int(time.size), "skipped_rows": motion.bad_count, "time_range_s": list(span),
        "solver": settings.as_dict(),
        "mesh": {"interval_s": settings.mesh_interval, "intervals": results["active"].intervals,
                 "points": int(results["active"].time.size)},
        "objective_weights": {"human_controls": 1.0, "exo_controls": EXO_WEIGHT,
                              "lagrange_multipliers": MULTIPLIER_WEIGHT,
                              "reserve_n_m_per_control": RESERVE_FORCE},
        "human_effort_passive_exo": passive_effort,
        "human_effort_active_exo": active_effort,
        "human_effort_unit": ("mean over time of the sum of the person's squared controls: "
                              "its joint torques (N m)" + (" and its muscles' excitations"
                                                          if muscles else "") + ", squared"),
        "human_effort_reduction": 1.0 - active_effort / passive_effort if passive_effort else None,
        "exo_peak_force_fraction": peak,
        "exo_limits": limit_report(results["active"], motors),
        "solves": solves,
        "success": all(r.success for r in results.values()),
        "wall_time_s": sum(r.wall_time for r in results.values()),
        "plot": TORQUES_PLOT,
    }  # fmt: skip


__all__ = ["EXO_WEIGHT", "MESH_INTERVAL", "MULTIPLIER_WEIGHT", "cuff_forces", "effort",
           "mapped_motion", "read_human_motion", "run", "study_model"]  # fmt: skip
