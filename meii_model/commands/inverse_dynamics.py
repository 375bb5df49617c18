"""Inverse dynamics along a recording (``meii-model dynamics INPUT.csv``), and one pose.

The recording is read and solved exactly as ``meii-model motion`` does
(:func:`~meii_model.commands.motion.read_recording`,
:func:`~meii_model.commands.motion.solve_motion`: the same columns, units, bad-row reasons,
row and line numbers). Its five columns are differentiated in time by the project's
Savitzky-Golay differentiator (:mod:`meii_model.commands.motion.derivatives`, its window
given here in seconds); encoder
recordings give u, u_dot, u_ddot directly, anatomical ones go through the wrist's velocity
map and its derivative. The actuator forces
``tau = M u_ddot + C u_dot + G - Q_friction`` are written as an OpenSim Storage file laid
out like InverseDynamicsTool's: ``time`` then ``<coordinate>_moment`` (N m) or
``<coordinate>_force`` (N), here for the five actuated coordinates, the loops closed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meii_model import __version__
from meii_model.commands.motion.derivatives import (
    DEFAULT_WINDOW_SECONDS,
    check_window,
    differentiate,
    window_samples,
)
from meii_model.commands.motion.model_info import model_info
from meii_model.commands.motion.mot_format import write_mot
from meii_model.commands.motion.recording import ANATOMICAL, read_recording
from meii_model.commands.motion.solve import Motion, solve_motion
from meii_model.commands.number_text import format_number
from meii_model.dynamics.closed_chain import (
    ACTUATED_COORDINATES,
    ANATOMICAL_COORDINATES,
    UNITS,
    ChainState,
    ClosedChainDynamics,
)
from meii_model.errors import InputError
from meii_model.files import csv_input
from meii_model.kinematics.serial import COORDINATE_INDEX
from meii_model.kinematics.serial_map import rps_from_serial

OUTPUT_OPTION = "-o"
ACTUATED_INDEX = [COORDINATE_INDEX[name] for name in ACTUATED_COORDINATES]


def force_column(name: str) -> str:
    """InverseDynamicsTool's column name: ``<coordinate>_moment`` or ``<coordinate>_force``."""
    return f"{name}_{'moment' if UNITS[name] == 'rad' else 'force'}"


def _folder_of(model_dir) -> Path:
    """The build folder of ``--model`` (a folder, or its ``manifest.json``)."""
    path = Path(model_dir)
    return path.parent if path.name == "manifest.json" and path.is_file() else path


def model_for_build(directory) -> object:
    """The RobotModel a build folder was written from (:class:`BuildFolder`'s model)."""
    from meii_model.writers.build_folder import BuildFolder

    try:
        return BuildFolder.open(directory).model
    except InputError as exc:
        raise InputError(f"--model {exc}") from None


@dataclass(frozen=True, eq=False)
class RecordingForces:
    """What :func:`recording_forces` did: the file, the frames, the motion's bad rows."""

    path: Path
    motion: Motion
    frames: int
    window: float

    @property
    def skipped(self) -> int:
        return self.motion.bad_count


def solved_recording(csv_path, model, source: str | None = None,
                     skip_bad: bool = False) -> Motion:  # fmt: skip
    """The recording CSV read and solved as ``meii-model motion`` does; a bad row raises
    InputError naming its row, line and reason, unless ``skip_bad`` (then the motion's
    ``ok`` leaves it out). Raises InputError when no row is good."""
    recording = read_recording(csv_path, source)
    motion = solve_motion(recording, model_info(model), model.params)
    bad = motion.bad_count
    if bad and not skip_bad:
        first = motion.bad_rows(1)[0]
        more = f"; {bad} bad rows in all" if bad > 1 else ""
        raise InputError(f"{csv_path}: {first}{more} (--skip-bad leaves bad rows out)")
    if not np.any(motion.ok):
        raise InputError(f"{csv_path}: every row is bad; first: {motion.bad_rows(1)[0]}")
    return motion


@dataclass(frozen=True, eq=False)
class ActuatorForces:
    """tau (N, 5) of the five actuated coordinates at the good frames' ``time`` (N,)."""

    time: np.ndarray
    tau: np.ndarray
    samples: int  # the differentiator's window in samples


def actuator_forces(model, motion: Motion, window: float = DEFAULT_WINDOW_SECONDS,
                    friction=True) -> ActuatorForces:  # fmt: skip
    """``tau = M u_ddot + C u_dot + G - Q_friction`` along the good frames of ``motion``;
    ``friction`` as :class:`ClosedChainDynamics` takes it (True: Table 2)."""
    recording, ok = motion.recording, motion.ok
    time, values, q = recording.time[ok], recording.values[ok], motion.q[ok]
    try:
        samples = window_samples(time, window)
        rate, accel = differentiate(time, values, samples)
    except (InputError, ValueError) as exc:
        raise InputError(f"{recording.path}: {exc}") from None
    dyn = ClosedChainDynamics(model, friction=friction)
    qp = rps_from_serial(q[:, 8:17], model.params)
    state = ChainState(q[:, ACTUATED_INDEX], q, qp, motion.status[ok])
    if recording.source == ANATOMICAL:
        x = np.column_stack([values[:, :2], qp[:, [6, 7, 9]]])
        state, rate, accel, _, _ = dyn.actuated_motion(x, rate, accel, "anatomical")
    return ActuatorForces(time, dyn.inverse_at(state, rate, accel), samples)


def recording_forces(
    csv_path, model_dir, out_path, source: str | None = None, skip_bad: bool = False,
    window: float = DEFAULT_WINDOW_SECONDS, friction: bool = True,
) -> RecordingForces:  # fmt: skip
    """Inverse dynamics of a recording CSV for the model of a build folder, written to
    ``out_path`` (.sto). A bad row raises InputError naming its row, line and reason,
    unless ``skip_bad`` (then it is left out). Nothing is written inside the build folder."""
    check_window(window)
    model = model_for_build(model_dir)
    folders = [_folder_of(model_dir)]
    inputs = (csv_path, folders[0] / "manifest.json")
    csv_input.check_output(out_path, OUTPUT_OPTION, inputs=inputs, folders=folders)
    motion = solved_recording(csv_path, model, source, skip_bad)
    forces = actuator_forces(model, motion, window, friction)
    metadata = force_metadata(model, motion, window, forces.samples,
                              "Table 2" if friction else "off", "dynamics")  # fmt: skip
    path = write_mot(out_path, forces.time, forces.tau, FORCE_COLUMNS, metadata, None,
                     OUTPUT_OPTION, inputs=inputs, folders=folders)  # fmt: skip
    return RecordingForces(path, motion, forces.time.shape[0], window)


#: The columns of a forces file after ``time`` (:func:`force_column` of q6, q8, q12-q14).
FORCE_COLUMNS = [force_column(name) for name in ACTUATED_COORDINATES]


def force_metadata(model, motion: Motion, window: float | None, samples: int | None,
                   friction: str, command: str) -> dict[str, str]:  # fmt: skip
    """The header of a forces file: the model, the input, how the forces were found."""
    recording = motion.recording
    out = {
        "model": model.robot_name, "arm": model.arm, "source": recording.source,
        "input": Path(recording.path).name, "skipped_rows": str(motion.bad_count),
    }  # fmt: skip
    if window is not None:
        out["differentiator"] = (f"local quadratic least squares (Savitzky-Golay), window "
                                 f"{window:g} s ({samples} samples)")  # fmt: skip
    out["friction"] = friction
    out["units"] = "SI: time in s, moments in N m, forces in N"
    out["generator"] = f"meii-model {__version__} {command}"
    return out


def pose_report(model, pose: dict[str, float]) -> dict:
    """M, G, the gravity-compensation forces, the effective inertias and the loads the
    loops and the locks carry at rest (``holding_loads``) at one pose
    (``pose``: elbow, forearm, alpha, beta in degrees, xc in m; missing keys: the model's
    neutral pose), in both coordinate sets, SI units."""
    from meii_model.commands.render import pose_coordinates

    q = pose_coordinates(model, pose)
    dyn = ClosedChainDynamics(model)
    u = q[ACTUATED_INDEX]
    x = np.concatenate([q[[5, 7]], rps_from_serial(q[None, 8:17], model.params)[0, [6, 7, 9]]])
    out = {"model": model.robot_name, "arm": model.arm,
           "pose": {"actuated": dict(zip(ACTUATED_COORDINATES, map(float, u), strict=True)),
                    "anatomical": dict(zip(ANATOMICAL_COORDINATES, map(float, x), strict=True))},
           "units": {name: UNITS[name] for name in (*ACTUATED_COORDINATES, "alpha", "beta",
                                                     "xc")}}  # fmt: skip
    for label, values in (("actuated", u), ("anatomical", x)):
        terms = dyn.terms(values, None, label)
        names = ACTUATED_COORDINATES if label == "actuated" else ANATOMICAL_COORDINATES
        out[label] = {
            "coordinates": list(names),
            "mass_matrix": terms.mass[0].tolist(),
            "gravity": terms.gravity[0].tolist(),
            "gravity_compensation": terms.gravity[0].tolist(),
            "effective_inertia": np.diagonal(terms.mass[0]).tolist(),
        }
    out["actuated"]["motor_currents"] = dyn.motor_currents(out["actuated"]["gravity"])[0].tolist()
    rest = np.zeros(5)
    loads = dyn.constraint_forces(u, rest, rest)  # held still against gravity
    out["holding_loads"] = {
        "loop_forces": dict(zip(loads.closure_names, loads.closure[0].tolist(), strict=True)),
        "loop_forces_frame": "ground (frame 0), N: the ring's force on the rail tip",
        "locked_coordinates": dict(zip(loads.passive_names, loads.passive[0].tolist(),
                                       strict=True)),  # fmt: skip
    }
    return out


def format_pose_report(report: dict) -> str:
    """The report as text: a table per coordinate set."""
    lines = [f"{report['model']} ({report['arm']} arm)"]
    units = report["units"]
    for label in ("actuated", "anatomical"):
        part = report[label]
        names = part["coordinates"]
        pose = report["pose"][label]
        lines.append("")
        lines.append(f"{label} coordinates:")
        for k, name in enumerate(names):
            value = pose[name]
            shown = (f"{format_number(math.degrees(value), '.4f')} deg" if units[name] == "rad"
                     else f"{format_number(value, '.6f')} m")  # fmt: skip
            force_unit = "N m" if units[name] == "rad" else "N"
            inertia_unit = "kg m^2" if units[name] == "rad" else "kg"
            gravity = format_number(part["gravity"][k], "+.6f")
            lines.append(f"  {name:<20} {shown:>16}   G = {gravity} {force_unit}"
                         f"   effective inertia = {part['effective_inertia'][k]:.6g} "
                         f"{inertia_unit}")  # fmt: skip
        lines.append("  M (SI) =")
        for row in part["mass_matrix"]:
            lines.append("    " + " ".join(format_number(v, "+.6e") for v in row))
    currents = report["actuated"]["motor_currents"]
    lines.append("")
    pairs = zip(ACTUATED_COORDINATES, currents, strict=True)
    lines.append("gravity compensation motor currents (A): "
                 + ", ".join(f"{n} {format_number(c, '+.4f')}" for n, c in pairs))
    for name, force in report.get("holding_loads", {}).get("loop_forces", {}).items():
        lines.append(f"{name} force at rest (N, frame 0): "
                     + ", ".join(format_number(v, "+.4f") for v in force))  # fmt: skip
    return "\n".join(lines)


__all__ = ["FORCE_COLUMNS", "ActuatorForces", "RecordingForces", "actuator_forces",
           "force_column", "force_metadata", "format_pose_report", "model_for_build",
           "pose_report", "recording_forces", "solved_recording"]  # fmt: skip
