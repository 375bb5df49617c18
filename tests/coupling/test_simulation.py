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

DURATION = 0.2
STEPS = 8
LOOP_TOLERANCE = 1e-6


def _simulate(path, damped: bool):
    osim = opensim_module()
    model = osim.Model(str(path))
    forces = model.getForceSet()
    bushings = []
    for i in range(forces.getSize()):
        bushing = osim.BushingForce.safeDownCast(forces.get(i))
        if bushing is not None:
            bushings.append(bushing)
            if not damped:
                bushing.set_rotational_damping(osim.Vec3(0))
                bushing.set_translational_damping(osim.Vec3(0))
        friction = osim.ExpressionBasedCoordinateForce.safeDownCast(forces.get(i))
        if friction is not None and not damped:
            friction.setExpression("0")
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
    energies, loops, speeds = [energy(state)], [], []
    for k in range(1, STEPS + 1):
        s = manager.integrate(DURATION * k / STEPS)
        energies.append(energy(s))
        qerr = s.getQErr()
        loops.append(max(abs(qerr.get(i)) for i in range(qerr.size())))
        speeds.append(abs(model.getCoordinateSet().get("elbow_flexion").getSpeedValue(s)))
    return np.array(energies), np.array(loops), np.array(speeds)


@pytest.fixture(scope="module")
def runs(coupled_embedded):
    path = coupled_embedded["right"].out_dir / COUPLED_NAME
    return {damped: _simulate(path, damped) for damped in (False, True)}


def test_the_coupled_model_falls_under_gravity_with_the_loops_closed(runs):
    energies, loops, speeds = runs[True]
    assert loops.max() <= LOOP_TOLERANCE
    assert speeds.max() > 0.1  # it moves: the exo is unactuated and the arm is free


def test_energy_is_conserved_without_damping_and_falls_with_it(runs):
    free, _, _ = runs[False]
    damped, _, _ = runs[True]
    assert np.abs(free - free[0]).max() < 1e-6  # J: springs and gravity are conservative
    assert np.all(np.diff(damped) <= 1e-9)  # dissipation only takes energy away
    assert damped[-1] < damped[0] - 1e-3
