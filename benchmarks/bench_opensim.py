"""OpenSim with the built model: the drop, the integrator, the assembly, the analysis route.

Figures (docs/opensim.md quotes them), each beside its baseline measured in the same run:

- a 1 s passive drop from neutral: how far past its limits each actuated joint goes, with
  the file as written and with the friction forces switched off (the stops alone);
- the loop gap and the wall time per simulated second for RungeKuttaMerson and CPodes at
  accuracies 1e-4, 1e-6, 1e-8: the recommended settings must keep the gap below 1e-6 m;
- ``Model::assemble`` per frame on frames already closed, for the file as written and with
  each suspect removed (clamped ranges, free-to-satisfy coordinates, the constraints);
- the route from a recording to analyses for 200 frames (target < 2 s each): TableReporter
  over a StatesTrajectory, AnalyzeTool BodyKinematics through the API and the setup XML;
  baseline: createFromStatesTable with assembly on;
- the per-rail friction equivalent (``--wrist-friction rails``, the URDF's) against Table 2's
  rows about alpha and beta over the wrist range, and what InverseDynamicsTool reports for
  the dependent coordinates of a closed chain;
- what OpenSim does with a CoordinateActuator's control bounds in a forward simulation: a
  control of 3 on the elbow's, applied raw and through ``bounded_controller``.

The exact wrist friction against the per-rail files, the stops and the replay:
benchmarks/bench_sim.py.

Run: ``python -m benchmarks opensim``.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._timing import fd_output, print_machine
from meii_model.commands.build import build
from meii_model.commands.motion import convert
from meii_model.engines import opensim_analysis
from meii_model.engines.opensim_engine import opensim_module
from meii_model.engines.opensim_simulation import (
    LOOP_TOLERANCE,
    RECOMMENDED_ACCURACY,
    RECOMMENDED_INTEGRATOR,
    simulate,
)
from meii_model.kinematics.rps import FORWARD, INVERSE, solve_rps, velocity_map
from meii_model.robot import physics
from meii_model.robot.model import build_model

REPO = Path(__file__).resolve().parents[1]
ACCURACIES = (1e-4, 1e-6, 1e-8)
ROUTE_TARGET = 2.0  # s for 200 frames
#: The friction forces of a default build (the wrist rows on the wrist body).
FRICTION = ("elbow_flexion_friction", "forearm_pronation_friction", "wrist_alpha_friction",
            "wrist_beta_friction")  # fmt: skip


def _excursions(model, sim) -> str:
    parts = []
    for spec in model.coordinates:
        if spec.role != "actuated":
            continue
        v = sim.coordinate(spec.name)
        over = max(spec.lower - v.min(), v.max() - spec.upper, 0.0)
        unit, scale = ("mm", 1e3) if spec.kind == "prismatic" else ("deg", 180 / math.pi)
        parts.append(f"{spec.name.split('_')[0]} {over * scale:.3f} {unit}")
    return ", ".join(parts)


def drops(paths, targets) -> None:
    print("1 s passive drop from neutral (recommended settings): beyond the limits")
    for arm, path in paths.items():
        model = build_model(arm)
        full = simulate(path, 1.0)
        bare = simulate(path, 1.0, disabled=FRICTION)
        print(f"  {arm:5s} as written:  {_excursions(model, full)}; gap {full.loop_gap.max():.1e}"
              f" m; {full.wall:.2f} s wall")  # fmt: skip
        print(f"  {arm:5s} no friction: {_excursions(model, bare)}; gap {bare.loop_gap.max():.1e}"
              f" m; {bare.wall:.2f} s wall")  # fmt: skip
        ok = all(
            max(s.lower - full.coordinate(s.name).min(), full.coordinate(s.name).max() - s.upper)
            <= (1e-3 if s.kind == "prismatic" else math.radians(1.0))
            for s in model.coordinates if s.role == "actuated"
        )  # fmt: skip
        targets.append((f"{arm}: drop within +-1 mm / +-1 deg", ok))


CPODES_WARNING = "[CPODES WARNING]"


def _simulate_quietly(*args, **kwargs):
    """(``simulate(...)`` or the RuntimeError it raised, what was printed in one line).

    CPodes writes its warning blocks to the C streams, past OpenSim's logger: they are
    captured at file descriptors 1 and 2 and counted, not shown."""
    with fd_output() as out:
        try:
            result = simulate(*args, **kwargs)
        except RuntimeError as exc:
            result = exc
    warnings = out.count(CPODES_WARNING)
    if warnings:
        return result, f"CPodes printed {warnings} warning{'' if warnings == 1 else 's'}"
    return result, f"printed {out.text.strip()[:80]!r}" if out.text.strip() else ""


def cpodes_impact(path) -> None:
    """CPodes on the frictionless drop, where a rail hits its stop at about 0.5 m/s."""
    sim, note = _simulate_quietly(path, 1.0, 1e-8, disabled=FRICTION, integrator="CPodes")
    note = f"; {note}" if note else ""
    if isinstance(sim, RuntimeError):
        print(f"CPodes 1e-8, friction off: failed ({' '.join(str(sim).split())[-90:]}){note}")
    else:
        print(f"CPodes 1e-8, friction off: gap {sim.loop_gap.max():.1e} m, {sim.wall:.2f} s"
              f"{note}")


def integrator(path, targets) -> None:
    print("integrator, accuracy -> loop gap over a 1 s drop, wall per simulated second")
    for method in ("RungeKuttaMerson", "CPodes"):
        for accuracy in ACCURACIES:
            sim, note = _simulate_quietly(path, 1.0, accuracy, integrator=method)
            note = f"; {note}" if note else ""
            if isinstance(sim, RuntimeError):
                print(f"  {method:16s} {accuracy:.0e}: failed ({str(sim).splitlines()[-1]}){note}")
                continue
            top = sim.coordinate("rail1_translation").max()
            print(f"  {method:16s} {accuracy:.0e}: gap {sim.loop_gap.max():.2e} m, "
                  f"{sim.wall:.2f} s wall, rail 1 max {top:.6f} m, "
                  f"energy lost {sim.energy[0] - sim.energy[-1]:.6f} J{note}")  # fmt: skip
            if (method, accuracy) == (RECOMMENDED_INTEGRATOR, RECOMMENDED_ACCURACY):
                targets.append(("recommended settings keep the loops within 1e-6 m",
                                sim.loop_gap.max() < LOOP_TOLERANCE))  # fmt: skip


def assembly(path, mot) -> None:
    osim = opensim_module()
    table = osim.TimeSeriesTable(str(mot))
    labels, data = list(table.getColumnLabels()), table.getMatrix().to_numpy()[:40]
    print("Model::assemble on closed frames (40 frames): ms per frame, largest move")

    def run(name, edit):
        model = osim.Model(str(path))
        edit(model)
        state = model.initSystem()
        coordinates = [model.getCoordinateSet().get(n) for n in labels]
        moved, start = 0.0, time.perf_counter()
        for row in data:
            for c, v in zip(coordinates, row, strict=True):
                if not c.getLocked(state):
                    c.setValue(state, float(v), False)
            model.realizePosition(state)
            model.assemble(state)
            moved = max(moved, max(abs(c.getValue(state) - v)
                                   for c, v in zip(coordinates, row, strict=True)))  # fmt: skip
        ms = (time.perf_counter() - start) / len(data) * 1e3
        print(f"  {name:38s} {ms:7.2f} ms  moved {moved:.1e}")

    def each(attr, value):
        def edit(model):
            cs = model.getCoordinateSet()
            for i in range(cs.getSize()):
                getattr(cs.get(i), attr)(value)
        return edit

    def accuracy(value):
        return lambda model: model.set_assembly_accuracy(value)

    def no_constraints(model):
        model.updConstraintSet().clearAndDestroy()

    run("as written (baseline)", lambda model: None)
    run("assembly_accuracy 1e-6", accuracy(1e-6))
    run("not clamped", each("set_clamped", False))
    run("none free to satisfy constraints", each("set_is_free_to_satisfy_constraints", False))
    run("without the loop constraints", no_constraints)


def route(build_dir, folder, targets) -> None:
    osim = opensim_module()
    mot, states = folder / "trial.mot", folder / "trial_states.sto"
    start = time.perf_counter()
    convert(REPO / "examples" / "trial_encoders.csv", build_dir, mot, states_path=states)
    print(f"route, 200 frames: meii-model motion --states {time.perf_counter() - start:.2f} s")
    path = build_dir / "meii_exo.osim"
    model = osim.Model(str(path))
    model.initSystem()
    for i in range(model.getCoordinateSet().getSize()):  # else setValue refuses them
        model.getCoordinateSet().get(i).set_locked(False)
    model.initSystem()
    start = time.perf_counter()
    osim.StatesTrajectory.createFromStatesTable(model, osim.TimeSeriesTable(str(states)),
                                                False, False, True)  # fmt: skip
    print(f"  baseline createFromStatesTable(assemble=True): {time.perf_counter() - start:.2f} s")
    for name, fn in (
        ("TableReporter over StatesTrajectory", lambda: opensim_analysis.report(path, states)),
        ("AnalyzeTool BodyKinematics (API)",
         lambda: opensim_analysis.analyze(path, states, folder / "api")),
        ("AnalyzeTool BodyKinematics (setup XML)",
         lambda: opensim_analysis.run_setup(folder / "trial_analyze.xml")),
    ):  # fmt: skip
        start = time.perf_counter()
        result = fn()
        seconds = time.perf_counter() - start
        log = result[-1]
        print(f"  {name:40s} {seconds:.2f} s  log {'empty' if not log else repr(log[:80])}")
        targets.append((f"{name} < {ROUTE_TARGET} s, no warning", seconds < ROUTE_TARGET
                        and not log))  # fmt: skip


def rail_equivalent() -> None:
    """Per-rail law vs Table 2's rows, over the wrist range and random rail speed directions:
    the viscous power and the static force on the rails (rho^T tau)."""
    model = build_model("right")
    rows = physics.rps_friction(model)
    rails = physics.rail_friction(model)
    rng = np.random.default_rng(0)
    n = 2000
    pose = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n),
                            rng.uniform(0.08, 0.11, n)])  # fmt: skip
    sol = solve_rps(pose, given=INVERSE)
    ok = sol.status == 0
    rho = velocity_map(sol.q[ok], FORWARD)
    speeds = rng.normal(size=(int(ok.sum()), 3)) * 0.02
    rates = np.einsum("nij,nj->ni", rho, speeds)
    power_exact = sum(-row.viscous * rates[:, 6 + k] ** 2 for k, row in enumerate(rows))
    power_rail = sum(-r.viscous * speeds[:, i] ** 2 for i, r in enumerate(rails))
    err = np.abs(power_rail - power_exact) / np.abs(power_exact)
    fast = speeds * 10  # well above v0: Coulomb regime
    frates = np.einsum("nij,nj->ni", rho, fast)
    static_exact = sum(
        -row.static * np.sign(frates[:, 6 + k])[:, None] * rho[:, 6 + k, :]
        for k, row in enumerate(rows)
    )  # fmt: skip
    static_rail = np.column_stack([-r.static * np.sign(fast[:, i])
                                   for i, r in enumerate(rails)])  # fmt: skip
    serr = np.linalg.norm(static_rail - static_exact, axis=1) / np.linalg.norm(static_exact,
                                                                               axis=1)
    print("per-rail wrist friction vs Table 2 about alpha, beta (|alpha|,|beta| <= 29 deg, "
          f"{int(ok.sum())} poses, random rail speeds):")
    print(f"  viscous power: median {np.median(err):.0%}, 95th percentile "
          f"{np.percentile(err, 95):.0%} relative")
    print(f"  Coulomb rail forces: median {np.median(serr):.0%}, 95th percentile "
          f"{np.percentile(serr, 95):.0%} relative")


def inverse_dynamics(path) -> None:
    """What InverseDynamicsSolver (InverseDynamicsTool's solver) reports at rest at the
    default pose: open-tree generalized forces, non-zero on coordinates no motor drives."""
    from meii_model.engines.opensim_engine import load
    from meii_model.kinematics.serial import COORDINATE_NAMES

    osim = opensim_module()
    engine = load(path)
    state = osim.State(engine.default_state)
    engine.model.realizeDynamics(state)
    tau = osim.InverseDynamicsSolver(engine.model).solve(state, osim.Vector(state.getNU(), 0.0))
    tau = tau.to_numpy()
    print("InverseDynamicsSolver at rest, default pose (N m, N), constraints ignored:")
    for name, slot in zip(COORDINATE_NAMES, engine.speed_index, strict=True):
        if any(k in name for k in ("slider", "bearing", "rail", "elbow", "forearm")):
            print(f"  {name:20s} {tau[slot]: .4f}")
    # The rail forces that hold the closed chain: rho^T tau over q9..q17 (virtual work).
    from meii_model.kinematics.serial_map import rps_from_serial
    from meii_model.kinematics.velocities import serial_rates

    q = engine.default_q
    qp = rps_from_serial(q[8:17])
    rho = velocity_map(qp, FORWARD)[0]
    columns = np.array([serial_rates(qp, rho[:, j][None])[0] for j in range(3)]).T  # (9, 3)
    serial = tau[list(engine.speed_index)][8:17]
    print("  closed chain, rho^T tau: rail forces "
          + ", ".join(f"{f: .4f}" for f in columns.T @ serial) + " N")


def control_bounds(path) -> None:
    """A control of 3 on the elbow's actuator (bounds -1 .. 1, optimal force 10 N m): the
    generalized force OpenSim applies, raw (a PrescribedController) and clipped
    (``bounded_controller``)."""
    from meii_model.engines.opensim_simulation import bounded_controller

    osim = opensim_module()
    for label in ("PrescribedController, raw", "bounded_controller"):
        model = osim.Model(str(path))
        if label.startswith("bounded"):
            bounded_controller(model, {"elbow_flexion_actuator": 3.0})
        else:
            controller = osim.PrescribedController()
            controller.addActuator(model.getActuators().get("elbow_flexion_actuator"))
            controller.prescribeControlForActuator("elbow_flexion_actuator", osim.Constant(3.0))
            model.addController(controller)
        state = model.initSystem()
        model.realizeDynamics(state)
        actuator = osim.ScalarActuator.safeDownCast(
            model.getActuators().get("elbow_flexion_actuator"))
        print(f"  control 3 on the elbow ({label}): {actuator.getActuation(state):.3f} N m "
              f"(effort limit {actuator.getOptimalForce():g} N m)")


def run():
    print_machine()
    targets: list[tuple[str, bool]] = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        paths = {arm: build(arm, out=folder / arm, formats="osim").out_dir / "meii_exo.osim"
                 for arm in ("right", "left")}  # fmt: skip
        drops(paths, targets)
        integrator(paths["right"], targets)
        cpodes_impact(paths["right"])
        route_dir = folder / "route"
        route_dir.mkdir()
        route(paths["right"].parent, route_dir, targets)
        assembly(paths["right"], route_dir / "trial.mot")
        rail_equivalent()
        print("what OpenSim 4.6 does with control bounds in a forward simulation:")
        control_bounds(paths["right"])
        inverse_dynamics(paths["right"])
    return targets


if __name__ == "__main__":
    for description, met in run():
        print(f"{'met' if met else 'MISSED'}: {description}")
