"""Forward simulation of a built ``.osim`` in OpenSim, with the recommended integrator settings.

The loops of the wrist are PointConstraints, which OpenSim's integrators hold only to their
accuracy: :data:`RECOMMENDED_ACCURACY` keeps them closed within
:data:`LOOP_TOLERANCE` (docs/opensim.md gives the measured gap and wall time per simulated
second at each accuracy). :func:`simulate` runs a passive simulation (the actuators get no
controls, so they apply nothing) from the file's default pose, and records the coordinates,
the loop gap and the energy at every reporting interval.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meii_model.engines.opensim_engine import captured_log, opensim_module
from meii_model.kinematics.serial import COORDINATE_NAMES

#: The integrator and accuracy this project recommends for the built models (docs/opensim.md):
#: OpenSim's default RungeKuttaMerson at 1e-6 holds the loops to about 1e-9 m over a 1 s
#: drop (measured, benchmarks/bench_opensim.py). The implicit CPodes is 3-4 times faster on
#: the stiff stops and friction when it succeeds, but it failed on a rail hitting its stop.
RECOMMENDED_INTEGRATOR = "RungeKuttaMerson"
RECOMMENDED_ACCURACY = 1e-6
#: The loop gap (m) the recommended settings must keep.
LOOP_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class Simulation:
    """What :func:`simulate` recorded, at ``time`` (N,) s."""

    time: np.ndarray
    q: np.ndarray  # (N, 18) q1..q18, rad and m
    u: np.ndarray  # (N, 18) their speeds
    loop_gap: np.ndarray  # (N,) max |getQErr| of the PointConstraints, m
    energy: np.ndarray  # (N,) kinetic + potential (gravity and stop springs), J
    wall: float  # s of wall time spent integrating
    log: str  # what OpenSim logged (warnings and errors)

    def coordinate(self, name: str) -> np.ndarray:
        return self.q[:, COORDINATE_NAMES.index(name)]


def simulate(
    path: str | Path, duration: float = 1.0, accuracy: float = RECOMMENDED_ACCURACY,
    interval: float = 0.01, disabled: Sequence[str] = (), integrator: str = RECOMMENDED_INTEGRATOR,
) -> Simulation:  # fmt: skip
    """A passive forward simulation of the ``.osim`` at ``path`` for ``duration`` s from its
    default pose. ``disabled`` names forces (e.g. ``"elbow_flexion_friction"``) switched off
    for the run; the file is not changed."""
    osim = opensim_module()
    with captured_log() as sink:
        model = osim.Model(str(path))
        model.initSystem()
        forces = model.getForceSet()
        for name in disabled:
            forces.get(name).set_appliesForce(False)
        state = model.initSystem()
        coordinates = [model.getCoordinateSet().get(name) for name in COORDINATE_NAMES]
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
                model.calcKineticEnergy(state) + model.calcPotentialEnergy(state),
            ))  # fmt: skip
        log = sink.getString()
    return Simulation(
        time=times, q=np.array([r[0] for r in rows]), u=np.array([r[1] for r in rows]),
        loop_gap=np.array([r[2] for r in rows]), energy=np.array([r[3] for r in rows]),
        wall=wall, log=log,
    )  # fmt: skip


__all__ = [
    "LOOP_TOLERANCE", "RECOMMENDED_ACCURACY", "RECOMMENDED_INTEGRATOR", "Simulation",
    "simulate",
]  # fmt: skip
