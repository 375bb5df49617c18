"""Forward simulation of a built ``.osim`` in OpenSim, with the recommended integrator settings.

The loops of the wrist are PointConstraints, which OpenSim's integrators hold only to their
accuracy: :data:`RECOMMENDED_ACCURACY` keeps them closed within
:data:`LOOP_TOLERANCE` (docs/opensim.md gives the measured gap and wall time per simulated
second at each accuracy). :func:`simulate` runs a simulation from the file's default pose,
passive (the actuators get no controls, so they apply nothing) or driven by ``controls``
through :func:`bounded_controller`, and records the coordinates, the loop gap and the energy
at every reporting interval.

The effort limits: a CoordinateActuator applies ``optimal_force * control``, and OpenSim 4.6
clamps no control to the actuator's ``min_control`` .. ``max_control`` in a forward
simulation (measured: a control of 3 on the elbow's 10 N m actuator applies 30 N m; only
optimizers such as Moco keep within the bounds). :func:`bounded_controller` clips every
control to its actuator's bounds before OpenSim sees it, so that a simulation through it
never exceeds the hardware's effort limits (the .osim's bounds, [-1, 1] times the limit).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meii_model.engines.opensim_engine import captured_log, opensim_module
from meii_model.errors import InputError, shown
from meii_model.kinematics.serial import COORDINATE_NAMES, PRISMATIC, REVOLUTE
from meii_model.robot import physics

#: The integrator and accuracy this project recommends for the built models (docs/opensim.md):
#: the stops (K = 20000) and the ramp of Table 2's static friction (v0 = 0.01) make a drop
#: stiff, and the implicit CPodes at 1e-6 holds the loops within 3e-7 m over a 1 s drop in
#: 4-6 s of wall time where OpenSim's default RungeKuttaMerson at 1e-6 takes 40-65 s with
#: the wrist body's exact friction (measured, benchmarks/bench_opensim.py).
RECOMMENDED_INTEGRATOR = "CPodes"
RECOMMENDED_ACCURACY = 1e-6
#: Should CPodes give up (its corrector can fail on a hard impact), :func:`simulate` runs
#: again from the start with this explicit integrator at the same accuracy: slower, never
#: failing; :attr:`Simulation.integrator` names the one that ran.
FALLBACK_INTEGRATOR = "RungeKuttaMerson"
#: OpenSim 4.6's integrators (``Manager.IntegratorMethod_<name>``).
INTEGRATORS = ("ExplicitEuler", "RungeKutta2", "RungeKutta3", "RungeKuttaFeldberg",
               "RungeKuttaMerson", "SemiExplicitEuler2", "Verlet", "CPodes")
#: The loop gap (m) the recommended settings must keep.
LOOP_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class Simulation:
    """What :func:`simulate` recorded, at ``time`` (N,) s."""

    time: np.ndarray
    q: np.ndarray  # (N, 18) q1..q18, rad and m
    u: np.ndarray  # (N, 18) their speeds
    loop_gap: np.ndarray  # (N,) max |getQErr| of the loops (m) and the wrist body's weld
    energy: np.ndarray  # (N,) kinetic + gravity + the stops' springs (physics.HardStop), J
    wall: float  # s of wall time spent integrating
    log: str  # what OpenSim logged (warnings and errors)
    integrator: str = RECOMMENDED_INTEGRATOR  # the one that ran (see FALLBACK_INTEGRATOR)

    def coordinate(self, name: str) -> np.ndarray:
        return self.q[:, COORDINATE_NAMES.index(name)]


def control_bounds(model) -> dict[str, tuple[float, float]]:
    """Actuator name -> (min_control, max_control) of every ScalarActuator of an OpenSim
    model (the build's CoordinateActuators: -1, 1)."""
    osim = opensim_module()
    actuators = model.getActuators()
    out = {}
    for i in range(actuators.getSize()):
        scalar = osim.ScalarActuator.safeDownCast(actuators.get(i))
        if scalar is not None:
            out[scalar.getName()] = (scalar.getMinControl(), scalar.getMaxControl())
    return out


def bounded_controller(model, controls: Mapping[str, float | tuple]):
    """A PrescribedController that drives the actuators ``controls`` names (actuator name ->
    a constant control, or (times, values) of a piecewise linear one), every value clipped
    to that actuator's ``min_control`` .. ``max_control``, added to ``model`` (call
    ``initSystem`` after). OpenSim applies a control as given (module docstring): the clip
    is what keeps a forward simulation within the effort limits."""
    osim = opensim_module()
    bounds = control_bounds(model)
    controller = osim.PrescribedController()
    controller.setName("bounded_controls")
    for name, control in controls.items():
        if name not in bounds:
            raise InputError(f"controls: {name!r} is not an actuator of the model "
                             f"({', '.join(sorted(bounds))})")  # fmt: skip
        low, high = bounds[name]
        try:
            arrays = [np.asarray(v, dtype=float) for v in
                      (control if isinstance(control, tuple) else (control,))]  # fmt: skip
        except (TypeError, ValueError):
            arrays = [np.array(np.nan)]
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise InputError(f"controls: {name}: {shown(control)}: finite numbers are allowed")
        controller.addActuator(model.getActuators().get(name))
        if isinstance(control, tuple):
            times, values = arrays
            function = osim.PiecewiseLinearFunction()
            for t, v in zip(times, np.clip(values, low, high), strict=True):
                function.addPoint(float(t), float(v))
        else:
            function = osim.Constant(float(np.clip(float(control), low, high)))
        controller.prescribeControlForActuator(name, function)
    model.addController(controller)
    return controller


def stop_springs(model) -> list[tuple[int, physics.HardStop]]:
    """(index in q1..q18, the stop's law) of every stop force the model applies
    (``<coordinate>_stop``): their springs' energy, which an ExpressionBasedCoordinateForce
    does not report to ``calcPotentialEnergy``, from the law the writer wrote
    (``physics.HardStop``, at the coordinate's range)."""
    forces = model.getForceSet()
    out = []
    for k, name in enumerate(COORDINATE_NAMES):
        force_name = f"{name}_stop"
        if not forces.contains(force_name) or not forces.get(force_name).get_appliesForce():
            continue
        if forces.get(force_name).getConcreteClassName() != "ExpressionBasedCoordinateForce":
            continue  # a CoordinateLimitForce reports its own
        coordinate = model.getCoordinateSet().get(name)
        kind = PRISMATIC if coordinate.getMotionType() == 2 else REVOLUTE
        out.append((k, physics.HardStop(
            name, kind, coordinate.getRangeMin(), coordinate.getRangeMax(),
            physics.STOP_STIFFNESS, physics.STOP_DAMPING, physics.STOP_TRANSITION[kind])))
    return out


def simulate(
    path: str | Path, duration: float = 1.0, accuracy: float = RECOMMENDED_ACCURACY,
    interval: float = 0.01, disabled: Sequence[str] = (), integrator: str = RECOMMENDED_INTEGRATOR,
    controls: Mapping[str, float | tuple] | None = None,
    fallback: str | None = FALLBACK_INTEGRATOR,
) -> Simulation:  # fmt: skip
    """A forward simulation of the ``.osim`` at ``path`` for ``duration`` s from its default
    pose: passive, or driven by ``controls`` (actuator name -> control, see
    :func:`bounded_controller`: clipped to the actuator's bounds). ``disabled`` names forces
    (e.g. ``"elbow_flexion_friction"``) switched off for the run; the file is not changed.
    If ``integrator`` gives up (OpenSim raises), the run starts again with ``fallback``
    (None: the error is raised)."""
    path = Path(path)
    if not path.is_file():
        hint = f" (a build folder: {path / 'meii_exo.osim'})" if path.is_dir() else ""
        raise InputError(f"{path}: not a .osim file{hint}")
    for name in (integrator, fallback):
        if name is not None and name not in INTEGRATORS:
            raise InputError(f"integrator {shown(name)}: one of {', '.join(INTEGRATORS)}")
    try:
        return _simulate(path, duration, accuracy, interval, disabled, integrator, controls)
    except RuntimeError:  # the integrator gave up; bad input is an InputError before this
        if fallback is None or fallback == integrator:
            raise
        return _simulate(path, duration, accuracy, interval, disabled, fallback, controls)


def _simulate(path, duration, accuracy, interval, disabled, integrator,
              controls) -> Simulation:  # fmt: skip
    osim = opensim_module()
    with captured_log() as sink:
        model = osim.Model(str(path))
        if controls:
            bounded_controller(model, controls)
        model.initSystem()
        forces = model.getForceSet()
        for name in disabled:
            if not forces.contains(name):
                known = ", ".join(forces.get(i).getName() for i in range(forces.getSize()))
                raise InputError(f"disabled: {shown(name)} is not a force of {path.name} "
                                 f"({known})")  # fmt: skip
            forces.get(name).set_appliesForce(False)
        state = model.initSystem()
        coordinates = [model.getCoordinateSet().get(name) for name in COORDINATE_NAMES]
        springs = stop_springs(model)
        manager = osim.Manager(model)
        manager.setIntegratorMethod(getattr(osim.Manager, f"IntegratorMethod_{integrator}"))
        manager.setIntegratorAccuracy(accuracy)
        state.setTime(0.0)
        manager.initialize(state)
        times = np.arange(0.0, duration + interval / 2, interval)
        rows = []
        wall = 0.0
        for t in times:
            if t > 0:
                start = time.perf_counter()
                state = manager.integrate(float(t))
                wall += time.perf_counter() - start
            model.realizeDynamics(state)
            rows.append((
                [c.getValue(state) for c in coordinates],
                [c.getSpeedValue(state) for c in coordinates],
                float(np.max(np.abs(state.getQErr().to_numpy()), initial=0.0)),
                model.calcKineticEnergy(state) + model.calcPotentialEnergy(state)
                + sum(float(stop.potential_energy(coordinates[k].getValue(state)))
                      for k, stop in springs),
            ))  # fmt: skip
        log = sink.getString()
    return Simulation(
        time=times, q=np.array([r[0] for r in rows]), u=np.array([r[1] for r in rows]),
        loop_gap=np.array([r[2] for r in rows]), energy=np.array([r[3] for r in rows]),
        wall=wall, log=log, integrator=integrator,
    )  # fmt: skip


__all__ = [
    "FALLBACK_INTEGRATOR", "LOOP_TOLERANCE", "RECOMMENDED_ACCURACY", "RECOMMENDED_INTEGRATOR",
    "Simulation", "bounded_controller", "control_bounds", "simulate", "stop_springs",
]  # fmt: skip
