"""A forward simulation of a build in OpenSim, at the recommended integrator settings.

    python examples/simulate_opensim.py build/right [--duration 1.0]
        [--control elbow_flexion_actuator=0.5 ...]

Loads ``DIR/meii_exo.osim``, starts from its default (neutral) pose, integrates with OpenSim's
implicit CPodes at accuracy 1e-6 (docs/opensim.md: this keeps the wrist's loops closed within
1e-6 m, ten times faster than the explicit RungeKuttaMerson on these stiff stops and friction;
should CPodes give up, the run starts again with RungeKuttaMerson), and prints the elbow,
the forearm and the rails at the end, the largest loop gap and
the wall time. Without ``--control`` the actuators are off (no controller: no control, no
force). ``--control ACTUATOR=VALUE`` drives an actuator with a constant control, its force
``optimal_force * control``: OpenSim applies a control as given, beyond the actuator's
``min_control`` .. ``max_control`` too (a control of 3 on the elbow's gives 30 N m, three
times the motor's limit), so the controller built here clips each control to those bounds
first, as ``meii_model.engines.opensim_simulation.bounded_controller`` does; the line printed
for it says what was asked and what is applied.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import opensim

from meii_model.engines.opensim_simulation import (
    FALLBACK_INTEGRATOR,
    RECOMMENDED_ACCURACY,
    RECOMMENDED_INTEGRATOR,
)

JOINTS = ("elbow_flexion", "forearm_pronation", "rail1_translation", "rail2_translation",
          "rail3_translation")  # fmt: skip


def control(text: str) -> tuple[str, float]:
    name, _, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected ACTUATOR=VALUE") from None
    if not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"{text!r}: the value must be a finite number")
    return name, number


def add_controls(model: opensim.Model, controls: list[tuple[str, float]]) -> None:
    """A PrescribedController with each control clipped to its actuator's bounds."""
    controller = opensim.PrescribedController()
    for name, value in controls:
        actuator = opensim.ScalarActuator.safeDownCast(model.getActuators().get(name))
        low, high = actuator.getMinControl(), actuator.getMaxControl()
        applied = min(max(value, low), high)
        print(f"{name}: control {value:g} asked, {applied:g} applied (bounds {low:g} .. "
              f"{high:g}), {applied * actuator.getOptimalForce():g} N m or N")
        controller.addActuator(actuator)
        controller.prescribeControlForActuator(name, opensim.Constant(applied))
    model.addController(controller)


def run(model, duration: float, integrator: str):
    """Integrate ``model`` from its default pose for ``duration`` s: (the final state, the
    largest loop gap (m), the wall time (s))."""
    state = model.initSystem()  # assembles the default pose: loops closed
    manager = opensim.Manager(model)
    manager.setIntegratorMethod(getattr(opensim.Manager, f"IntegratorMethod_{integrator}"))
    manager.setIntegratorAccuracy(RECOMMENDED_ACCURACY)
    state.setTime(0.0)
    manager.initialize(state)
    gap, start = 0.0, time.perf_counter()
    for t in np.linspace(0.0, duration, 11)[1:]:
        state = manager.integrate(float(t))
        model.realizePosition(state)
        gap = max(gap, float(np.max(np.abs(state.getQErr().to_numpy()))))
    wall = time.perf_counter() - start
    return opensim.State(state), gap, wall  # a copy: the manager owns the state it returns


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("build", type=Path, help="a build folder (meii-model build --out DIR)")
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time (s)")
    parser.add_argument("--control", type=control, action="append", default=[],
                        metavar="ACTUATOR=VALUE", help="a constant control (clipped to the "
                        "actuator's bounds)")  # fmt: skip
    args = parser.parse_args()
    opensim.Logger.removeFileSink()
    opensim.Logger.setLevelString("warn")

    osim_file = args.build / "meii_exo.osim"
    if not osim_file.is_file():
        parser.error(f"{args.build}: no meii_exo.osim in it (a folder of meii-model build)")
    model = opensim.Model(str(osim_file))
    actuators = model.getActuators()
    names = [actuators.get(i).getName() for i in range(actuators.getSize())]
    for name, _ in args.control:
        if name not in names:
            parser.error(f"--control {name}: not an actuator of the model ({', '.join(names)})")
    if args.control:
        add_controls(model, args.control)
    try:
        state, gap, wall = run(model, args.duration, RECOMMENDED_INTEGRATOR)
    except RuntimeError:  # CPodes gave up (its corrector can fail on a hard impact)
        state, gap, wall = run(model, args.duration, FALLBACK_INTEGRATOR)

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
