"""The exo alone: the actuator forces that reproduce a recording, by MocoInverse.

The recording is read and solved as ``meii-model motion`` reads it
(:func:`~meii_model.commands.inverse_dynamics.solved_recording`: the same columns, units
and bad rows); its coordinates are prescribed to MocoInverse on the build's Moco-ready model
(``meii_exo_moco.osim``), whose five CoordinateActuators are bounded to the motors' effort
limits and whose PointConstraints close the wrist's loops (their multipliers are unknowns
of the problem). Moco minimises the sum of squared controls; with five actuators for five
degrees of freedom the forces are those the motion needs. The same recording through
``meii-model dynamics`` (the closed-chain inverse dynamics) is the independent route the
forces are compared with (:func:`agreement`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meii_model.commands.inverse_dynamics import (
    FORCE_COLUMNS,
    actuator_forces,
    force_metadata,
    solved_recording,
)
from meii_model.commands.moco import outputs
from meii_model.commands.moco.solve import (
    MAX_ITERATIONS,
    SolveResult,
    SolverSettings,
    solve_inverse,
)
from meii_model.commands.moco.tables import kinematics_table, worst_constraint_errors
from meii_model.commands.motion.derivatives import DEFAULT_WINDOW_SECONDS
from meii_model.commands.motion.mot_format import write_mot
from meii_model.dynamics.closed_chain import ACTUATED_COORDINATES, UNITS
from meii_model.engines.opensim_engine import captured_log, opensim_module
from meii_model.errors import InputError, StudyFailed
from meii_model.kinematics.serial import COORDINATE_INDEX
from meii_model.robot import physics
from meii_model.robot.model import FrictionSpec

#: The mesh of the exo-alone study (s): two recording samples at 100 Hz per interval.
MESH_INTERVAL = 0.02
#: The agreement with the dynamics is measured this far (s) in from each end: the
#: differentiator and Moco's splines both lose accuracy at the ends of a recording.
INTERIOR = 0.1
#: A control this close to its bound (fraction of the effort limit) binds there.
BINDS = 0.999
#: A recording whose forces by ``meii-model dynamics`` exceed a motor's limit by this
#: factor is refused before Moco runs: friction laws that differ between the dynamics and
#: the Moco model (the wrist's static friction, below 2 N per rail) cannot bring it back
#: within the limit. Between 1 and this factor, Moco decides.
CLEAR_EXCESS = 1.05
#: How many binding times the report lists per actuator.
BIND_TIMES = 5
FORCES_PLOT = "forces.png"


@dataclass(frozen=True)
class Actuator:
    """One motor as the Moco-ready model holds it."""

    coordinate: str
    path: str  # the CoordinateActuator's absolute path, Moco's control name
    optimal_force: float  # force per unit control
    limit: float  # the effort limit: |control| <= 1 times optimal_force

    @property
    def unit(self) -> str:
        return "N m" if UNITS[self.coordinate] == "rad" else "N"


def per_rail_friction(model) -> tuple[FrictionSpec, ...]:
    """Table 2 with the wrist rows as one row per rail
    (:func:`meii_model.robot.physics.rail_friction`): the friction law of a
    ``--wrist-friction rails`` build's ``.osim``, as
    :class:`~meii_model.dynamics.closed_chain.ClosedChainDynamics` takes it."""
    return physics.coordinate_friction(model) + physics.rail_friction(model)


def carries_wrist_body(model) -> bool:
    """Whether an initialised ``opensim.Model`` has the auxiliary wrist body's coordinates
    (``physics.wrist_body``: Table 2's wrist rows exactly), rather than their per-rail
    equivalent (``build --wrist-friction rails``)."""
    coordinates = model.getCoordinateSet()
    return all(coordinates.contains(name) for name in physics.WRIST_COORDINATES)


def motor_actuators(model) -> dict[str, Actuator]:
    """Actuated coordinate -> its CoordinateActuator in an initialised ``opensim.Model``."""
    osim = opensim_module()
    forces = model.getForceSet()
    out = {}
    for i in range(forces.getSize()):
        actuator = osim.CoordinateActuator.safeDownCast(forces.get(i))
        if actuator is None:
            continue
        coordinate = actuator.getCoordinate().getName()
        if coordinate in ACTUATED_COORDINATES:
            f = actuator.getOptimalForce()
            limit = max(abs(actuator.getMinControl()), abs(actuator.getMaxControl())) * f
            out[coordinate] = Actuator(coordinate, actuator.getAbsolutePathString(), f, limit)
    missing = [c for c in ACTUATED_COORDINATES if c not in out]
    if missing:
        raise InputError(f"the Moco model has no actuator on {', '.join(missing)}")
    return out


def limit_report(result: SolveResult, actuators: dict[str, Actuator]) -> dict:
    """Per actuator: its limit, its peak force, the time of the peak and where it binds."""
    time = result.time
    out = {}
    for name, actuator in actuators.items():
        control = result.controls(actuator.path)
        k = int(np.argmax(np.abs(control)))
        binds = np.flatnonzero(np.abs(control) >= BINDS)
        out[actuator.path.rsplit("/", 1)[-1]] = {
            "coordinate": name, "limit": actuator.limit, "unit": actuator.unit,
            "peak": float(abs(control[k]) * actuator.optimal_force),
            "peak_fraction": float(abs(control[k])), "peak_at_s": float(time[k]),
            "binds": bool(binds.size), "binds_at_s": time[binds[:BIND_TIMES]].tolist(),
        }  # fmt: skip
    return out


def cannot_follow(result: SolveResult, actuators: dict[str, Actuator], what: str) -> None:
    """Raise StudyFailed for a failed solve: the motor at its limit and when, or Moco's
    reason."""
    limits = limit_report(result, actuators)
    bound = [(v["peak_fraction"], k, v) for k, v in limits.items() if v["binds"]]
    if bound:
        _, name, v = max(bound, key=lambda item: item[0])
        raise StudyFailed(f"the motors cannot follow {what}: {name} is at its limit "
                          f"{v['limit']:g} {v['unit']} at t = {v['binds_at_s'][0]:.3f} s "
                          f"(Moco: {result.reason()})")  # fmt: skip
    raise StudyFailed(f"Moco did not solve {what}: {result.reason()}")


def check_limits(dynamics, actuators: dict[str, Actuator], what) -> None:
    """StudyFailed when ``meii-model dynamics`` puts a motor beyond :data:`CLEAR_EXCESS` times
    its limit: the actuator, the force and the first time it is needed."""
    for k, name in enumerate(ACTUATED_COORDINATES):
        actuator = actuators[name]
        over = np.flatnonzero(np.abs(dynamics.tau[:, k]) > CLEAR_EXCESS * actuator.limit)
        if over.size:
            i = int(over[0])
            raise StudyFailed(f"the motors cannot follow {what}: {actuator.path.rsplit('/', 1)[-1]}"
                              f" needs {abs(dynamics.tau[i, k]):.4g} {actuator.unit} at t = "
                              f"{dynamics.time[i]:.3f} s, beyond its limit of "
                              f"{actuator.limit:g} {actuator.unit} (by meii-model dynamics)")


def common_samples(time: np.ndarray, reference_time: np.ndarray, span) -> tuple:
    """Indices (into ``time``, into ``reference_time``) of the instants both share within
    1e-9 s over the interior of ``span`` (:data:`INTERIOR` in from each end): the forces are
    compared where both were computed, never interpolated (a rail's static friction turns
    within a millisecond as its speed changes sign)."""
    lo, hi = span[0] + INTERIOR - 1e-9, span[1] - INTERIOR + 1e-9
    k = np.clip(np.searchsorted(time, reference_time), 1, len(time) - 1)
    nearest = np.where(np.abs(time[k - 1] - reference_time) <= np.abs(time[k] - reference_time),
                       k - 1, k)  # fmt: skip
    keep = (np.abs(time[nearest] - reference_time) <= 1e-9) & (reference_time >= lo) & \
        (reference_time <= hi)  # fmt: skip
    return nearest[keep], np.flatnonzero(keep)


def agreement(time, forces, reference_time, reference, span) -> dict:
    """RMS of Moco's forces minus the reference over the interior of ``span`` (s), per
    actuator, absolute and relative to the reference's RMS there, at the instants both
    share (:func:`common_samples`)."""
    lo, hi = span[0] + INTERIOR, span[1] - INTERIOR
    ours_at, theirs_at = common_samples(time, reference_time, span)
    if theirs_at.size < 2:
        return {"interior_s": [lo, hi], "samples": int(theirs_at.size), "rms_relative": None,
                "note": "fewer than two shared instants in the interior"}  # fmt: skip
    ours, theirs = forces[ours_at], reference[theirs_at]
    difference = np.sqrt(np.mean((ours - theirs) ** 2, axis=0))
    scale = np.sqrt(np.mean(theirs**2, axis=0))
    names = FORCE_COLUMNS
    return {
        "interior_s": [lo, hi], "samples": int(theirs_at.size),
        "rms_difference": dict(zip(names, difference.tolist(), strict=True)),
        "rms_reference": dict(zip(names, scale.tolist(), strict=True)),
        "rms_relative": dict(zip(names, (difference / scale).tolist(), strict=True)),
    }  # fmt: skip


def friction_agreement(time, forces, dynamics, per_rail, span, window: float) -> dict:
    """The report's agreement rows: ``agreement`` against ``meii-model dynamics`` with the
    friction law the Moco model carries (Table 2 exactly, or with ``per_rail`` forces when
    it carries the per-rail equivalent), and then ``agreement_table2`` against Table 2
    itself, so that what the equivalent misses is a figure."""
    exact = {"against": f"meii-model dynamics (Table 2's friction), window {window:g} s",
             **agreement(time, forces, dynamics.time, dynamics.tau, span)}
    if per_rail is None:
        return {"agreement": exact}
    return {"agreement": {"against": "meii-model dynamics with the wrist's friction as one "
                                     "row per rail (robot.physics.rail_friction), "
                                     f"window {window:g} s",
                          **agreement(time, forces, per_rail.time, per_rail.tau, span)},
            "agreement_table2": exact}  # fmt: skip


def plot_forces(path: Path, time, forces, reference_time, reference, title: str) -> None:
    plt = outputs.figure()
    fig, axes = plt.subplots(len(FORCE_COLUMNS), 1, figsize=(7, 9), sharex=True)
    for k, (ax, name) in enumerate(zip(axes, FORCE_COLUMNS, strict=True)):
        unit = "N m" if name.endswith("_moment") else "N"
        ax.plot(reference_time, reference[:, k], color="0.6", lw=3, label="meii-model dynamics")
        ax.plot(time, forces[:, k], color="C0", lw=1.2, label="Moco (MocoInverse)")
        ax.set_ylabel(f"{name.rsplit('_', 1)[0]}\n({unit})", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    axes[0].set_title(title, fontsize=9)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    outputs.save_figure(fig, path)


def _motion_values(model, motion) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    ok = motion.ok
    time, q = motion.recording.time[ok], motion.q[ok]
    coordinates = model.getCoordinateSet()
    names = [coordinates.get(i).getName() for i in range(coordinates.getSize())]
    foreign = [n for n in names if n not in COORDINATE_INDEX and n not in physics.WRIST_COORDINATES]
    if foreign:
        raise InputError(f"the Moco model has coordinates the recording cannot set: "
                         f"{', '.join(foreign)}")  # fmt: skip
    values = {n: q[:, COORDINATE_INDEX[n]] for n in names if n in COORDINATE_INDEX}
    if any(n in physics.WRIST_COORDINATES for n in names):  # the wrist body: the RPS variables
        wrist = physics.wrist_values(q)
        values |= {n: wrist[:, k] for k, n in enumerate(physics.WRIST_COORDINATES) if n in names}
    return time, values


def check_span(time: np.ndarray, interval: float, where) -> tuple[float, float]:
    """The time span the study solves: from the first good row, a whole number of mesh
    intervals (so that the mesh is the one asked for, its points on the recording's
    samples when the interval is a multiple of their spacing), at least two."""
    duration = float(time[-1] - time[0])
    count = int(np.floor(duration / interval + 1e-9))
    if count < 2:
        raise InputError(f"{where}: {duration:.3g} s of good rows; a Moco study needs at "
                         f"least two mesh intervals ({2 * interval:g} s)")  # fmt: skip
    return float(time[0]), min(float(time[-1]), float(time[0] + count * interval))


def run(recording, folder, out, source: str | None = None, skip_bad: bool = False,
        mesh_interval: float | None = None, threads: int = 0, max_iterations: int | None = None,
        settings: SolverSettings | None = None, window: float = DEFAULT_WINDOW_SECONDS,
        force: bool = False, progress=None) -> tuple[Path, dict]:  # fmt: skip
    """The exo-alone study of the recording CSV ``recording`` on the build ``folder``
    (a :class:`~meii_model.writers.build_folder.BuildFolder` holding a ``moco`` file),
    written into ``out``; returns the folder and the report. ``settings`` (default: the
    mesh interval :data:`MESH_INTERVAL` and ``threads``) sets the solver."""
    settings = settings or SolverSettings(mesh_interval or MESH_INTERVAL, threads=threads,
                                          max_iterations=max_iterations or MAX_ITERATIONS)
    model = folder.model
    moco_file = folder.file("moco")
    outputs.check_output(out, force, {"RECORDING": Path(recording), "--model": folder.path})
    if progress:
        progress("reading the recording")
    motion = solved_recording(recording, model, source, skip_bad)
    dynamics = actuator_forces(model, motion, window)
    osim = opensim_module()
    with captured_log():
        moco_model = osim.Model(str(moco_file))
        moco_model.initSystem()
    # The law the file carries: Table 2 exactly on its wrist body, or the per-rail equivalent.
    per_rail = None if carries_wrist_body(moco_model) else \
        actuator_forces(model, motion, window, per_rail_friction(model))
    time, values = _motion_values(moco_model, motion)
    span = check_span(time, settings.mesh_interval, recording)
    actuators = motor_actuators(moco_model)
    check_limits(dynamics, actuators, recording)
    table = kinematics_table(moco_model, time, values)
    result = solve_inverse(moco_model, table, span, settings, label="exo", progress=progress)
    if not result.success:
        cannot_follow(result, actuators, recording)
    return outputs.write_folder(out, force, {}, lambda work: _write(
        work, model, motion, result, actuators, moco_model, (dynamics, per_rail), span,
        settings, window, moco_file))  # fmt: skip


def _write(work: Path, model, motion, result: SolveResult, actuators, moco_model, references,
           span, settings: SolverSettings, window: float, moco_file: Path) -> dict:  # fmt: skip
    dynamics, per_rail = references
    time = result.time
    forces = np.column_stack([result.controls(actuators[c].path) * actuators[c].optimal_force
                              for c in ACTUATED_COORDINATES])  # fmt: skip
    metadata = force_metadata(model, motion, None, None, "the Moco model's forces "
                              f"({moco_file.name})", "moco")  # fmt: skip
    metadata["solver"] = (f"OpenSim Moco MocoInverse, CasADi and IPOPT, Hermite-Simpson mesh "
                          f"interval {settings.mesh_interval:g} s")  # fmt: skip
    write_mot(work / outputs.FORCES_NAME, time, forces, FORCE_COLUMNS, metadata, None,
              "--output")  # fmt: skip
    result.solution.write(str(work / outputs.SOLUTION_NAME))
    errors = worst_constraint_errors(moco_model, result.solution)
    title = (f"{Path(motion.recording.path).name}: Moco's actuator forces and meii-model "
             f"dynamics' ({model.robot_name})")  # fmt: skip
    plot_forces(work / FORCES_PLOT, time, forces, dynamics.time, dynamics.tau, title)
    return {
        "study": "exo", "model": {"build": str(Path(moco_file).parent), "file": moco_file.name,
                                  "robot": model.robot_name, "arm": model.arm},
        "input": Path(motion.recording.path).name, "source": motion.recording.source,
        "frames": int(np.count_nonzero(motion.ok)), "skipped_rows": motion.bad_count,
        "time_range_s": list(span),
        "solver": settings.as_dict(),
        "mesh": {"interval_s": settings.mesh_interval, "intervals": result.intervals,
                 "points": int(time.size)},
        "success": result.success, "status": result.status, "iterations": result.iterations,
        "objective": result.objective, "wall_time_s": result.wall_time,
        "constraint_error": {"position_m": errors["position"],
                             "velocity_m_per_s": errors["velocity"],
                             "by_constraint": errors.get("by_constraint")},
        "limits": limit_report(result, actuators),
        "wrist_friction": "rails" if per_rail is not None else "exact",
        **friction_agreement(time, forces, dynamics, per_rail, span, window),
        "units": {"forces": "N m for elbow_flexion and forearm_pronation, N for the rails"},
        "plot": FORCES_PLOT,
    }  # fmt: skip


__all__ = [
    "BINDS", "CLEAR_EXCESS", "INTERIOR", "MESH_INTERVAL", "Actuator", "agreement",
    "cannot_follow", "check_limits", "check_span", "common_samples", "limit_report",
    "carries_wrist_body", "friction_agreement", "motor_actuators", "per_rail_friction",
    "plot_forces", "run",
]  # fmt: skip
