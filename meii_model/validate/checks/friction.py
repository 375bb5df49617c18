"""Friction as OpenSim applies it is the model's friction (Table 2, ``meii_model.robot.physics``).

The coordinates check compares the friction elements' text with the model; this one
compares what OpenSim makes of them, so a BushingForce frame turned the wrong way, a rate
about the wrong axis or an expression OpenSim parses differently is seen. At the first
``FRICTION_SAMPLES`` configurations, each moving with seeded speeds of q6, q8 and the
rails (the dependent speeds from the velocity map rho*, Eq. 12, so the loops' velocity
constraints hold; the auxiliary wrist coordinates, where the file has them, at the RPS
variables and their rates, so that its weld's hold too), the power of the ``.osim``'s
friction forces as OpenSim computes them (the inverse-dynamics residual at zero acceleration
with them applied, minus without) must equal the model's: Table 2's rows about q6, q8, alpha
and beta, exactly (a build with ``--wrist-friction rails``: the wrist rows as one row per rail,
``physics.rail_friction``).
"""

from __future__ import annotations

import numpy as np

from meii_model.kinematics.rps import FORWARD, VARIABLE_INDEX, velocity_map
from meii_model.kinematics.serial import COORDINATE_NAMES
from meii_model.kinematics.serial_map import rps_from_serial
from meii_model.robot import physics
from meii_model.validate import tolerances
from meii_model.validate.context import Context
from meii_model.validate.report import CheckResult, Failure

GROUP = "friction"
OPENSIM = "osim/opensim"
#: Speeds (rad/s, m/s) of q6, q8 and the rails, drawn from N(0, SPEED_SCALE^2): across
#: Table 2's smoothing velocity (0.01 rad/s) and well above it.
SPEED_SCALE = (0.5, 0.5, 0.02, 0.02, 0.02)


def friction_forces(model, wrist=None) -> list[str]:
    """The names of the .osim's friction forces the writer writes for ``model`` (``wrist``:
    the auxiliary wrist body it carries, if any)."""
    names = [f"{row.variable}_friction" for row in physics.coordinate_friction(model)]
    rows = wrist.friction if wrist is not None else physics.rail_friction(model)
    return names + [f"{row.variable}_friction" for row in rows]


def model_power(model, q: np.ndarray, u: np.ndarray, qp_dot: np.ndarray,
                exact: bool = True) -> float:  # fmt: skip
    """The model's friction power (W) at speeds ``u`` (18,) with RPS rates ``qp_dot``: Table
    2's rows (``exact``), or with the wrist rows as their per-rail rows."""
    index = {name: k for k, name in enumerate(COORDINATE_NAMES)}
    power = 0.0
    for row in physics.coordinate_friction(model):
        v = u[index[row.variable]]
        power += float(row.torque(v)) * v
    if not exact:
        for row in physics.rail_friction(model):
            v = u[index[row.variable]]
            power += float(row.torque(v)) * v
        return power
    for row in physics.rps_friction(model):
        v = qp_dot[VARIABLE_INDEX[row.variable]]
        power += float(row.torque(v)) * v
    return power


def opensim_power(engine, q: np.ndarray, u: np.ndarray, names,
                  qp_dot: np.ndarray | None = None) -> float:  # fmt: skip
    """The power (W) of the forces ``names`` of an :class:`~meii_model.engines.opensim_engine.
    OpenSimEngine` as OpenSim applies them at coordinates q (18,) and speeds u (18,); the
    auxiliary wrist coordinates, if any, at the RPS variables and the rates ``qp_dot`` (12,)."""
    from meii_model.engines.opensim_engine import opensim_module

    osim = opensim_module()
    state = osim.State(engine.state)  # every coordinate unlocked
    for coordinate, value, speed in zip(engine.coordinates, q, u, strict=True):
        coordinate.setValue(state, float(value), False)
        coordinate.setSpeedValue(state, float(speed))
    if engine.auxiliary:
        values = physics.wrist_values(q)[0]
        speeds = [qp_dot[VARIABLE_INDEX[v]] for v in physics.WRIST_VARIABLES]
        for coordinate, value, speed in zip(engine.auxiliary, values, speeds, strict=True):
            coordinate.setValue(state, float(value), False)
            coordinate.setSpeedValue(state, float(speed))
    forces = engine.model.getForceSet()
    solver = osim.InverseDynamicsSolver(engine.model)
    zero = osim.Vector(state.getNU(), 0.0)

    def residual(applied: bool) -> np.ndarray:
        for name in names:
            forces.get(name).setAppliesForce(state, applied)
        engine.model.realizeDynamics(state)
        return solver.solve(state, zero).to_numpy().copy()

    generalized = residual(False) - residual(True)
    for name in names:
        forces.get(name).setAppliesForce(state, True)
    return float(np.dot(generalized, state.getU().to_numpy()))


def run(ctx: Context) -> list[CheckResult]:
    if OPENSIM not in ctx.engines or ctx.expected is None:
        return []
    from meii_model.kinematics.velocities import serial_rates

    engine, model, file = ctx.engines[OPENSIM], ctx.expected, ctx.sources[OPENSIM].file
    wrist = ctx.wrist
    names = friction_forces(model, wrist)
    forces = engine.model.getForceSet()
    missing = [n for n in names if not forces.contains(n)]
    name = f"friction: {OPENSIM} power ~ model (Table 2)"
    if missing:
        failures = tuple(Failure(file, f"force {n}", f"{file}: no friction force {n!r}")
                         for n in missing)  # fmt: skip
        return [CheckResult(name, GROUP, float("inf"), tolerances.FRICTION_POWER, "relative",
                            failures)]  # fmt: skip
    rng = np.random.default_rng(0)
    q = ctx.q[: tolerances.FRICTION_SAMPLES]
    qp = rps_from_serial(q[:, 8:17])
    rho = velocity_map(qp, FORWARD)
    worst, failures, errors = 0.0, [], []
    index = {n: k for k, n in enumerate(COORDINATE_NAMES)}
    for i in range(q.shape[0]):
        speeds = rng.normal(size=5) * np.array(SPEED_SCALE)
        qp_dot = rho[i] @ speeds[2:]
        u = np.zeros(18)
        u[[index["elbow_flexion"], index["forearm_pronation"]]] = speeds[:2]
        u[8:17] = serial_rates(qp[i : i + 1], qp_dot[None])[0]
        want = model_power(model, q[i], u, qp_dot, wrist is not None)
        have = opensim_power(engine, q[i], u, names, qp_dot)
        error = abs(have - want) / max(abs(want), 1e-300)
        errors.append(error)
        if error > worst:
            worst = error
        if not error <= tolerances.FRICTION_POWER:
            failures.append(Failure(file, "friction forces", (
                f"{file} [opensim]: friction power {have:.6e} W, the model's (Table 2) "
                f"{want:.6e} W at configuration {i} (relative {error:.2e})")))  # fmt: skip
    return [CheckResult(name, GROUP, worst, tolerances.FRICTION_POWER, "relative",
                        tuple(failures[:5]), {"errors": errors})]  # fmt: skip


__all__ = ["friction_forces", "model_power", "opensim_power", "run"]
