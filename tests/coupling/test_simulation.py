"""A short forward simulation of the coupled model under gravity: it runs, the wrist's loops
stay closed, and the energy is conserved without damping and only falls with it.

The energy is kinetic + gravitational + the bushings' springs, each bushing's
``computePotentialEnergy``: OpenSim 4.6's ``Model.calcPotentialEnergy`` counts a
BushingForce's spring twice (measured: docs/coupling.md), so it is not used."""

from __future__ import annotations

import numpy as np
import pytest

from meii_model.coupling.couple import COUPLED_NAME
from meii_model.engines.opensim_engine import opensim_module
from meii_model.model import build_model

#: OpenSim simulations and equilibrium sweeps: make test runs them, make test-fast does not.
pytestmark = pytest.mark.slow


DURATION = 0.2
STEPS = 40
LOOP_TOLERANCE = 1e-6


def _simulate(path, bushing_damping: bool, friction: bool, duration: float = DURATION,
              steps: int = STEPS):
    osim = opensim_module()
    model = osim.Model(str(path))
    forces = model.getForceSet()
    bushings = []
    for i in range(forces.getSize()):
        bushing = osim.BushingForce.safeDownCast(forces.get(i))
        if bushing is not None:
            bushings.append(bushing)
            if not bushing_damping:
                bushing.set_rotational_damping(osim.Vec3(0))
                bushing.set_translational_damping(osim.Vec3(0))
        friction_force = osim.ExpressionBasedCoordinateForce.safeDownCast(forces.get(i))
        if friction_force is not None and not friction:
            friction_force.setExpression("0")
    state = model.initSystem()
    bodies = model.getBodySet()
    g = -model.getGravity().to_numpy()

    def energy(s):
        model.realizeDynamics(s)
        height = sum(bodies.get(i).getMass() * (g @ bodies.get(i).findStationLocationInGround(
            s, bodies.get(i).getMassCenter()).to_numpy()) for i in range(bodies.getSize()))
        return model.calcKineticEnergy(s) + height + sum(
            b.computePotentialEnergy(s) for b in bushings)  # fmt: skip

    manager = osim.Manager(model)
    manager.setIntegratorAccuracy(1e-7)
    manager.initialize(state)
    # Table 2's viscous rows as the model holds them: what the .osim's friction forces say.
    viscous = {c.name: c.damping for c in build_model("right").coordinates if c.damping > 0}
    coords = model.getCoordinateSet()

    def friction_power(s):
        if not friction:
            return 0.0
        return sum(b * coords.get(name).getSpeedValue(s) ** 2 for name, b in viscous.items())

    energies, loops, speeds, power = [energy(state)], [], [], [friction_power(state)]
    for k in range(1, steps + 1):
        s = manager.integrate(duration * k / steps)
        energies.append(energy(s))
        power.append(friction_power(s))
        qerr = s.getQErr()
        loops.append(max(abs(qerr.get(i)) for i in range(qerr.size())))
        speeds.append(abs(model.getCoordinateSet().get("elbow_flexion").getSpeedValue(s)))
    dissipated = np.concatenate([[0.0], np.cumsum(
        0.5 * (np.array(power[1:]) + np.array(power[:-1])) * duration / steps)])  # fmt: skip
    return np.array(energies), np.array(loops), np.array(speeds), dissipated


@pytest.fixture(scope="module")
def runs(coupled_embedded):
    path = coupled_embedded["right"].out_dir / COUPLED_NAME
    return {"free": _simulate(path, False, False), "friction": _simulate(path, False, True),
            "all": _simulate(path, True, True)}  # fmt: skip


def test_the_coupled_model_falls_under_gravity_with_the_loops_closed(runs):
    energies, loops, speeds, _ = runs["all"]
    assert loops.max() <= LOOP_TOLERANCE
    assert speeds.max() > 0.1  # it moves: the exo is unactuated and the arm is free


def test_energy_is_conserved_without_damping_and_falls_with_it(runs):
    free = runs["free"][0]
    damped = runs["all"][0]
    assert np.abs(free - free[0]).max() < 1e-6  # J: springs and gravity are conservative
    assert np.all(np.diff(damped) <= 1e-9)  # dissipation only takes energy away
    assert damped[-1] < damped[0] - 1e-3


def test_the_energy_lost_to_friction_is_the_work_of_table_2_s_viscous_rows(runs):
    energies, _, _, dissipated = runs["friction"]
    lost = energies[0] - energies
    assert dissipated[-1] > 1e-4
    assert np.allclose(lost, dissipated, rtol=0.02, atol=2e-6)


def test_the_fetched_full_body_model_simulates_with_the_exo(coupled_pose2sim):
    energies, loops, speeds, _ = _simulate(coupled_pose2sim["right"].out_dir / COUPLED_NAME,
                                           True, True, duration=0.1, steps=5)  # fmt: skip
    assert loops.max() <= LOOP_TOLERANCE
    assert np.all(np.diff(energies) <= 1e-9) and speeds.max() > 0.05
