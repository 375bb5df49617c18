"""A short forward simulation of the coupled model under gravity: it runs, the wrist's loops
stay closed, and the energy behaves as the bushings and the exo's friction say.

- Conservative run (the exo's friction forces and stops off, the cuffs' damping 0): kinetic +
  gravitational + every force's potential energy is conserved.
- Full run (every force of the file): that energy only falls, and the kinetic + gravitational
  energy changes by exactly the work of the model's forces (cuffs, friction, stops),
  integrated along the trajectory from their generalized forces as OpenSim applies them.

Each force's ``computePotentialEnergy`` is summed: OpenSim 4.6's ``Model.calcPotentialEnergy``
counts a BushingForce's spring twice (measured: docs/coupling.md)."""

from __future__ import annotations

import numpy as np
import pytest

from meii_model.commands.coupling.couple import COUPLED_NAME
from meii_model.engines.opensim_engine import opensim_module
from meii_model.engines.opensim_simulation import stop_springs
from meii_model.kinematics.serial import COORDINATE_NAMES

#: OpenSim simulations: make test runs them, make test-fast does not.
pytestmark = pytest.mark.slow

LOOP_TOLERANCE = 1e-6
CUFFS = ("upper_arm_cuff", "forearm_cuff", "handle_cuff")


def _simulate(path, conservative: bool, duration: float, steps: int):
    osim = opensim_module()
    model = osim.Model(str(path))
    forces = model.getForceSet()
    for i in range(forces.getSize()):
        force = forces.get(i)
        if force.getName() in CUFFS:
            if conservative:
                bushing = osim.BushingForce.safeDownCast(force)
                bushing.set_rotational_damping(osim.Vec3(0))
                bushing.set_translational_damping(osim.Vec3(0))
        elif conservative:
            force.set_appliesForce(False)
    state = model.initSystem()
    bodies = model.getBodySet()
    g = -model.getGravity().to_numpy()
    solver = osim.InverseDynamicsSolver(model)
    applied = [forces.get(i) for i in range(forces.getSize())
               if forces.get(i).get_appliesForce()]  # fmt: skip
    # The forces that store energy: the bushings' springs and the stops' (the others,
    # friction and actuators, store none); the stops are expressions, whose springs'
    # energy OpenSim does not know: their law's (opensim_simulation.stop_springs).
    springs = [cast(f) for f in applied for cast in (osim.BushingForce.safeDownCast,
               osim.CoordinateLimitForce.safeDownCast) if cast(f) is not None]  # fmt: skip
    stops = stop_springs(model)
    coordinates = [model.getCoordinateSet().get(n) for n in COORDINATE_NAMES]

    def energies(s):
        model.realizeDynamics(s)
        height = sum(bodies.get(i).getMass() * (g @ bodies.get(i).findStationLocationInGround(
            s, bodies.get(i).getMassCenter()).to_numpy()) for i in range(bodies.getSize()))
        mechanical = model.calcKineticEnergy(s) + height
        stored = sum(f.computePotentialEnergy(s) for f in springs) + sum(
            float(stop.potential_energy(coordinates[k].getValue(s))) for k, stop in stops)
        return mechanical, mechanical + stored

    def power(s):
        """Power (W) of every applied force but gravity, through inverse dynamics."""
        zero = osim.Vector(s.getNU(), 0.0)

        def residual(on):
            for force in applied:
                force.setAppliesForce(s, on)
            model.realizeDynamics(s)
            return solver.solve(s, zero).to_numpy().copy()

        generalized = residual(False) - residual(True)
        return float(generalized @ s.getU().to_numpy())

    manager = osim.Manager(model)
    # 1e-8 holds the conservative run's energy to 5e-10 J; with the exo's friction (its
    # static ramp is stiff) 1e-6 at a tenth of the cost, the work then summed over 400
    # records (at 200 the trapezoids miss the friction's fast swings by 1.6%)
    manager.setIntegratorAccuracy(1e-8 if conservative else 1e-6)
    manager.initialize(state)
    records = {"mechanical": [], "total": [], "power": [], "loops": [], "speed": []}

    def record(s):
        mechanical, total = energies(s)
        records["mechanical"].append(mechanical)
        records["total"].append(total)
        records["power"].append(power(osim.State(s)))
        qerr = s.getQErr()
        records["loops"].append(max((abs(qerr.get(i)) for i in range(qerr.size())), default=0))
        records["speed"].append(abs(model.getCoordinateSet().get("elbow_flexion")
                                    .getSpeedValue(s)))  # fmt: skip

    record(state)
    for k in range(1, steps + 1):
        record(manager.integrate(duration * k / steps))
    out = {key: np.array(value) for key, value in records.items()}
    dt = duration / steps
    out["work"] = np.concatenate([[0.0], np.cumsum(0.5 * (out["power"][1:] +
                                                          out["power"][:-1]) * dt)])
    return out


@pytest.fixture(scope="module")
def runs(coupled_embedded):
    path = coupled_embedded["right"].out_dir / COUPLED_NAME
    return {"conservative": _simulate(path, True, 0.2, 10),
            "full": _simulate(path, False, 0.1, 400)}  # fmt: skip


def test_the_coupled_model_falls_under_gravity_with_the_loops_closed(runs):
    full = runs["full"]
    assert full["loops"].max() <= LOOP_TOLERANCE
    assert full["speed"].max() > 0.1  # it moves: the exo is unactuated and the arm is free


def test_energy_is_conserved_without_dissipation_and_only_falls_with_it(runs):
    conservative = runs["conservative"]["total"]
    assert np.abs(conservative - conservative[0]).max() < 1e-6  # J
    full = runs["full"]["total"]
    assert np.all(np.diff(full) <= 1e-9) and full[-1] < full[0] - 1e-3


def test_the_energy_changes_by_the_work_of_the_cuffs_and_the_friction(runs):
    full = runs["full"]
    change = full["mechanical"] - full["mechanical"][0]
    assert np.abs(change).max() > 1e-2
    assert np.allclose(change, full["work"], rtol=0.02, atol=2e-4 * np.abs(change).max())


def test_the_fetched_full_body_model_simulates_with_the_exo(coupled_pose2sim):
    run = _simulate(coupled_pose2sim["right"].out_dir / COUPLED_NAME, False, 0.1, 5)
    assert run["loops"].max() <= LOOP_TOLERANCE
    assert np.all(np.diff(run["total"]) <= 1e-9) and run["speed"].max() > 0.05


def test_the_coupled_exo_s_motors_stay_within_their_effort_limits(coupled_embedded):
    """OpenSim applies a control beyond its bounds as given; the coupled model's motors
    are the exo's, and ``bounded_controller`` (the project's simulations' controller) holds
    them to their effort limits there too: 3 asked on the elbow gives its 10 N m."""
    from meii_model.engines.opensim_simulation import bounded_controller

    osim = opensim_module()
    model = osim.Model(str(coupled_embedded["right"].out_dir / COUPLED_NAME))
    bounded_controller(model, {"elbow_flexion_actuator": 3.0, "rail1_translation_actuator": -2.0})
    state = model.initSystem()
    model.realizeDynamics(state)
    applied = {name: osim.ScalarActuator.safeDownCast(model.getActuators().get(name))
               .getActuation(state) for name in ("elbow_flexion_actuator",
                                                 "rail1_translation_actuator")}  # fmt: skip
    assert applied == pytest.approx({"elbow_flexion_actuator": 10.0,
                                     "rail1_translation_actuator": -50.0})
