"""One robot in simulation: Table 2's wrist friction, the stops, a replay and the cost, in
OpenSim and MuJoCo, each figure beside its baseline measured in the same run.

The builds: both arms with the wrist's friction exact (the default, the auxiliary wrist
body) and, as the baseline, with its per-rail equivalent (``--wrist-friction rails``). Printed:

- friction energy per cycle of prescribed wrist sweeps (0.5 Hz, +-15 deg; alpha and beta at
  the reference pose, alpha at beta 15 deg and xc 0.095 m, alpha and beta together), as each
  engine's friction forces do the work along the motion (OpenSim: the inverse-dynamics
  residual with and without them; MuJoCo: ``mj_inverse``'s frictionloss forces and damping),
  against the exact law (Table 2 about alpha and beta, ``FrictionSpec``) along the same
  motion; and the largest friction force each engine puts on xc, which Table 2 has none on
  (targets: energy within 2%, xc force below 1% of the largest alpha torque);
- the stops: each actuated joint driven at its effort limit into each stop, peak and static
  excursion past the limit in both engines (targets: the engines within 1 mm peak and
  0.5 mm static at the rails, and the same shares of the stop's yield under the effort
  limit, effort / K, at the elbow and forearm: 0.4 and 0.2 of 0.029 deg);
- MuJoCo's loop gap under motor-driven impacts, every motor at its limit in either
  direction, against the same at the former 2 ms step (target: 1e-5 m);
- a replay: the closed-chain dynamics' actuator forces (with friction and stops) for a
  smooth 2 s motion applied with light PD in both engines (targets: OpenSim alpha, beta
  within 0.05 deg and the rails 0.05 mm, MuJoCo 0.05 deg and 0.1 mm), beside the same with
  the per-rail files;
- the exact friction's cost: wall time per simulated second of a 1 s passive drop in both
  engines, with the wrist body and with the per-rail equivalent;
- the wrist body's share of the ring's mass: M(q) and g(q) of the 18 coordinates with the
  body held to frame 5 and with it following its weld, against the paper's tree.

Run: ``python -m benchmarks sim``.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from benchmarks._timing import print_machine
from meii_model.commands.build import build
from meii_model.dynamics import Dynamics
from meii_model.engines import mjcf_engine, opensim_engine
from meii_model.engines.opensim_engine import captured_log, opensim_module
from meii_model.engines.opensim_simulation import (
    RECOMMENDED_ACCURACY,
    RECOMMENDED_INTEGRATOR,
    simulate,
)
from meii_model.kinematics.rps import INVERSE, VARIABLE_INDEX, solve_rps, velocity_map
from meii_model.kinematics.serial import COORDINATE_NAMES
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.kinematics.velocities import serial_rates
from meii_model.robot import physics
from meii_model.robot.model import build_model
from meii_model.robot.subject import SubjectSettings
from meii_model.validate import tolerances, validate_build
from meii_model.validate.checks.dynamics import model_dynamics
from meii_model.writers._format import WriteOptions

ARMS = ("right", "left")
MODES = ("exact", "rails")
ACTUATED = ("elbow_flexion", "forearm_pronation", "rail1_translation", "rail2_translation",
            "rail3_translation")  # fmt: skip
AMPLITUDE = math.radians(15.0)
FREQUENCY = 0.5  # Hz
ENERGY_TARGET = 0.02
XC_SHARE = 0.01
REPLAY_TARGETS = {"opensim": (0.05, 0.05), "mujoco": (0.05, 0.1)}  # deg, mm
#: The replay's PD: kp (N m/rad, N/m) and kd (N m s/rad, N s/m) per actuated coordinate.
KP = np.array([50.0, 50.0, 5000.0, 5000.0, 5000.0])
KD = np.array([1.0, 0.5, 50.0, 50.0, 50.0])
CONTROL_STEP = 0.002  # s: the replay's controllers hold each force this long
STOP_TARGETS = {"prismatic": (1e-3, 0.5e-3)}  # m: peak, static (the revolute ones: in angle)


# --------------------------------------------------------------------------------------
# A prescribed wrist motion, every coordinate's rate consistent with the loops.


def wrist_motion(model, t, alpha, beta, xc):
    """q (N, 18), the full rates of q1..q18 (N, 18) and of the wrist body (N, 6), the
    anatomical map T (N, 18 + 6, 3) (rates per unit alpha, beta, xc rate) and the rates of
    alpha, beta (N, 2) of a motion given by alpha(t), beta(t), xc(t) (value, rate) pairs."""
    pose = np.column_stack([alpha[0], beta[0], xc[0]])
    rates = np.column_stack([alpha[1], beta[1], xc[1]])
    sol = solve_rps(pose, INVERSE, params=model.params)
    qp = sol.q
    rho = velocity_map(qp, INVERSE, model.params)  # (N, 12, 3)
    q = np.tile(model.default_q, (len(t), 1))
    q[:, 8:17] = serial_from_rps(qp, model.params)
    wrist = [VARIABLE_INDEX[v] for v in physics.WRIST_VARIABLES]
    columns = []
    for j in range(3):
        full = np.zeros((len(t), 24))
        full[:, 8:17] = serial_rates(qp, rho[:, :, j], model.params)
        full[:, 18:] = rho[:, wrist, j]
        columns.append(full)
    tmap = np.stack(columns, axis=-1)
    speeds = np.einsum("nij,nj->ni", tmap, rates)
    return q, speeds, tmap, rates[:, :2]


def sweep(kind: str, t):
    """(alpha, beta, xc) as (value, rate) pairs of one sweep."""
    w = 2 * math.pi * FREQUENCY
    s, c = AMPLITUDE * np.sin(w * t), AMPLITUDE * w * np.cos(w * t)
    zero = np.zeros_like(t)
    ref = physics.reference_rps(build_model("right"))[VARIABLE_INDEX["xc"]]
    beta15, xc95 = math.radians(15.0), 0.095
    return {
        "alpha": ((s, c), (zero, zero), (zero + ref, zero)),
        "beta": ((zero, zero), (s, c), (zero + ref, zero)),
        "alpha at beta 15 deg, xc 0.095 m": ((s, c), (zero + beta15, zero), (zero + xc95, zero)),
        "alpha and beta": ((s, c), (AMPLITUDE * np.cos(w * t), -AMPLITUDE * w * np.sin(w * t)),
                           (zero + xc95, zero)),
    }[kind]  # fmt: skip


def exact_power(model, wrist_rates):
    """Table 2's wrist rows' power (N,) at alpha, beta rates (N, 2)."""
    rows = {row.variable: row for row in physics.rps_friction(model)}
    return sum(rows[v].torque(wrist_rates[:, k]) * wrist_rates[:, k]
               for k, v in enumerate(("alpha", "beta")))  # fmt: skip


def opensim_friction(engine, model, q, speeds, names):
    """The generalized forces (N, 24) of the .osim's friction forces ``names`` at each
    state (q1..q18, then the wrist body's coordinates; zeros where the file has none)."""
    osim = opensim_module()
    state = osim.State(engine.state)
    forces = engine.model.getForceSet()
    solver = osim.InverseDynamicsSolver(engine.model)
    zero = osim.Vector(state.getNU(), 0.0)
    slots = list(engine.speed_index) + list(engine.auxiliary_speed_index)
    out = np.zeros((len(q), 24))
    wrist = physics.wrist_values(q)
    for i in range(len(q)):
        for c, v, u in zip(engine.coordinates, q[i], speeds[i, :18], strict=True):
            c.setValue(state, float(v), False)
            c.setSpeedValue(state, float(u))
        for c, v, u in zip(engine.auxiliary, wrist[i], speeds[i, 18:], strict=False):
            c.setValue(state, float(v), False)
            c.setSpeedValue(state, float(u))
        residual = []
        for applied in (False, True):
            for name in names:
                forces.get(name).setAppliesForce(state, applied)
            engine.model.realizeDynamics(state)
            residual.append(solver.solve(state, zero).to_numpy().copy())
        generalized = residual[0] - residual[1]
        out[i, : len(slots)] = generalized[slots]
    return out


def mujoco_friction(engine, q, speeds, dt):
    """The generalized forces (N, 24) of the MJCF's friction (frictionloss forces and
    damping, joints and tendons) along the motion, by ``mj_inverse`` (its accelerations from
    the rates by central differences)."""
    mujoco = mjcf_engine._mujoco()
    model, data = engine.model, engine.data
    dofs = list(engine.dof_index) + list(engine.aux_dof)
    accel = np.gradient(speeds, dt, axis=0)
    out = np.zeros((len(q), 24))
    friction_row = int(mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)
    for i in range(len(q)):
        engine._set(q[i])
        data.qvel[:] = 0.0
        data.qacc[:] = 0.0
        data.qvel[dofs] = speeds[i, : len(dofs)]
        data.qacc[dofs] = accel[i, : len(dofs)]
        mujoco.mj_inverse(model, data)
        force = data.qfrc_damper.copy()
        rows = np.flatnonzero(data.efc_type == friction_row)
        for r in rows:
            force[data.efc_id[r]] += data.efc_force[r]
        out[i, : len(dofs)] = force[dofs]
    return out


def friction_energy(builds, targets) -> None:
    print("friction energy per cycle of wrist sweeps (0.5 Hz, +-15 deg), J; the exact law along "
          "the same motion; the largest force on xc (N) beside the largest alpha torque (N m):")
    from meii_model.validate.checks.friction import friction_forces

    t = np.linspace(0.0, 1.0 / FREQUENCY, 801)
    dt = t[1] - t[0]
    engines = {key: (opensim_engine.load(folder / "meii_exo.osim"),
                     mjcf_engine.load(folder / "meii_exo.xml"))
               for key, folder in builds.items()}  # fmt: skip
    for arm in ARMS:
        model = build_model(arm)
        for kind in ("alpha", "beta", "alpha at beta 15 deg, xc 0.095 m", "alpha and beta"):
            q, speeds, tmap, wrist_rates = wrist_motion(model, t, *sweep(kind, t))
            exact = -np.trapezoid(exact_power(model, wrist_rates), t)
            for mode in MODES:
                os_engine, mj_engine = engines[(arm, mode)]
                wrist = physics.wrist_body(model) if mode == "exact" else None
                os_forces = opensim_friction(os_engine, model, q, speeds,
                                             friction_forces(model, wrist))  # fmt: skip
                mj_forces = mujoco_friction(mj_engine, q, speeds, dt)
                for engine, forces in (("OpenSim", os_forces), ("MuJoCo", mj_forces)):
                    energy = -np.trapezoid(np.einsum("ni,ni->n", forces, speeds), t)
                    anatomical = np.einsum("nij,ni->nj", tmap, forces)
                    xc = float(np.max(np.abs(anatomical[:, 2])))
                    torque = float(np.max(np.abs(anatomical[:, :2])))
                    error = energy / exact - 1.0
                    print(f"  {arm:5s} {kind:34s} {mode:5s} {engine:7s}: {energy:.4f} J vs exact "
                          f"{exact:.4f} J ({error:+.2e}); xc force {xc:.3g} N, largest alpha "
                          f"or beta torque {torque:.3g} N m")  # fmt: skip
                    if mode == "exact":
                        targets.append((f"{arm} {kind} {engine}: friction energy within "
                                        f"{ENERGY_TARGET:.0%} of the exact law",
                                        bool(abs(error) <= ENERGY_TARGET)))  # fmt: skip
                        targets.append((f"{arm} {kind} {engine}: force on xc below "
                                        f"{XC_SHARE:.0%} of the alpha (beta) torque",
                                        xc <= XC_SHARE * torque))  # fmt: skip


# --------------------------------------------------------------------------------------
# The stops, in both engines.


def _excursion(q, c):
    k = c.q - 1
    return np.maximum(q[:, k] - c.upper, c.lower - q[:, k])


def mujoco_run(path, ctrl, duration, tau=None):
    """(times, q1..q18 (T, 18), worst loop gap per step (T,)) of MuJoCo from the keyframe with
    constant motor forces ``ctrl`` (coordinate -> N m or N), or ``tau(t, qpos, qvel)``."""
    mujoco = mjcf_engine._mujoco()
    engine = mjcf_engine.load(path)
    model, data = engine.model, engine.data
    mujoco.mj_resetDataKeyframe(model, data, 0)
    motors = {name: model.actuator(f"{name}_motor").id for name in ACTUATED}
    for name, value in (ctrl or {}).items():
        data.ctrl[motors[name]] = value
    mujoco.mj_forward(model, data)
    pairs = engine._closure_sites()[:2]  # the two loops (the weld's sites come after them)
    index = list(engine.qpos_index)
    times, qs, gaps = [0.0], [data.qpos[index].copy()], [0.0]
    steps = int(round(duration / model.opt.timestep))
    for _ in range(steps):
        if tau is not None:
            data.ctrl[[motors[n] for n in ACTUATED]] = tau(data.time, data, engine)
        mujoco.mj_step(model, data)
        times.append(float(data.time))
        qs.append(data.qpos[index].copy())
        gaps.append(max(float(np.linalg.norm(data.site_xpos[a] - data.site_xpos[b]))
                        for a, b in pairs))  # fmt: skip
    warnings = int(sum(w.number for w in data.warning))
    return np.array(times), np.array(qs), np.array(gaps), warnings


STOP_START = {"elbow_flexion": {-1: dict(elbow_flexion=math.radians(-80.0))}}


def stop_cases():
    for name in ACTUATED:
        for sign in (1, -1):
            yield name, sign, STOP_START.get(name, {}).get(sign, {})


def stops(root: Path, targets) -> None:
    print("each joint driven at its effort limit into its stop (0.4 s): excursion past the "
          f"limit, peak / static (mean of the last 0.1 s), OpenSim ({RECOMMENDED_INTEGRATOR} 1e-5) "
          "and MuJoCo:")
    arm = "right"
    for name, sign, start in stop_cases():
        subject = replace(SubjectSettings(), **start)
        folder = _subject_build(root / f"stop_{name}_{sign}", arm, subject)
        model = build_model(arm, subject)
        c = model.coordinate(name)
        os_sim = simulate(folder / "meii_exo.osim", 0.4, accuracy=1e-5, interval=0.001,
                          controls={f"{name}_actuator": float(sign)})  # fmt: skip
        tm, qm, _, _ = mujoco_run(folder / "meii_exo.xml", {name: sign * c.effort}, 0.4)
        e_os, e_mj = _excursion(os_sim.q, c), _excursion(qm, c)
        late_os, late_mj = os_sim.time > 0.3, tm > 0.3
        peaks = (float(e_os.max()), float(e_mj.max()))
        statics = (float(e_os[late_os].mean()), float(e_mj[late_mj].mean()))
        if c.kind == "prismatic":
            unit, scale = "mm", 1e3
            peak_tol, static_tol = STOP_TARGETS["prismatic"]
        else:  # the rails' targets in angle as validate's drop tolerances pair them
            unit, scale = "deg", 180 / math.pi
            per_metre = tolerances.DROP_ANGLE / tolerances.DROP_LENGTH
            peak_tol, static_tol = (per_metre * v for v in STOP_TARGETS["prismatic"])
        print(f"  {name:18s} {'upper' if sign > 0 else 'lower'}: peak {peaks[0] * scale:.4f} / "
              f"{peaks[1] * scale:.4f} {unit}, static {statics[0] * scale:.4f} / "
              f"{statics[1] * scale:.4f} {unit} (OpenSim / MuJoCo; wall {os_sim.wall:.1f} s)")
        targets.append((f"{name} {'upper' if sign > 0 else 'lower'} stop: peak excursions within "
                        f"{peak_tol * scale:.3g} {unit}, static within {static_tol * scale:.3g} "
                        f"{unit} between the engines",
                        abs(peaks[0] - peaks[1]) <= peak_tol
                        and abs(statics[0] - statics[1]) <= static_tol))  # fmt: skip


def _subject_build(out: Path, arm: str, subject: SubjectSettings) -> Path:
    """A build (osim, mjcf) for a subject given in SI: written as the TOML build reads."""
    import math as _m

    lines = ["[neutral]", f"elbow_flexion_deg = {_m.degrees(subject.elbow_flexion)!r}"]
    config = out.with_suffix(".toml")
    config.write_text("\n".join(lines) + "\n")
    return build(arm, subject_path=config, out=out, formats="osim,mjcf").out_dir


#: Shoulder abduction (deg) of validate's drop sweep: the angles where the per-rail files'
#: drops differed between the engines by up to 9.5 mm while their .osim and MJCF carried the
#: wrist's friction differently, and the extremes of the range.
ABDUCTIONS_DEG = (5.0, 10.0, 20.0, 30.0, -30.0, 86.0, -86.0)


def drop_sweep(root: Path, targets) -> None:
    print("validate's 1 s passive drop, MuJoCo against OpenSim, largest rail difference (mm) "
          f"and its tolerance {tolerances.DROP_LENGTH * 1e3:g} mm, by shoulder abduction; the "
          "exact files beside the per-rail baseline:")
    for arm in ARMS:
        for degrees in ABDUCTIONS_DEG:
            config = root / f"sweep_{arm}_{degrees:g}.toml"
            config.write_text(f"[passive]\nshoulder_abduction_deg = {degrees!r}\n")
            worst = {}
            for mode in MODES:
                out = root / f"sweep_{arm}_{degrees:g}_{mode}"
                folder = build(arm, subject_path=config, out=out, formats="osim,mjcf",
                               options=WriteOptions(wrist_friction=mode)).out_dir  # fmt: skip
                report = validate_build(folder, samples=1, checks=("drop",))
                rows = [c for c in report.checks if c.name.startswith("drop: mjcf/mujoco ~")]
                lengths = [c for c in rows if c.unit == "m"]
                worst[mode] = (max(c.worst for c in lengths), all(c.passed for c in rows))
            print(f"  {arm:5s} {degrees:+6.1f} deg: exact {worst['exact'][0] * 1e3:.3f} mm "
                  f"({'pass' if worst['exact'][1] else 'FAIL'}), per-rail "
                  f"{worst['rails'][0] * 1e3:.3f} mm ({'pass' if worst['rails'][1] else 'FAIL'})")
            for mode in MODES:
                targets.append((f"{arm} abduction {degrees:g} deg, {mode}: validate's drop "
                                "check passes", worst[mode][1]))  # fmt: skip


def impacts(builds, targets) -> None:
    print("MuJoCo's loop gap under motor-driven impacts (1 s from neutral, every motor at its "
          "limit; the file's step beside the former 2 ms):")
    signs = impact_patterns()
    for arm in ARMS:
        path = builds[(arm, "exact")] / "meii_exo.xml"
        model = build_model(arm)
        efforts = np.array([model.coordinate(n).effort for n in ACTUATED])
        worst, former = 0.0, 0.0
        for s in signs:
            ctrl = dict(zip(ACTUATED, s * efforts, strict=True))
            _, _, gaps, warnings = mujoco_run(path, ctrl, 1.0)
            worst = max(worst, float(gaps.max()) if not warnings else np.inf)
            _, _, gaps2, warnings2 = mujoco_run(_stepped(path, 0.002), ctrl, 1.0)
            former = max(former, float(np.nanmax(gaps2)) if not warnings2 else np.inf)
        print(f"  {arm}: worst gap {worst:.2e} m over {len(signs)} sign patterns "
              f"(at 2 ms: {former:.2e} m{', diverged' if not np.isfinite(former) else ''})")
        targets.append((f"{arm}: MuJoCo's loops within 1e-5 m under motor-driven impacts",
                        worst <= 1e-5))  # fmt: skip


def impact_patterns() -> list[np.ndarray]:
    """Every motor at its limit in either direction, the rails together (alone, or against
    the elbow and forearm), and each motor alone: the sign of each motor's force. (Rails
    driven against each other tilt the wrist past 60 deg and through the slider plane, out of
    the robot's workspace, where no engine's loops hold: docs/mujoco.md.)"""
    patterns = [np.ones(5), -np.ones(5), np.array([0, 0, 1, 1, 1.0]),
                np.array([0, 0, -1, -1, -1.0]), np.array([1, 1, -1, -1, -1.0]),
                np.array([-1, -1, 1, 1, 1.0])]  # fmt: skip
    for k in range(5):
        for sign in (1.0, -1.0):
            single = np.zeros(5)
            single[k] = sign
            patterns.append(single)
    return patterns


def _stepped(path: Path, step: float) -> Path:
    """A copy of an MJCF with another timestep (beside it, so that its meshes resolve)."""
    from lxml import etree

    root = etree.parse(str(path)).getroot()
    root.find("option").set("timestep", repr(step))
    out = path.with_name(f"stepped_{step:g}.xml")
    out.write_bytes(etree.tostring(root))
    return out


# --------------------------------------------------------------------------------------
# The replay.


def reference_motion(model, t):
    """A smooth 2 s motion from rest to rest: u (N, 5), du, ddu in the actuated set (from the
    anatomical one: the elbow, the forearm, alpha, beta and xc each ``a (1 - cos(pi t)) / 2``
    or its double-frequency twin)."""
    w = math.pi / (t[-1] - t[0]) * 2.0  # one full cosine over the motion: rest at both ends
    shapes = [(model.coordinate("elbow_flexion").default, -0.4, 1),
              (model.coordinate("forearm_pronation").default, 0.5, 1),
              (0.0, math.radians(20.0), 1), (0.0, math.radians(12.0), 2),
              (model.neutral_xc, -0.015, 1)]  # fmt: skip
    x, dx, ddx = [], [], []
    for start, amplitude, harmonic in shapes:
        k = harmonic * w
        x.append(start + amplitude * (1 - np.cos(k * t)) / 2)
        dx.append(amplitude * k * np.sin(k * t) / 2)
        ddx.append(amplitude * k * k * np.cos(k * t) / 2)
    x, dx, ddx = (np.column_stack(v) for v in (x, dx, ddx))
    dyn = Dynamics(model)
    state, du, ddu, _, _ = dyn.actuated_motion(x, dx, ddx, "anatomical")
    return state.u, du, ddu, x


def replay(builds, targets) -> None:
    print("replay of the closed-chain dynamics' forces (with friction) for a smooth 2 s motion, "
          "light PD (kp 50 N m/rad, 5000 N/m), worst tracking error alpha / beta (deg), rails "
          "(mm):")
    arm = "right"
    model = build_model(arm)
    t = np.arange(0.0, 2.0 + 1e-9, CONTROL_STEP)
    u_ref, du_ref, ddu_ref, x_ref = reference_motion(model, t)
    rows = {}
    for mode, friction in (("exact", True), ("rails", True), ("exact", False)):
        dyn = Dynamics(model, friction=friction)
        tau_ff = dyn.inverse(u_ref, du_ref, ddu_ref)
        folder = builds[(arm, mode)]
        for engine in ("opensim", "mujoco"):
            run = _replay_opensim if engine == "opensim" else _replay_mujoco
            errors = _tracking(model, run(folder, t, u_ref, du_ref, tau_ff, friction), u_ref,
                               x_ref)  # fmt: skip
            label = f"{mode}{'' if friction else ', frictionless'}"
            rows[(label, engine)] = errors
            print(f"  {label:18s} {engine:7s}: alpha {errors[0]:.4f} deg, beta {errors[1]:.4f} "
                  f"deg, rails {errors[2]:.4f} mm")
            if (mode, friction) == ("exact", True):
                angle, length = REPLAY_TARGETS[engine]
                targets.append((f"replay {engine}: alpha, beta within {angle} deg, rails within "
                                f"{length} mm", errors[0] <= angle and errors[1] <= angle
                                and errors[2] <= length))  # fmt: skip


def _tracking(model, u, u_ref, x_ref):
    """Worst |alpha - ref|, |beta - ref| (deg) and rail error (mm) over the replay."""
    from meii_model.kinematics.rps import FORWARD

    sol = solve_rps(u[:, 2:5], FORWARD, params=model.params)
    alpha = np.degrees(np.abs(sol.q[:, VARIABLE_INDEX["alpha"]] - x_ref[:, 2]))
    beta = np.degrees(np.abs(sol.q[:, VARIABLE_INDEX["beta"]] - x_ref[:, 3]))
    rails = 1e3 * np.abs(u[:, 2:5] - u_ref[:, 2:5])
    return float(np.max(alpha)), float(np.max(beta)), float(np.max(rails))


def _pd(k, u, du, u_ref, du_ref, tau_ff):
    return tau_ff[k] + KP * (u_ref[k] - u) + KD * (du_ref[k] - du)


def _replay_mujoco(folder: Path, t, u_ref, du_ref, tau_ff, friction: bool):
    mujoco = mjcf_engine._mujoco()
    engine = mjcf_engine.load(folder / "meii_exo.xml")
    model, data = engine.model, engine.data
    if not friction:
        for name in ("dof_damping", "dof_frictionloss", "tendon_damping", "tendon_frictionloss"):
            getattr(model, name)[:] = 0.0
    mujoco.mj_resetDataKeyframe(model, data, 0)
    q_adr = [engine.qpos_index[COORDINATE_NAMES.index(n)] for n in ACTUATED]
    v_adr = [engine.dof_index[COORDINATE_NAMES.index(n)] for n in ACTUATED]
    motors = [model.actuator(f"{n}_motor").id for n in ACTUATED]
    _start(engine, u_ref[0])
    out = [data.qpos[q_adr].copy()]
    per = int(round(CONTROL_STEP / model.opt.timestep))
    for k in range(len(t) - 1):
        data.ctrl[motors] = _pd(k, data.qpos[q_adr], data.qvel[v_adr], u_ref, du_ref, tau_ff)
        for _ in range(per):
            mujoco.mj_step(model, data)
        out.append(data.qpos[q_adr].copy())
    return np.array(out)


def _start(engine, u0) -> None:
    """MuJoCo at the replay's first pose (the wrist solved), at rest."""
    mujoco = mjcf_engine._mujoco()
    from meii_model.kinematics.rps import FORWARD

    q = engine.model.key_qpos[0][list(engine.qpos_index)].copy()
    q[5], q[7] = u0[0], u0[1]
    sol = solve_rps(u0[2:5], FORWARD)
    q[8:17] = serial_from_rps(sol.q)[0]
    engine.data.qpos[:] = engine.model.key_qpos[0]
    engine._set(q)
    engine.data.qvel[:] = 0.0
    mujoco.mj_forward(engine.model, engine.data)


def _replay_opensim(folder: Path, t, u_ref, du_ref, tau_ff, friction: bool):
    """OpenSim with the PD held over each CONTROL_STEP: the actuators' override forces set
    between integrations (a new Manager each step: a changed override is a new state)."""
    from meii_model.kinematics.rps import FORWARD

    osim = opensim_module()
    with captured_log():
        model = osim.Model(str(folder / "meii_exo.osim"))
        state = model.initSystem()
        if not friction:
            forces = model.getForceSet()
            for i in range(forces.getSize()):
                if forces.get(i).getName().endswith("friction"):
                    forces.get(i).set_appliesForce(False)
            state = model.initSystem()
        coords = model.getCoordinateSet()
        actuated = [coords.get(n) for n in ACTUATED]
        actuators = [osim.ScalarActuator.safeDownCast(model.getActuators().get(f"{n}_actuator"))
                     for n in ACTUATED]  # fmt: skip
        for a in actuators:
            a.overrideActuation(state, True)
        u0 = u_ref[0]
        sol = solve_rps(u0[2:5], FORWARD)
        q9_17 = serial_from_rps(sol.q)[0]
        for name, value in zip(COORDINATE_NAMES[8:17], q9_17, strict=True):
            coords.get(name).setValue(state, float(value), False)
        for c, v in zip(actuated, u0, strict=True):
            c.setValue(state, float(v), False)
        wrist = physics.wrist_values(_q_from(model, state))[0]
        for name, value in zip(physics.WRIST_COORDINATES, wrist, strict=True):
            if coords.contains(name):
                coords.get(name).setValue(state, float(value), False)
        model.realizePosition(state)
        out = [[c.getValue(state) for c in actuated]]
        for k in range(len(t) - 1):
            u = np.array([c.getValue(state) for c in actuated])
            du = np.array([c.getSpeedValue(state) for c in actuated])
            tau = _pd(k, u, du, u_ref, du_ref, tau_ff)
            for a, f in zip(actuators, tau, strict=True):
                a.setOverrideActuation(state, float(f))
            manager = osim.Manager(model)
            manager.setIntegratorMethod(
                getattr(osim.Manager, f"IntegratorMethod_{RECOMMENDED_INTEGRATOR}"))
            manager.setIntegratorAccuracy(RECOMMENDED_ACCURACY)
            manager.initialize(state)
            state = osim.State(manager.integrate(float(t[k + 1])))  # the manager owns its state
            out.append([c.getValue(state) for c in actuated])
    return np.array(out)


def _q_from(model, state) -> np.ndarray:
    coords = model.getCoordinateSet()
    return np.array([[coords.get(n).getValue(state) for n in COORDINATE_NAMES]])


# --------------------------------------------------------------------------------------
# Cost, and the mass split's effect on M and G.


def cost(builds, targets) -> None:
    print("wall time per simulated second, 1 s passive drop (OpenSim: the recommended CPodes 1e-6; "
          "MuJoCo: the file's RK4 step), the wrist body beside the per-rail baseline:")
    for engine in ("OpenSim", "MuJoCo"):
        walls = {}
        for mode in MODES:
            folder = builds[("right", mode)]
            if engine == "OpenSim":
                walls[mode] = simulate(folder / "meii_exo.osim", 1.0).wall
            else:
                walls[mode] = mjcf_engine.load(folder / "meii_exo.xml").drop(1.0).wall
        print(f"  {engine:7s}: exact {walls['exact']:.2f} s, per-rail {walls['rails']:.2f} s "
              f"({walls['exact'] / walls['rails']:.2f}x)")
    path = builds[("right", "exact")] / "meii_exo.xml"
    former = mjcf_engine.load(_stepped(path, 0.002))
    start = time.perf_counter()
    former.drop(1.0)
    print(f"  MuJoCo at the former 2 ms step: {time.perf_counter() - start:.2f} s per simulated "
          "second (unstable on the stops' and the friction's stiff rows: docs/mujoco.md)")


def mass_effect(builds, targets) -> None:
    print("the wrist body's share of the ring: M(q), g(q) of q1..q18 against the paper's tree "
          "(relative to max|M|, max|g|), the body held to frame 5 / following its weld:")
    from meii_model.validate.sampling import sample_configurations
    from meii_model.writers.manifest import read_manifest

    folder = builds[("right", "exact")]
    q = sample_configurations(read_manifest(folder), 20, 0)
    model = build_model("right")
    ref_m, ref_g = model_dynamics(model, q, stand_ins="mjcf")
    engine = mjcf_engine.load(folder / "meii_exo.xml")
    welded_m, welded_g = engine.dynamics(q)
    mujoco = mjcf_engine._mujoco()
    full = np.zeros((engine.model.nv, engine.model.nv))
    held_m, held_g = [], []
    dof = list(engine.dof_index)
    for row in q:
        engine._set(row)
        engine.data.qvel[:] = 0.0
        mujoco.mj_forward(engine.model, engine.data)
        mjcf_engine.full_mass(mujoco, engine.model, engine.data, full)
        held_m.append(full[np.ix_(dof, dof)].copy())
        held_g.append(engine.data.qfrc_bias[dof].copy())
    scale_m, scale_g = np.abs(ref_m).max(), np.abs(ref_g).max()
    held = (np.abs(np.array(held_m) - ref_m).max() / scale_m,
            np.abs(np.array(held_g) - ref_g).max() / scale_g)
    welded = (np.abs(welded_m - ref_m).max() / scale_m, np.abs(welded_g - ref_g).max() / scale_g)
    print(f"  held to frame 5: M {held[0]:.2e}, g {held[1]:.2e}; following the weld: "
          f"M {welded[0]:.2e}, g {welded[1]:.2e} (20 configurations, MuJoCo)")
    targets.append(("the wrist body following its weld leaves M(q), g(q) the paper's (1e-12)",
                    max(welded) <= 1e-12))  # fmt: skip


def run():
    print_machine()
    targets: list[tuple[str, bool]] = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        builds = {(arm, mode): build(arm, out=root / f"{arm}_{mode}", formats="osim,mjcf",
                                     options=WriteOptions(wrist_friction=mode)).out_dir
                  for arm in ARMS for mode in MODES}  # fmt: skip
        friction_energy(builds, targets)
        stops(root, targets)
        drop_sweep(root, targets)
        impacts(builds, targets)
        replay(builds, targets)
        cost(builds, targets)
        mass_effect(builds, targets)
    return targets


if __name__ == "__main__":
    for description, met in run():
        print(f"{'met' if met else 'MISSED'}: {description}")
