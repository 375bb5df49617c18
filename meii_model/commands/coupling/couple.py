"""``meii-model couple``: fit the exo to a person's arm and write the coupled model.

The output folder is written as a build's is (:mod:`meii_model.files.output_folder`: under a lock,
in a marked work folder beside it, renamed into place without replacing what appeared there
meanwhile, a killed run repaired by the next); it replaces an existing folder only with
``force``, and only a previous coupling holding nothing but the files its ``coupling.json``
lists (``files``):

- ``exo_human.osim``: the coupled model (:mod:`.assemble`);
- ``subject.toml``: the fitted settings, a file ``meii-model build --config`` accepts;
- ``exo/``: the exo's own build from that file (``meii_model.commands.build.build``);
- ``coupling.json``: the report (:func:`report`); ``Geometry/``: the human's meshes found.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meii_model.commands.coupling import assemble_mjcf
from meii_model.commands.coupling.arm import write_arm
from meii_model.commands.coupling.assemble import GEOMETRY, coupled_element, cuff_placements
from meii_model.commands.coupling.compat import Pair, analyse
from meii_model.commands.coupling.exo import exo_axes
from meii_model.commands.coupling.fit import REACH_TOLERANCE, UNKNOWNS, fit, misalignment
from meii_model.commands.coupling.human import HumanArm, quiet, read_human
from meii_model.commands.coupling.human_mjcf import is_mjcf, read_human_mjcf
from meii_model.commands.coupling.options import ROLES, CouplingOptions, load_options
from meii_model.commands.number_text import format_number
from meii_model.errors import InputError, MeiiError
from meii_model.files import output_folder
from meii_model.robot.model import ARMS, build_model
from meii_model.robot.subject import (
    SCHEMA,
    BodySize,
    SubjectSettings,
    load_subject_file,
)
from meii_model.writers._format import xml_bytes
from meii_model.writers.build_folder import BuildFolder

COUPLED_NAME = "exo_human.osim"
SUBJECT_NAME = "subject.toml"
REPORT_NAME = "coupling.json"
EXO_FOLDER = "exo"
#: The exo's anatomical coordinates (Table 4) and the roles they drive.
EXO_COORDINATES = {
    "elbow": "elbow_flexion (q6)",
    "pro_sup": "forearm_pronation (q8)",
    "wrist_flexion": "alpha",
    "wrist_deviation": "beta",
}


@dataclass(frozen=True)
class CoupleResult:
    out_dir: Path
    report: dict
    pair: object  # meii_model.commands.coupling.compat.Pair: exo, arm and cuffs, for analyses


#: The report's ``tool``: a folder whose report says so was written by this command.
TOOL = "meii-model couple"
#: A coupling's report is larger than this only when this tool did not write it.
REPORT_LIMIT = 64 << 20


def _listed_paths(folder: Path) -> set[str] | None:
    """The relative paths a coupling's ``coupling.json`` lists (``files``, with itself and
    what ``meii-model validate`` may add to its exo build), or None when the folder holds no
    report this tool wrote."""
    from meii_model.files.output_folder import TOOL_EXTRAS, report_files

    listed = report_files(folder, REPORT_NAME, TOOL, REPORT_LIMIT)
    if listed is None:
        return None
    return {*listed, *(f"{EXO_FOLDER}/{extra}" for extra in TOOL_EXTRAS)}


def coupling_kind():
    """The output kind of ``couple`` for :mod:`meii_model.files.output_folder`."""
    from meii_model.files.output_folder import OutputKind

    return OutputKind("coupling", REPORT_NAME, _listed_paths)


def _written_files(work: Path) -> list[str]:
    """Every file in the work folder (its marker aside), relative, sorted."""
    from meii_model.files.output_folder import WORK_MARKER

    found = []
    for root, _dirs, files in os.walk(work):
        for name in files:
            relative = (Path(root) / name).relative_to(work).as_posix()
            if relative != WORK_MARKER:
                found.append(relative)
    return sorted(found)


def _subject_toml(settings: SubjectSettings, size: BodySize, source: str) -> str:
    """The fitted settings in the subject file's keys and units (examples/subject.toml)."""
    lines = [f"# Subject settings fitted by meii-model couple to {source}.",
             "# meii-model build --config this-file reproduces the exo of the coupled model.",
             ""]  # fmt: skip
    values = settings.as_dict()
    for table, keys in SCHEMA.items():
        lines.append(f"[{table}]")
        for key, (field, rng) in keys.items():
            value = values[field]
            if value is None:
                continue
            shown = math.degrees(value) if rng.unit == "deg" else value
            shown = min(max(shown, rng.lower), rng.upper)
            lines.append(f"{key} = {float(shown)!r}")
        lines.append("")
    lines += ["[body]", f"height_m = {float(size.height)!r}", f"mass_kg = {float(size.mass)!r}", ""]
    return "\n".join(lines)


def _counterweight(model, human: HumanArm, frame0: np.ndarray) -> float:
    """q7 that balances, about the elbow axis, the exo's forearm side and the human's forearm
    and hand (their static moment along the forearm x4 at the fitted pose), within its range."""
    poses = {k: v[0] for k, v in model.link_poses(model.default_q).items()}
    forearm = poses["forearm"]
    x4, origin = forearm[:3, 0], forearm[:3, 3] + frame0
    carried = {"forearm", "wrist_base", "slider1", "slider2", "slider3", "rail1", "rail2",
               "rail3", "bearing_housing1", "wrist_ring", "handle"}  # fmt: skip
    moment = human.distal_mass * (x4 @ (human.distal_com - origin))
    for body in model.bodies:
        if body.name in carried and body.inertial is not None:
            pose = poses[body.name]
            com = pose[:3, :3] @ body.inertial.com + pose[:3, 3] + frame0
            moment += body.inertial.mass * (x4 @ (com - origin))
    weight = model.body("counterweight").inertial
    pose = poses["counterweight"]
    at_zero = x4 @ (pose[:3, :3] @ weight.com + pose[:3, 3] + frame0 - origin) + \
        model.subject.counterweight  # its COM along x4 with q7 = 0  # fmt: skip
    spec = model.coordinate("counterweight")
    q7 = (moment + weight.mass * at_zero) / weight.mass  # m (at_zero - q7) + moment = 0
    return float(min(max(q7, spec.lower), spec.upper))


def report(human: HumanArm, model, exo, values, frame0, fitted, coupled, options) -> dict:
    pairs, grip = misalignment(exo, human, frame0, values)
    mapping = {}
    subject = model.subject
    exo_reference = {"elbow": subject.elbow_flexion, "pro_sup": subject.forearm_pronation,
                     "wrist_flexion": subject.wrist_flexion,
                     "wrist_deviation": subject.wrist_deviation}  # fmt: skip
    for role in ROLES:
        info = human.coordinates[role]
        sign = pairs[role]["sign"]
        zero = info.reference - sign * exo_reference[role]  # human value at exo coordinate 0
        mapping[role] = {
            "exo": EXO_COORDINATES[role],
            "human": info.name,
            "sign": sign,
            "human_at_exo_zero_deg": math.degrees(zero),
            "formula": f"{info.name} = {math.degrees(zero):.4f} deg {'+' if sign > 0 else '-'} "
                       f"{EXO_COORDINATES[role].split()[0]}",
        }
    mapping["elbow"]["human_at_full_extension_deg"] = math.degrees(
        human.coordinates["elbow"].reference + pairs["elbow"]["sign"] *
        (math.radians(-90.0) - exo_reference["elbow"]))  # fmt: skip
    return {
        "human": {
            "file": human.path.name, "model": human.model_name, "family": human.family,
            "side": human.side, "bodies": human.bodies,
            "coordinates": {
                role: {"name": c.name, "reference_deg": math.degrees(c.reference),
                       "range_deg": [math.degrees(c.lower), math.degrees(c.upper)],
                       "locked_in_file": c.locked, "clamped": c.clamped,
                       "handling": ("unlocked in the coupled model" if c.locked else "free")
                       + ("; its range stays a hard limit of the assembler" if c.clamped else "")}
                for role, c in human.coordinates.items()
            },
            "locked_in_coupled_model": list(human.locked_elsewhere),
            "held_still_by": ("OpenSim's coordinate locks" if human.engine == "opensim" else
                              "their joints removed at the reference pose"),
            "segments_m": {"upper_arm": human.upper_arm_length, "forearm": human.forearm_length},
            "shoulder_m": human.shoulder.tolist(), "elbow_centre_m": human.elbow_centre.tolist(),
            "wrist_centre_m": human.wrist_centre.tolist(), "grip_m": human.grip_point.tolist(),
            "grip_body": human.grip_body,
            **coupled.meshes.report(),
            "shoulder_estimated": human.shoulder_estimated,
        },
        "engine": human.engine,
        "coupled_model": COUPLED_NAME if human.engine == "opensim" else (
            assemble_mjcf.COUPLED_MJCF),
        "frame0_in_ground_m": frame0.tolist(),
        "frame0_in_world": _frame0_in_world(human, frame0),
        "fitted": {
            "values": {k: (math.degrees(v) if k in ("cart_rotation", "shoulder_abduction",
                                                     "elbow_flexion", "forearm_pronation")
                           else v) for k, v in fitted.values.items()},
            "units": {k: ("deg" if k in ("cart_rotation", "shoulder_abduction", "elbow_flexion",
                                         "forearm_pronation") else "m") for k in UNKNOWNS},
            "at_bound": list(fitted.at_bound),
            "counterweight_m": model.subject.counterweight,
        },
        "misalignment": {
            role: {k: v for k, v in pair.items() if k != "exo_axis"} for role, pair in pairs.items()
        },
        "grip_offset_m": {"vector": grip.tolist(), "length": float(np.linalg.norm(grip))},
        "mapping": mapping,
        "cuffs": {
            c.name: {"exo_body": c.exo_body, "human_body": c.human_body,
                     "point_in_ground_m": c.point.tolist(),
                     "in_exo_body_m": c.in_exo[:3, 3].tolist(),
                     "in_human_body_m": c.in_human[:3, 3].tolist(),
                     "position": c.cuff.position,
                     "translational_stiffness_n_per_m": c.cuff.translational_stiffness,
                     "rotational_stiffness_nm_per_rad": c.cuff.rotational_stiffness,
                     "translational_damping_ns_per_m": c.cuff.translational_damping,
                     "rotational_damping_nms_per_rad": c.cuff.rotational_damping}
            for c in coupled.cuffs
        },
        "renamed": coupled.renamed,
        "exo_prefix": getattr(coupled, "exo_prefix", None),
    }


def _frame0_in_world(human: HumanArm, frame0: np.ndarray) -> dict:
    """Frame 0 in the human model's world: its origin and its axes (x forward, y up, z to
    the right) as a unit quaternion (w, x, y, z)."""
    from meii_model.writers.mjcf import quaternion

    pose = human.world_from_ground.copy()
    pose[:3, 3] = pose[:3, :3] @ frame0
    return {"position_m": pose[:3, 3].tolist(),
            "quaternion_wxyz": quaternion(pose[:3, :3]).tolist()}  # fmt: skip


def _check_reach(human: HumanArm, exo, values, frame0, fitted, source: str) -> None:
    pairs, grip = misalignment(exo, human, frame0, values)
    problems = [(pairs["elbow"]["distance_m"], "the elbow axes"),
                (pairs["pro_sup"]["distance_m"], "the forearm axes"),
                (float(np.linalg.norm(grip)), "the handle and the grip")]  # fmt: skip
    gap, what = max(problems)
    if gap > REACH_TOLERANCE:
        bound = f"; at the end of its range: {', '.join(fitted.at_bound)}" if fitted.at_bound \
            else ""  # fmt: skip
        raise InputError(
            f"{source}: the exo cannot be set up for this arm: {what} stay {gap:.4f} m "
            f"apart (allowed {REACH_TOLERANCE} m; upper arm {human.upper_arm_length:.3f} m, "
            f"forearm {human.forearm_length:.3f} m){bound}"
        )


def couple(
    human_path: str | Path | None, side: str, config: str | Path | None = None,
    out: str | Path | None = None, coupling: str | Path | None = None,
    elbow_deg: float = 90.0, counterweight: bool = False, force: bool = False,
    compatibility: bool = False, copy_meshes: bool = False,
) -> CoupleResult:  # fmt: skip
    """Fit the exo for ``side`` to the human model at ``human_path`` (None: the embedded arm
    sized by the subject file's ``[body]``), and write the output folder (module text)."""
    from meii_model.files.output_folder import check_target

    if side not in ARMS:
        raise InputError(f"--side {side!r}: allowed values are {', '.join(ARMS)}")
    base, size = load_subject_file(config)
    options: CouplingOptions = load_options(coupling)
    target = Path(os.path.abspath(out if out is not None else Path("build") / f"couple_{side}"))
    for given, name in ((human_path, "--human"), (config, "--config"), (coupling, "--coupling")):
        if given is not None and Path(os.path.abspath(given)).is_relative_to(target):
            raise InputError(f"{name} {given}: inside the output folder {target}, which is "
                             "replaced; copy it elsewhere first")  # fmt: skip
    check_target(target, force, coupling_kind())
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {target}: cannot write into {target.parent} "
                         f"({exc.strerror})") from None  # fmt: skip
    kind = coupling_kind()
    with output_folder.build_lock(target, "--out", kind):
        output_folder.recover(target, kind)
        check_target(target, force, coupling_kind())  # again, under the lock
        work = output_folder.new_work_folder(target)
        try:
            data, pair = _write(work, target, human_path, side, base, size, options,
                                elbow_deg, counterweight, compatibility,
                                copy_meshes)  # fmt: skip
            output_folder.move_into_place(work, target, replace=force, kind=kind)
        except BaseException:
            shutil.rmtree(work, ignore_errors=True)
            raise
    return CoupleResult(target, data, pair)


def _write(work: Path, target: Path, human_path, side, base, size, options, elbow_deg,
           counterweight, compatibility, copy_meshes):  # fmt: skip
    """Fit, couple and write every file of the output into ``work``: (report, pair)."""
    from meii_model.commands.build import build

    if human_path is None:
        source = work / "embedded_arm.osim"
        write_arm(source, side, size)
    else:
        source = Path(human_path)
    if human_path is not None and source.is_file() and is_mjcf(source):
        human = read_human_mjcf(source, side, options, elbow_deg)
    else:
        human = read_human(source, side, options, elbow_deg)
    frame0 = human.shoulder.copy()
    exo = exo_axes(build_model(side, base))
    fitted = fit(exo, human, frame0)
    label = f"--human {human_path}" if human_path is not None else (
        f"the embedded arm ([body] height_m = {size.height!r})")  # fmt: skip
    _check_reach(human, exo, fitted.values, frame0, fitted, label)
    settings = _settings(base, fitted.values)
    if counterweight:
        from dataclasses import replace

        settings = replace(settings, counterweight=_counterweight(
            build_model(side, settings), human, frame0))  # fmt: skip
    subject_file = work / SUBJECT_NAME
    subject_file.write_text(_subject_toml(settings, size, str(human_path or "the embedded "
                                                               "arm")), encoding="utf-8")
    build(side, subject_path=subject_file, out=work / EXO_FOLDER)
    # The exo coupled is the one its own build folder holds: build --config subject.toml.
    model = BuildFolder.open(work / EXO_FOLDER).model
    settings = model.subject
    exo = exo_axes(model)
    values = {name: getattr(settings, name) for name in UNKNOWNS}
    poses = exo.poses({})
    cuffs = cuff_placements(human, poses, frame0, options.cuffs)
    if human.engine == "mujoco":
        coupled = assemble_mjcf.write_coupled(work, target, human, model, frame0, cuffs,
                                              copy_meshes)  # fmt: skip
        load_check = assemble_mjcf.check_loads(work / assemble_mjcf.COUPLED_MJCF)
    else:
        coupled = coupled_element(human, model, frame0, cuffs, target, copy_meshes)
        if coupled.copied_meshes:
            (work / GEOMETRY).mkdir()
            for src, name in coupled.copied_meshes:
                shutil.copyfile(src, work / GEOMETRY / name)
        (work / COUPLED_NAME).write_bytes(xml_bytes(coupled.root))
        load_check = check_loads(work / COUPLED_NAME)
    if human_path is None:
        source.unlink()
    data = report(human, model, exo, values, frame0, fitted, coupled, options)
    data["human"]["built_in"] = human_path is None  # the embedded arm (arm.py), no --human
    data["load_check"] = load_check
    pair = Pair(exo, human, frame0, cuffs,
                {role: m["sign"] for role, m in data["mapping"].items()})  # fmt: skip
    if compatibility:
        data["compatibility"] = analyse(pair)
    data["tool"] = TOOL
    data["files"] = _written_files(work)  # what --force may replace, and nothing else
    (work / REPORT_NAME).write_text(json.dumps(data, indent=2, sort_keys=True) + "\n",
                                    encoding="utf-8")  # fmt: skip
    return data, pair


def _settings(base: SubjectSettings, values: dict[str, float]) -> SubjectSettings:
    from dataclasses import replace

    return replace(base, **values)


def check_loads(path: Path) -> dict:
    """Load and initialise the coupled model in OpenSim; anything it logs at warning level or
    above is an error of this tool (MeiiError)."""
    from meii_model.engines.opensim_engine import captured_log, opensim_module

    osim = opensim_module()
    with captured_log() as sink:
        model = osim.Model(str(path))
        state = model.initSystem()
        log = sink.getString()
    if log.strip():
        raise MeiiError(f"{path.name}: OpenSim logs on loading it: {log.strip().splitlines()[0]}")
    with quiet():
        errors = np.array([state.getQErr().get(i) for i in range(state.getQErr().size())])
    return {"warnings": 0, "constraint_error_m": float(np.max(np.abs(errors), initial=0.0)),
            "bodies": model.getBodySet().getSize(), "coordinates":
            model.getCoordinateSet().getSize(), "degrees_of_freedom": int(state.getNU()),
            "muscles": int(model.getMuscles().getSize())}  # fmt: skip


#: The fitted settings' printed precision by unit: 0.01 deg and 0.01 mm, as the lines of
#: the misalignment below (coupling.json holds the full values).
SUMMARY_FORMATS = {"deg": ".2f", "m": ".5f"}


def summary(result: CoupleResult) -> list[str]:
    """The printed summary: one line per joint pair, the grip, the cuffs."""
    r = result.report
    # The embedded arm uses the Rajagopal family's names, but it is no model of that family.
    kind = "the built-in arm" if r["human"].get("built_in") else r["human"]["family"]
    lines = [f"coupled the {r['human']['side']} arm of {r['human']['model']} "
             f"({kind}) into {result.out_dir}:"]  # fmt: skip
    fitted = r["fitted"]
    lines.append("  fitted: " + ", ".join(
        f"{k} {format_number(v, SUMMARY_FORMATS[fitted['units'][k]])} {fitted['units'][k]}"
        for k, v in fitted["values"].items()))  # fmt: skip
    for role, pair in r["misalignment"].items():
        m = r["mapping"][role]
        lines.append(f"  {role:16s} axes {pair['angle_deg']:6.2f} deg apart, lines "
                     f"{pair['distance_m'] * 1000:6.2f} mm apart; {m['formula']}")  # fmt: skip
    lines.append(f"  grip offset {r['grip_offset_m']['length'] * 1000:.2f} mm")
    for name, c in r["cuffs"].items():
        lines.append(f"  cuff {name}: exo {c['exo_body']} - human {c['human_body']}, "
                     f"{c['translational_stiffness_n_per_m']:g} N/m, "
                     f"{c['rotational_stiffness_nm_per_rad']:g} N m/rad")
    for direction, block in r.get("compatibility", {}).items():
        key = next(k for k in block if k.endswith("_exo") or k.endswith("_human"))
        worst = ", ".join(f"{role} {v['rms_deg']:.2f}/{v['worst_deg']:.2f}"
                          for role, v in block[key].items())  # fmt: skip
        force = max(c["max_force_n"] for c in block["cuffs"].values())
        lines.append(f"  {direction} ({block['driven']} driven): RMS/worst deg {worst}; "
                     f"largest cuff force {force:.1f} N")
    lines += mesh_lines(r["human"], assemble_mjcf.HUMAN_MESHES if r.get("engine") == "mujoco"
                        else GEOMETRY)  # fmt: skip
    coupled = r.get("coupled_model", COUPLED_NAME)
    lines.append(f"  files: {coupled}, {SUBJECT_NAME}, {EXO_FOLDER}/, {REPORT_NAME}")
    return lines


def mesh_lines(human: dict, folder: str = GEOMETRY) -> list[str]:
    """The summary's lines on the human's meshes: how many are drawn, and each one that
    could not be found (``folder``: where copies go)."""
    referenced, copied = human["meshes_referenced"], human["meshes_copied"]
    missing = human["meshes_dropped"]
    if not (referenced or copied or missing):
        return ["  human meshes: none in the model"]
    kept = (f"{len(referenced)} referenced where the human model has them" if referenced else
            f"{len(copied)} copied into {folder}/" if copied else "none found")  # fmt: skip
    lines = [f"  human meshes: {kept}"]
    if missing:
        lines.append(f"  human meshes not found, left out ({len(missing)}): {', '.join(missing)}")
    return lines
