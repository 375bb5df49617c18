"""A passive forward simulation of a build in OpenSim, at the recommended integrator settings.

    python examples/simulate_opensim.py build/right [--duration 1.0]

Loads ``DIR/meii_exo.osim``, starts from its default (neutral) pose with the actuators off
(no controller: no control, no force), integrates with OpenSim's RungeKuttaMerson at accuracy
1e-6 (docs/opensim.md: this keeps the wrist's loops closed within 1e-6 m), and prints the
elbow, the forearm and the rails at the end, the largest loop gap and the wall time.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import opensim

from meii_model.engines.opensim_simulation import RECOMMENDED_ACCURACY, RECOMMENDED_INTEGRATOR

JOINTS = ("elbow_flexion", "forearm_pronation", "rail1_translation", "rail2_translation",
          "rail3_translation")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("build", type=Path, help="a build folder (meii-model build --out DIR)")
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time (s)")
    args = parser.parse_args()
    opensim.Logger.removeFileSink()
    opensim.Logger.setLevelString("warn")

    model = opensim.Model(str(args.build / "meii_exo.osim"))
    state = model.initSystem()  # assembles the default pose: loops closed
    manager = opensim.Manager(model)
    manager.setIntegratorMethod(
        getattr(opensim.Manager, f"IntegratorMethod_{RECOMMENDED_INTEGRATOR}"))
    manager.setIntegratorAccuracy(RECOMMENDED_ACCURACY)
    state.setTime(0.0)
    manager.initialize(state)

    gap, start = 0.0, time.perf_counter()
    for t in np.linspace(0.0, args.duration, 11)[1:]:
        state = manager.integrate(float(t))
        model.realizePosition(state)
        gap = max(gap, float(np.max(np.abs(state.getQErr().to_numpy()))))
    wall = time.perf_counter() - start

    coordinates = model.getCoordinateSet()
    for name in JOINTS:
        coordinate = coordinates.get(name)
        value = coordinate.getValue(state)
        if coordinate.getMotionType() == opensim.Coordinate.Rotational:
            print(f"{name:20s} {math.degrees(value):9.3f} deg")
        else:
            print(f"{name:20s} {value * 1000:9.3f} mm")
    print(f"loop gap (max |QErr|) {gap:.2e} m; {wall:.2f} s wall for {args.duration:g} s")


if __name__ == "__main__":
    main()
